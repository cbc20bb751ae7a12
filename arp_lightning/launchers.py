"""Where a pipeline's jobs run: the local process pool, or a cluster's scheduler via submitit.

A launcher takes the jobs a :class:`~arp_lightning.pipeline.Pipeline` has ready and gives
back, for each, a :class:`concurrent.futures.Future` of ``(result, seconds)``, so the
pipeline does not care where they run:

- :class:`Local` (the default): :class:`~arp_lightning.jobs.JobPool`, ``jobs`` spawned
  workers on this machine.
- :class:`Submitit`: each job a SLURM job through ``submitit.AutoExecutor`` (``cluster:
  slurm``) or a local process (``cluster: local``, submitit's local executor: laptops and
  tests). The jobs a phase has ready together go as one job array, at most
  ``array_parallelism`` in flight; each gets ``gpus_per_node`` GPUs and ``cpus_per_task``
  CPUs (its torch threads). A job's output goes to its own log as with the pool;
  submitit's own files (the pickled call and result, its stdout and stderr: a job's
  traceback when it was killed) go to ``<folder>/<job id>_*``.

The job functions and their arguments are pickled (module-level functions; submitit's jobs
import them from the installed package, in the directory the experiment was started from),
and results come back through the pipeline, which writes the markers and the ledger
records: the ledger is the one place results meet, whichever launcher ran the jobs.
"""

from __future__ import annotations

import pickle
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arp_lightning.errors import ConfigError, check_fields, did_you_mean, one_line
from arp_lightning.jobs import Call, JobPool, logged

CLUSTERS = ("slurm", "local")
POLL_S = {"slurm": 10.0, "local": 0.5}  # how often unfinished jobs are looked at


@dataclass(frozen=True)
class Local:
    """``launcher: local``: the jobs in this machine's process pool, ``jobs`` at a time."""

    def slots(self, jobs: int) -> int:
        return jobs

    def start(self, jobs: int, torch_threads: int) -> JobPool:
        return JobPool(jobs, torch_threads)


@dataclass(frozen=True)
class Submitit:
    """``launcher: {name: submitit, ...}``: each job a submitit job (see the module).

    ``cluster``: ``slurm`` or ``local``; ``partition``: the SLURM partition (null: the
    cluster's default); ``timeout_min``: a job's time limit; ``gpus_per_node``: GPUs per
    job; ``cpus_per_task``: CPUs per job, its torch threads (null: ``torch_threads``);
    ``mem_gb``: memory per job (null: the partition's default); ``array_parallelism``: jobs in
    flight at once (null: ``jobs``); ``folder``: submitit's files (null: ``<out_dir>/submitit``).
    """

    cluster: str = "slurm"
    partition: str | None = None
    timeout_min: int = 240
    gpus_per_node: int = 1
    cpus_per_task: int | None = None
    mem_gb: float | None = None
    array_parallelism: int | None = None
    folder: str | None = None

    def slots(self, jobs: int) -> int:
        return self.array_parallelism or jobs

    def start(self, jobs: int, torch_threads: int) -> SubmititLauncher:
        return SubmititLauncher(self, self.slots(jobs), self.cpus_per_task or torch_threads)


def _whole(least: int) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= least


def _or_null(check: Callable[[Any], bool]) -> Callable[[Any], bool]:
    return lambda v: v is None or check(v)


def _text(v: Any) -> bool:
    return isinstance(v, str)


def _above_zero(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and v > 0


# Each field of a submitit launcher: what its value must be, and that said in words.
SUBMITIT_FIELDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "cluster": (lambda v: v in CLUSTERS, " or ".join(CLUSTERS)),
    "partition": (_or_null(_text), "null or a partition's name"),
    "timeout_min": (_whole(1), "an integer of at least 1"),
    "gpus_per_node": (_whole(0), "an integer of at least 0"),
    "cpus_per_task": (_or_null(_whole(1)), "null or an integer of at least 1"),
    "mem_gb": (_or_null(_above_zero), "null or a number above 0"),
    "array_parallelism": (_or_null(_whole(1)), "null or an integer of at least 1"),
    "folder": (_or_null(_text), "null or a folder"),
}


def parse_launcher(launcher: str | dict[str, Any], folder: Path) -> Local | Submitit:
    """An experiment's ``launcher`` field, checked: ``local``, ``submitit`` or ``{name:
    submitit, <field>: ...}`` (:class:`Submitit`'s fields; its files in ``folder`` unless it
    names one). A mistake, or submitit not installed, is one line naming the field."""
    spec = {"name": launcher} if isinstance(launcher, str) else dict(launcher)
    where = "launcher" if isinstance(launcher, str) else "launcher.name"
    name = spec.pop("name", None)
    if name == "local" and spec:
        raise ConfigError(f"launcher.{next(iter(spec))}: the local launcher takes no fields "
                          "(`jobs` and `torch_threads` size its pool)")
    if name == "local":
        return Local()
    if name is None:
        raise ConfigError("launcher.name: missing; expected local or submitit")
    if name != "submitit":
        raise ConfigError(f"{where}: unknown launcher {name!r}; expected local or submitit"
                          f"{did_you_mean(str(name), ('local', 'submitit'))}")
    check_fields(spec, list(SUBMITIT_FIELDS), "launcher")
    for key, value in spec.items():
        valid, expected = SUBMITIT_FIELDS[key]
        if not valid(value):
            raise ConfigError(f"launcher.{key}: expected {expected}, got {value!r}")
    try:
        import submitit  # noqa: F401
    except ImportError:
        raise ConfigError("launcher: the submitit launcher needs the submitit package (pip "
                          "install submitit)") from None
    return Submitit(**{"folder": str(folder), **{k: v for k, v in spec.items()
                                                 if v is not None}})


class SubmititLauncher:
    """Jobs through ``submitit.AutoExecutor``, watched by one thread that resolves their
    futures as they end. :meth:`close` cancels the jobs still queued or running (a
    cluster's jobs would otherwise outlive the experiment that waits for them)."""

    def __init__(self, settings: Submitit, slots: int, cpus: int) -> None:
        import submitit

        self.slots, self._cpus = slots, cpus
        self._executor = submitit.AutoExecutor(folder=settings.folder, cluster=settings.cluster)
        self._executor.update_parameters(
            name="arp", timeout_min=settings.timeout_min, gpus_per_node=settings.gpus_per_node,
            cpus_per_task=cpus, mem_gb=settings.mem_gb, slurm_partition=settings.partition,
            slurm_array_parallelism=slots)
        self._poll_s = POLL_S[settings.cluster]
        self._watched: dict[Any, Future] = {}
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._watcher = threading.Thread(target=self._watch, name="submitit-watcher",
                                         daemon=True)
        self._watcher.start()

    def submit_all(self, calls: Sequence[Call]) -> list[Future]:
        """Submit the calls as one job array, each with its own CPUs as torch threads; a
        future of ``(result, seconds)`` for each."""
        with self._executor.batch():
            jobs = [self._executor.submit(remote_job, str(log), fn, args, self._cpus)
                    for log, fn, args in calls]
        futures = [Future() for _ in jobs]
        for future in futures:
            future.set_running_or_notify_cancel()
        with self._lock:
            self._watched.update(zip(jobs, futures, strict=True))
        return futures

    def _watch(self) -> None:
        while not self._closed.wait(self._poll_s):
            with self._lock:
                ended = [job for job in self._watched if _ended(job)]
                futures = [self._watched.pop(job) for job in ended]
            for job, future in zip(ended, futures, strict=True):
                _resolve(job, future)

    def close(self) -> None:
        self._closed.set()
        self._watcher.join()
        for job in self._watched:
            job.cancel(check=False)
        self._watched.clear()


def _ended(job: Any) -> bool:
    """Whether the job has ended; one whose state cannot be read counts as ended, and
    :func:`_resolve` says why (the watcher must not die with its futures unresolved)."""
    try:
        return job.done()
    except Exception:
        return True


def _resolve(job: Any, future: Future) -> None:
    """Give the future what an ended submitit job returned, or raised."""
    try:
        failed, outcome = job.result()
    except Exception as exc:  # it ended without a result: killed, timed out, out of memory
        future.set_exception(RuntimeError(
            f"submitit job {job.job_id}: {one_line(str(exc))[:300]} (submitit's log: "
            f"{job.paths.stderr})"))
        return
    if failed:
        future.set_exception(outcome)
    else:
        future.set_result(outcome)


def remote_job(log: str, fn: Callable[..., Any], args: tuple,
               threads: int | None) -> tuple[bool, Any]:
    """``logged(...)`` in a submitit job, as ``(failed, (result, seconds) or the error)``:
    the error comes back as it was raised, as the pool's do (submitit would wrap it)."""
    try:
        return False, logged(log, fn, args, {}, threads)
    except (Exception, SystemExit) as exc:
        try:
            pickle.loads(pickle.dumps(exc))
        except Exception:
            exc = RuntimeError(f"{type(exc).__name__}: {exc}")
        return True, exc
