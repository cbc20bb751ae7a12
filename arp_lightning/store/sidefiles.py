"""Side files: the labels and cached features of a store, in files of their own beside it.

A store is written once by ``arp collect`` and never opened for writing again; what later
stages compute for its steps lives beside it, one HDF5 file per item. For a store
``<dir>/<split>.h5``::

    <dir>/<split>.labels/<name>.h5     labels/<name>/reward, labels/<name>/return (N,) float32
    <dir>/<split>.features/<name>.h5   features/<name> (N, D) | (N, h, w, C)
    root attributes of each            side_file_version, store (the store's file name),
                                       store_fingerprint (TrajectoryStore.fingerprint)

Inside a side file the item has the path it would have inside the store (its attributes
say what made it, as ``arp label`` writes them), so ``h5py.File(side)["labels/arp/reward"]``
reads what ``TrajectoryStore.read("labels/arp/reward")`` gives. Each side file is made in
memory, written as ``<name>.h5.partial`` and renamed into place when complete
(:func:`~arp_lightning.atomic.atomic_path`); a side file whose ``store_fingerprint`` is
not its store's (the store was collected again) is refused with one line.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from arp_lightning.atomic import atomic_path, partial_path, write_bytes
from arp_lightning.errors import StoreError
from arp_lightning.store.codecs import STEP_GROUPS, encode_attr, step_chunks

SIDE_FILE_VERSION = 1
SIDE_SUFFIX = ".h5"


def side_folder(store: Path, group: str) -> Path:
    """``<dir>/<split>.labels`` or ``<dir>/<split>.features`` beside ``<dir>/<split>.h5``."""
    return store.with_suffix(f".{group}")


def side_file(store: Path, group: str, name: str) -> Path:
    return side_folder(store, group) / f"{name}{SIDE_SUFFIX}"


def side_names(store: Path, group: str) -> list[str]:
    """The names of the finished side files of ``group`` beside ``store``."""
    folder = side_folder(store, group)
    return sorted(p.name[: -len(SIDE_SUFFIX)] for p in folder.glob(f"*{SIDE_SUFFIX}"))


def check_name(group: str, name: str, field: str = "name") -> None:
    """A label or features name is one plain file name (``field`` says where it was given)."""
    if group not in STEP_GROUPS:
        raise StoreError(f"group '{group}': expected one of {list(STEP_GROUPS)}")
    if not name or "/" in name or name.startswith(".") or name != name.strip():
        raise StoreError(f"{field}: '{name}' is not a plain name (no '/', no leading '.' or "
                         f"spaces): it names the side file <store>.{group}/<name>.h5")


def open_side_file(path: Path, group: str, name: str, store: Path, fingerprint: str,
                   num_steps: int) -> h5py.File:
    """The side file ``path`` opened for reading, checked against its ``store`` (of that
    fingerprint and number of steps)."""
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise StoreError(f"{path}: not a readable HDF5 side file (truncated or corrupt); "
                         "rerun `arp label`") from None
    try:
        _validate(f, path, f"{group}/{name}", store, fingerprint, num_steps)
    except StoreError:
        f.close()
        raise
    return f


def _validate(f: h5py.File, path: Path, key: str, store: Path, fingerprint: str,
              num_steps: int) -> None:
    version = f.attrs.get("side_file_version")
    if version != SIDE_FILE_VERSION:
        raise StoreError(f"{path}: side file version {version}, this arp-lightning reads "
                         f"{SIDE_FILE_VERSION}")
    made_for = f.attrs.get("store_fingerprint")
    if made_for != fingerprint:
        raise StoreError(f"{path}: made for another store ({f.attrs.get('store')} of "
                         f"fingerprint {made_for}; {store.name} has {fingerprint}); rerun "
                         "`arp label` to replace it")
    if key not in f:
        raise StoreError(f"{path}: holds no '{key}' (its name says it should)")
    item = f[key]
    for d in item.values() if isinstance(item, h5py.Group) else [item]:
        if len(d) != num_steps:
            raise StoreError(f"{path}: '{d.name[1:]}' has {len(d)} steps, the store has "
                             f"{num_steps}")


def write_side_file(
    store: Path, fingerprint: str, num_steps: int, group: str, name: str,
    arrays: Mapping[str, np.ndarray] | np.ndarray, attrs: Mapping[str, Any],
) -> Path:
    """Write ``<group>/<name>`` of ``store`` (a mapping of arrays: a group of datasets; one
    array: a dataset) as its side file, atomically, replacing an older one.

    The file is made in memory, then its bytes go to ``<name>.h5.partial``, which is renamed
    into place: HDF5 never writes to the disk itself, so a full disk, before the write or
    during it, is one line naming the file and the bytes needed, and the older side file
    stays as it was.
    """
    check_name(group, name)
    items = list(arrays.items()) if isinstance(arrays, Mapping) else [(None, arrays)]
    for key, values in items:
        if len(values) != num_steps:
            where = f"{group}/{name}" + (f"/{key}" if key else "")
            raise StoreError(f"{store}: {where} has {len(values)} rows for {num_steps} steps")
    final = side_file(store, group, name)
    in_memory = partial_path(final)  # a name no open file has; HDF5 writes nothing there
    with h5py.File(in_memory, "w", driver="core", backing_store=False) as f:
        f.attrs.update(side_file_version=SIDE_FILE_VERSION, store=store.name,
                       store_fingerprint=fingerprint)
        path = f"{group}/{name}"
        if isinstance(arrays, Mapping):
            target = f.create_group(path)
            for key, values in items:
                target.create_dataset(key, data=values, chunks=step_chunks(values))
        else:
            target = f.create_dataset(path, data=arrays, chunks=step_chunks(arrays))
        target.attrs.update({k: encode_attr(v) for k, v in attrs.items()})
        f.flush()
        image = f.id.get_file_image()
    with atomic_path(final, needed=len(image)) as partial:
        write_bytes(partial, image)
    return final
