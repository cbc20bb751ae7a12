"""Files that appear whole or not at all, and a full disk as one line.

Every file a stage finishes (a store, a side file) is written under a temporary name,
flushed to the disk and then renamed to its final name (:func:`publish`): a process killed
at any point, or a power cut, leaves either the previous file or the new one, never a
mixture. A write that runs out of space stops with :func:`no_space`, naming the file and
the bytes it needs, after removing its temporary file.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

from arp_lightning.errors import StoreError

FULL_DISK_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
FULL_DISK_TEXTS = ("No space left", "Disk quota exceeded", "File too large")


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` as the file ``path`` (replacing it)."""
    with open(path, "wb") as out:
        out.write(data)


def publish(partial: Path, final: Path) -> None:
    """Flush ``partial`` to the disk and rename it to ``final`` (replacing it), durably."""
    _fsync(partial, os.O_RDONLY)
    os.replace(partial, final)
    _fsync(final.parent, os.O_RDONLY | os.O_DIRECTORY)


def _fsync(path: Path, flags: int) -> None:
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def make_folder(folder: Path) -> None:
    """Create ``folder`` (and its parents) if missing, durably."""
    if not folder.is_dir():
        folder.mkdir(parents=True, exist_ok=True)
        _fsync(folder.parent, os.O_RDONLY | os.O_DIRECTORY)


def free_bytes(path: Path) -> int:
    """Free bytes on the file system that holds, or will hold, ``path``."""
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return shutil.disk_usage(folder).free


def check_space(path: Path, needed: int) -> None:
    """Raise :func:`no_space` unless ``path``'s file system has ``needed`` bytes free."""
    if free_bytes(path) < needed:
        raise no_space(path, needed)


def no_space(path: Path, needed: int) -> StoreError:
    return StoreError(f"{path}: not enough disk space: {needed} bytes needed, "
                      f"{free_bytes(path)} free; free some space, then rerun")


def is_full_disk(exc: BaseException) -> bool:
    """Whether ``exc`` (an ``OSError``, or HDF5's error text) says the disk is full."""
    if isinstance(exc, OSError) and exc.errno in FULL_DISK_ERRNOS:
        return True
    text = str(exc)
    return any(t in text for t in FULL_DISK_TEXTS) or "errno = 28" in text
