"""Files that appear whole or not at all, and a full disk as one line.

Every file a stage finishes (a store, a side file, a marker, a report) is written under a
temporary name, ``<name>.partial`` (:func:`partial_path`), flushed to the disk and then
renamed to its final name (:func:`publish`): a process killed at any point, or a power cut,
leaves either the previous file or the new one, never a mixture. :func:`atomic_path` is that
pattern for one file (:func:`write_text_atomic`, :func:`write_json_atomic` and
:func:`copy_atomic` use it); a write that runs out of space stops with :func:`no_space`,
naming the file and the bytes it needs, after removing its temporary file.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from arp_lightning.errors import StoreError

FULL_DISK_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
FULL_DISK_TEXTS = ("No space left", "Disk quota exceeded", "File too large")
PARTIAL_SUFFIX = ".partial"


def partial_path(final: Path, *, per_process: bool = False) -> Path:
    """The temporary name ``final`` is written under: ``<name>.partial``, or with
    ``per_process`` ``<name>.<pid>.partial``, for a file that several processes may write at
    once (each publishes a whole file; the last one stays)."""
    pid = f".{os.getpid()}" if per_process else ""
    return final.with_name(f"{final.name}{pid}{PARTIAL_SUFFIX}")


@contextlib.contextmanager
def atomic_path(final: str | os.PathLike, *, needed: int | None = None,
                per_process: bool = False) -> Iterator[Path]:
    """The temporary path to write ``final`` to inside the block (its folder is created):
    published as ``final`` when the block ends, removed when it raises.

    ``needed`` (bytes): check first that the disk has them, and turn a full disk inside the
    block into :func:`no_space`. ``per_process``: see :func:`partial_path`.
    """
    final = Path(final)
    if needed is not None:
        check_space(final, needed)
    partial = partial_path(final, per_process=per_process)
    try:
        make_folder(final.parent)
        yield partial
        publish(partial, final)
    except BaseException as exc:
        partial.unlink(missing_ok=True)
        if needed is not None and is_full_disk(exc):
            raise no_space(final, needed) from exc
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` as the file ``path`` (replacing it), atomically."""
    with atomic_path(path) as partial:
        partial.write_text(text)
    return Path(path)


def write_json_atomic(path: str | os.PathLike, value: Any) -> Path:
    """Write ``value`` as indented JSON with sorted keys (values JSON cannot hold, such as
    paths, as their text) as the file ``path``, atomically."""
    return write_text_atomic(path, json.dumps(value, indent=2, sort_keys=True, default=str)
                             + "\n")


def save_figure_atomic(figure: Any, path: str | os.PathLike) -> Path:
    """Save a matplotlib figure as the image ``path`` (its suffix names the format),
    atomically, and close it: pyplot keeps every figure it made open until then."""
    import matplotlib.pyplot as plt

    with atomic_path(path) as partial:
        figure.savefig(partial, format=Path(path).suffix.lstrip("."))
    plt.close(figure)
    return Path(path)


def copy_atomic(source: str | os.PathLike, path: str | os.PathLike) -> Path:
    """Copy the file ``source`` to ``path`` (replacing it), atomically."""
    with atomic_path(path) as partial:
        shutil.copyfile(source, partial)
    return Path(path)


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
