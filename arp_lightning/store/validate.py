"""Opening a store file: read-only, after checking that it is a finished store of this schema.

A store that is missing, unfinished, locked by another process's HDF5 handle, truncated or
laid out otherwise than :mod:`arp_lightning.store.codecs` says is refused with one line
naming the file (docs/CONTRACTS.md describes the layout).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from arp_lightning.atomic import PARTIAL_SUFFIX, partial_path
from arp_lightning.errors import StoreBusyError, StoreError
from arp_lightning.store.codecs import (
    EPISODE_KEYS,
    INTENDED_ACTIONS,
    ROOT_ATTRS,
    SCHEMA_VERSION,
    STEP_GROUPS,
    STEP_KEYS,
    VIEWS_GROUP,
    view_keys,
)


def stored_views(f: h5py.File) -> tuple[str, ...]:
    """The extra views a store records (none in stores written before them)."""
    return tuple(sorted(f.get(VIEWS_GROUP, {})))


def open_validated(path: Path) -> h5py.File:
    """``path`` opened read-only, after :func:`validate` found it a finished store of this
    schema; each way it can fail is one line naming the file."""
    if not path.exists():
        partial = partial_path(path)
        hint = f" (an unfinished {partial.name} exists: rerun the stage)" * partial.exists()
        raise StoreError(f"{path}: store not found{hint}")
    try:
        f = h5py.File(path, "r")
    except BlockingIOError:
        raise StoreBusyError(f"{path}: open in another process (HDF5 file lock); wait for "
                             "it to finish, then rerun") from None
    except OSError as exc:
        raise StoreError(
            f"{path}: not a readable HDF5 store (truncated or corrupt): {exc}"
        ) from None
    try:
        validate(f, path)
    except StoreError:
        f.close()
        raise
    return f


def validate(f: h5py.File, path: Path) -> None:
    """Check the layout of an open store: attributes, schema version, finalized, every step
    and episode dataset present with matching lengths, frames and views ``uint8`` of the
    frame shape, and the labels and features of older stores one row per step."""
    missing = [a for a in ROOT_ATTRS if a not in f.attrs]
    if missing:
        raise StoreError(f"{path}: missing attributes {missing}")
    version = int(f.attrs["schema_version"])
    if version != SCHEMA_VERSION:
        raise StoreError(
            f"{path}: schema version {version}, this arp-lightning reads {SCHEMA_VERSION}"
        )
    if not bool(f.attrs.get("complete", False)):
        raise StoreError(f"{path}: the store was not finalized (its writer did not finish)")
    keys = [*STEP_KEYS, "final_frames", *(f"episodes/{k}" for k in EPISODE_KEYS)]
    absent = [k for k in keys if k not in f]
    if absent:
        raise StoreError(f"{path}: missing datasets {absent}")
    offsets = f["episodes/offsets"][:]
    lengths = f["episodes/length"][:]
    e = len(lengths)
    n = int(offsets[-1]) if len(offsets) else -1
    if len(offsets) != e + 1 or offsets[0] != 0 or not np.array_equal(np.diff(offsets), lengths):
        raise StoreError(f"{path}: episodes/offsets do not match episodes/length")
    for k in STEP_KEYS:
        if len(f[k]) != n:
            raise StoreError(f"{path}: '{k}' has {len(f[k])} steps, episodes say {n}")
    if INTENDED_ACTIONS in f and (f[INTENDED_ACTIONS].shape != f["actions"].shape
                                  or f[INTENDED_ACTIONS].dtype != f["actions"].dtype):
        raise StoreError(f"{path}: '{INTENDED_ACTIONS}' is {f[INTENDED_ACTIONS].dtype} "
                         f"{f[INTENDED_ACTIONS].shape}, 'actions' {f['actions'].dtype} "
                         f"{f['actions'].shape}")
    for k in ("final_frames", "episodes/success", "episodes/level_seed"):
        if len(f[k]) != e:
            raise StoreError(f"{path}: '{k}' has {len(f[k])} entries for {e} episodes")
    shape = tuple(int(x) for x in f.attrs["frame_shape"])
    if f["frames"].shape[1:] != shape or f["frames"].dtype != np.uint8:
        raise StoreError(f"{path}: frames are {f['frames'].dtype} {f['frames'].shape[1:]}, "
                         f"attrs say uint8 {shape}")
    for name in stored_views(f):
        for key, count in zip(view_keys(name), (n, e), strict=True):
            d = f.get(key)
            if not isinstance(d, h5py.Dataset) or d.shape != (count, *shape) or d.dtype != np.uint8:
                found = "missing" if not isinstance(d, h5py.Dataset) else f"{d.dtype} {d.shape}"
                raise StoreError(f"{path}: '{key}' should be uint8 {(count, *shape)}, "
                                 f"found {found}")
    for group in STEP_GROUPS:  # labels and features inside older stores
        for name, item in f.get(group, {}).items():
            if name.endswith(PARTIAL_SUFFIX):
                continue
            datasets = item.values() if isinstance(item, h5py.Group) else [item]
            for d in datasets:
                if len(d) != n:
                    raise StoreError(f"{path}: '{group}/{name}' has {len(d)} steps, store has {n}")
