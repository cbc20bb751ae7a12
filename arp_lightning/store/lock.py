"""The store lock: an advisory ``flock`` on ``<store>.lock`` beside each store file.

A writer (``arp collect``, ``arp label``) holds it exclusively for its whole run, readers
that stay open (the fit DataModules) hold it shared, so a second writer, or a writer beside
a running fit, stops at once with one line naming the holder. It covers the store and its
side files (:mod:`arp_lightning.store.sidefiles`).
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from arp_lightning.errors import StoreBusyError, StoreError

LOCK_SUFFIX = ".lock"


@dataclass
class _HeldLock:
    """This process's one descriptor on a lock file and how many holders share it."""

    fd: int
    pid: int
    exclusive: int = 0
    shared: int = 0


_HELD_LOCKS: dict[Path, _HeldLock] = {}


@atexit.register
def _release_all_locks() -> None:
    """At exit, remove the lock files this process still holds alone."""
    for path, held in list(_HELD_LOCKS.items()):
        if held.pid == os.getpid():
            _remove_if_last(_lock_file(path), held.fd)
            os.close(held.fd)
    _HELD_LOCKS.clear()


class StoreLock:
    """An advisory lock on store files, held through ``<store>.lock`` beside each.

    ``exclusive`` for writers, shared for readers that stay open (a fit). A conflict with
    another process raises :class:`StoreBusyError` at once, naming that process's command;
    within one process the lock is re-entrant (a shared holder may also write). The kernel
    drops the lock of a killed process; the last holder removes the file.
    """

    def __init__(self, paths, exclusive: bool) -> None:
        self.paths = list(dict.fromkeys(Path(p).resolve() for p in paths))
        self.exclusive = exclusive
        self._held: list[Path] = []
        self._pid: int | None = None

    @property
    def held(self) -> bool:
        """Whether this process holds the lock through this object."""
        return bool(self._held) and self._pid == os.getpid()

    def acquire(self) -> StoreLock:
        """Lock every path (all or none), or raise :class:`StoreBusyError`."""
        self._pid = os.getpid()
        try:
            for path in self.paths:
                _lock_path(path, self.exclusive)
                self._held.append(path)
        except BaseException:
            self.release()
            raise
        return self

    def release(self) -> None:
        """Give the lock back (a no-op in a forked child or when not held)."""
        if self._pid == os.getpid():
            for path in reversed(self._held):
                _unlock_path(path, self.exclusive)
        self._held = []

    @contextlib.contextmanager
    def hold(self):
        """Acquire unless held already (and keep it after the block); release it if the
        block fails."""
        if not self.held:
            self.acquire()
        try:
            yield self
        except BaseException:
            self.release()
            raise

    def __enter__(self) -> StoreLock:
        return self.acquire()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.release()


def _lock_path(path: Path, exclusive: bool) -> None:
    held = _HELD_LOCKS.get(path)
    if held is not None and held.pid != os.getpid():  # inherited through fork: not ours
        del _HELD_LOCKS[path]
        held = None
    if held is None:
        fd = _open_lock_file(path, exclusive)
        if fd is None:
            return
        held = _HELD_LOCKS[path] = _HeldLock(fd, os.getpid())
    elif exclusive and not held.exclusive:
        try:
            fcntl.flock(held.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(held.fd)
            _relock_shared(held.fd)
            raise _busy(path, holder) from None
        _write_holder(held.fd)
    if exclusive:
        held.exclusive += 1
    else:
        held.shared += 1


def _unlock_path(path: Path, exclusive: bool) -> None:
    held = _HELD_LOCKS.get(path)
    if held is None or held.pid != os.getpid():
        return
    if exclusive:
        held.exclusive -= 1
    else:
        held.shared -= 1
    if held.exclusive + held.shared == 0:
        _remove_if_last(_lock_file(path), held.fd)
        os.close(held.fd)
        del _HELD_LOCKS[path]
    elif exclusive and not held.exclusive:
        fcntl.flock(held.fd, fcntl.LOCK_SH)


def _relock_shared(fd: int) -> None:
    """Take the shared lock back after a failed upgrade (flock drops it first)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        pass  # a writer took it meanwhile; it will see no reader here


def _lock_file(path: Path) -> Path:
    return path.with_name(path.name + LOCK_SUFFIX)


def _open_lock_file(path: Path, exclusive: bool) -> int | None:
    """A descriptor holding the lock; None for a reader where no lock file can be made."""
    lock_file = _lock_file(path)
    if not lock_file.parent.is_dir():
        return None  # no store can be there; opening it will say so
    for _ in range(10):
        try:
            fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            if not exclusive:
                return None  # a read-only folder: nobody can write the store there either
            raise StoreError(f"{path}: cannot create its lock file {lock_file.name}: "
                             f"{exc.strerror}") from None
        try:
            fcntl.flock(fd, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise _busy(path, holder) from None
        if lock_file.exists() and os.stat(lock_file).st_ino == os.fstat(fd).st_ino:
            _write_holder(fd)
            return fd
        os.close(fd)  # its last holder removed the file meanwhile: lock the new one
    raise StoreError(f"{path}: could not lock {lock_file.name}")


def _remove_if_last(lock_file: Path, fd: int) -> None:
    """Delete the lock file if no other process holds it (we can take it exclusively)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return
    if lock_file.exists() and os.stat(lock_file).st_ino == os.fstat(fd).st_ino:
        lock_file.unlink()


def _write_holder(fd: int) -> None:
    """Record this process's command line and pid in the lock file, for the busy message."""
    record = json.dumps({"command": _command_line(), "pid": os.getpid()}).encode()
    os.ftruncate(fd, 0)
    os.pwrite(fd, record, 0)


def _command_line() -> str:
    name = Path(sys.argv[0]).name if sys.argv else "python"
    text = " ".join([name, *sys.argv[1:]])
    return text if len(text) <= 100 else text[:97] + "..."


def _holder(fd: int) -> str:
    try:
        record = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return f"`{record['command']}`, pid {record['pid']}"
    except (ValueError, KeyError, TypeError):
        return "another process"


def _busy(path: Path, holder: str) -> StoreBusyError:
    return StoreBusyError(f"{path}: in use by {holder}; wait for it to finish, then rerun")
