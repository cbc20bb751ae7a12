"""Independent stage runs side by side: a pool of worker processes, one log file per job.

On a few CPU cores the experiments' small models are fastest with one torch thread each,
which leaves the other cores idle unless runs go side by side. Workers are spawned (no
forked torch state) and reused across jobs; a job's stdout and stderr, Lightning's
progress bars included, go to its own log so runs do not interleave on the terminal.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

from arp_lightning.logs import show_package_logs

# A job as a launcher takes it: its log, and a module-level function with its arguments.
Call = tuple[str | os.PathLike, Callable[..., Any], tuple]


def _set_torch_threads(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


def _start_worker(threads: int, parent: int) -> None:
    """A pool worker: its torch threads, and an end when the runner that spawned it does."""
    _set_torch_threads(threads)
    threading.Thread(target=_end_with, args=(parent,), daemon=True).start()


def _end_with(parent: int, poll_s: float = 0.5) -> None:
    """End this process once ``parent`` is gone. A killed runner's workers would otherwise go
    on with their jobs, holding the stores' locks, beside the runner started next (a job's
    SIGTERM is Lightning's to handle, so the end is abrupt, as a kill; every stage writes
    atomically and resumes from its checkpoints)."""
    while os.getppid() == parent:
        time.sleep(poll_s)
    os._exit(1)


def _close_stores() -> None:
    """Close the store handles a job left open: workers are reused, and a reader kept open
    here would make a later job's writer in another worker fail on HDF5's file lock."""
    from arp_lightning.store import close_readers

    close_readers()


def logged(log: str, fn: Callable[..., Any], args: tuple, kwargs: dict,
           threads: int | None = None) -> tuple[Any, float]:
    """``fn(*args, **kwargs)`` and the seconds it ran, with this process's file descriptors 1
    and 2 sent to ``log`` (and ``threads`` torch threads, if given)."""
    if threads is not None:
        _set_torch_threads(threads)
    show_package_logs()
    path = Path(log)
    path.parent.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(path, "w") as out:
        os.dup2(out.fileno(), 1)
        os.dup2(out.fileno(), 2)
        began = time.perf_counter()
        try:
            return fn(*args, **kwargs), time.perf_counter() - began
        except BaseException:
            traceback.print_exc()  # the whole error stays in the log; the caller gets it too
            raise
        finally:
            _close_stores()
            sys.stdout.flush()
            sys.stderr.flush()
            for fd, original in zip((1, 2), saved, strict=True):
                os.dup2(original, fd)
                os.close(original)


class JobPool:
    """``jobs`` spawned worker processes with ``torch_threads`` intra-op threads each: the
    ``local`` launcher (:mod:`arp_lightning.launchers`)."""

    def __init__(self, jobs: int, torch_threads: int = 1) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be at least 1, got {jobs}")
        self.slots, self._torch_threads = jobs, torch_threads
        self._pool = ProcessPoolExecutor(
            jobs, mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_worker, initargs=(torch_threads, os.getpid()),
        )

    def submit(self, log: str | os.PathLike, fn: Callable[..., Any], *args: Any,
               **kwargs: Any) -> Future:
        """Run a module-level function in a worker, with the pool's torch threads whatever
        runs beside it (the thread count changes a CPU fit's sums, so a job given more
        threads when it runs alone would make another agent); its output goes to ``log``.
        The future gives ``(result, seconds)``: the job's own run time, not counting its
        wait in the queue."""
        return self._pool.submit(logged, str(log), fn, args, kwargs, self._torch_threads)

    def submit_all(self, calls: Sequence[Call]) -> list[Future]:
        """:meth:`submit` each ``(log, fn, args)``."""
        return [self.submit(log, fn, *args) for log, fn, args in calls]

    def close(self) -> None:
        """Wait for the running jobs, then end the workers."""
        self._pool.shutdown()

    def __enter__(self) -> JobPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self._pool.shutdown(wait=exc[0] is None, cancel_futures=exc[0] is not None)
