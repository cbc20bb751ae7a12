"""Reading a store: :class:`TrajectoryStore`, validated on open, with its side files.

The store file is only ever opened read-only. Labels and cached features come from the side
files beside it (:mod:`arp_lightning.store.sidefiles`), or, for older stores that hold them
inside, from the store itself; either way they read as ``labels/<name>/reward``,
``labels/<name>/return`` and ``features/<name>``, a side file taking precedence.
"""

from __future__ import annotations

import functools
import json
import os
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from arp_lightning.atomic import PARTIAL_SUFFIX
from arp_lightning.errors import StoreError
from arp_lightning.fingerprint import canonical_json, fingerprint
from arp_lightning.store.codecs import (
    EPISODE_KEYS,
    INTENDED_ACTIONS,
    STEP_GROUPS,
    STEP_KEYS,
    action_space_from_json,
    view_keys,
)
from arp_lightning.store.sidefiles import open_side_file, side_file, side_names
from arp_lightning.store.validate import open_validated, stored_views

FINGERPRINT_ATTRS = ("env_id", "instruction", "action_space", "frame_shape", "provenance")
FINGERPRINT_KEYS = ("actions", "env_rewards", "terminated", "truncated", "final_frames",
                    *(f"episodes/{k}" for k in EPISODE_KEYS))


@dataclass(frozen=True)
class Episode:
    """One episode read back whole; ``views`` and ``final_views``: each extra view's frames
    and final frame, by name (none in a single-view store)."""

    frames: np.ndarray
    final_frame: np.ndarray
    actions: np.ndarray
    env_rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    success: bool
    level_seed: int
    views: dict[str, np.ndarray] = field(default_factory=dict)
    final_views: dict[str, np.ndarray] = field(default_factory=dict)


class TrajectoryStore:
    """Read access to one store file and its side files, validated on open.

    ``views`` names the extra camera views recorded beside the frames (``("wrist",)``, or
    none in a single-view store); :meth:`view_frames` reads one. ``frames``, what every
    stage trains and labels on, is always the front view (section 4.2).

    The HDF5 handles are opened lazily per process, so a store can be handed to
    DataLoader workers (fork or spawn) and each worker opens its own handles.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._handle: h5py.File | None = None
        self._sides: dict[str, h5py.File] = {}
        self._windowed: dict[str, h5py.Dataset] = {}  # window()'s datasets, looked up once
        self._pid: int | None = None
        _OPEN_STORES.add(self)
        f = self._file
        self.env_id: str = str(f.attrs["env_id"])
        self.instruction: str = str(f.attrs["instruction"])
        self.action_space = action_space_from_json(str(f.attrs["action_space"]))
        self.frame_shape = tuple(int(x) for x in f.attrs["frame_shape"])
        self.provenance: dict[str, Any] = json.loads(str(f.attrs.get("provenance", "{}")))
        self.offsets: np.ndarray = f["episodes/offsets"][:]
        self.lengths: np.ndarray = f["episodes/length"][:]
        self.success: np.ndarray = f["episodes/success"][:]
        self.level_seeds: np.ndarray = f["episodes/level_seed"][:]
        self.views: tuple[str, ...] = stored_views(f)
        # the expert's labels where it executed deliberate mistakes (None: every action is one)
        self.intended_actions_key: str | None = INTENDED_ACTIONS if INTENDED_ACTIONS in f else None

    @property
    def _file(self) -> h5py.File:
        if self._handle is None or self._pid != os.getpid():
            self._handle, self._sides, self._windowed = open_validated(self.path), {}, {}
            self._pid = os.getpid()
        return self._handle

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.update(_handle=None, _sides={}, _windowed={}, _pid=None)
        return state

    def close(self) -> None:
        """Close this process's handles (they reopen on the next access)."""
        if self._pid == os.getpid():
            for handle in [self._handle, *self._sides.values()]:
                if handle is not None:
                    handle.close()
        self._handle, self._sides, self._windowed = None, {}, {}

    @functools.cached_property
    def fingerprint(self) -> str:
        """A digest of the store's content (attributes, episodes, actions, rewards, flags,
        final frames), what its side files record; it changes when the store is collected
        again with other settings."""
        f = self._file
        attrs = canonical_json([str(f.attrs[a]) if a in f.attrs else None
                                for a in FINGERPRINT_ATTRS])
        intended = [self.intended_actions_key] if self.intended_actions_key else []
        keys = (*FINGERPRINT_KEYS, *intended, *(view_keys(name)[1] for name in self.views))
        return fingerprint(b"".join([attrs.encode(), *(np.ascontiguousarray(f[key][:]).tobytes()
                                                       for key in keys)]))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The ``gymnasium.make`` keyword arguments the episodes were played with ({} if
        the store does not record them)."""
        return dict(self.provenance.get("env_kwargs") or {})

    @property
    def num_episodes(self) -> int:
        return len(self.lengths)

    @property
    def num_steps(self) -> int:
        return int(self.offsets[-1])

    @functools.cached_property
    def episode_of_step(self) -> np.ndarray:
        """[N] int64: the episode each global step belongs to."""
        return np.repeat(np.arange(self.num_episodes, dtype=np.int64), self.lengths)

    @functools.cached_property
    def step_in_episode(self) -> np.ndarray:
        """[N] int64: each global step's index t within its episode."""
        return np.arange(self.num_steps, dtype=np.int64) - self.offsets[self.episode_of_step]

    def episode_slice(self, episode: int) -> slice:
        return slice(int(self.offsets[episode]), int(self.offsets[episode + 1]))

    def _item(self, group: str, name: str) -> h5py.Group | h5py.Dataset | None:
        """``<group>/<name>`` from its side file, else from inside the store (older stores)."""
        f = self._file  # first: a new process forgets the side handles of the one before
        key = f"{group}/{name}"
        if key not in self._sides and (path := side_file(self.path, group, name)).exists():
            self._sides[key] = open_side_file(path, group, name, self.path, self.fingerprint,
                                              self.num_steps)
        return self._sides[key][key] if key in self._sides else f.get(key)

    def _dataset(self, key: str) -> h5py.Dataset:
        group, _, rest = key.partition("/")
        name, _, member = rest.partition("/")
        if group not in STEP_GROUPS:
            item = self._file.get(key)
        elif (item := self._item(group, name)) is not None and member:
            item = item.get(member)
        if not isinstance(item, h5py.Dataset):
            raise StoreError(f"{self.path}: no dataset '{key}'")
        return item

    def window(
        self, episode: int, start: int, length: int, keys: tuple[str, ...] = STEP_KEYS
    ) -> dict[str, np.ndarray]:
        """Steps ``start:start + length`` of one episode, read without touching the rest."""
        n = int(self.lengths[episode])
        if not (0 <= start and length > 0 and start + length <= n):
            raise StoreError(
                f"{self.path}: window [{start}, {start + length}) outside episode {episode} "
                f"of length {n}"
            )
        a = int(self.offsets[episode]) + start
        if self._pid != os.getpid():
            self._file  # noqa: B018  (a new process: its own handles, a fresh lookup)
        for k in keys:
            if k not in self._windowed:
                self._windowed[k] = self._dataset(k)
        return {k: self._windowed[k][a : a + length] for k in keys}

    def read(self, key: str, episode: int | None = None) -> np.ndarray:
        """A whole step dataset (``'labels/x/reward'``, ``'features/x'``, ...), or one episode."""
        d = self._dataset(key)
        return d[self.episode_slice(episode)] if episode is not None else d[:]

    def step_frame(self, index: int) -> np.ndarray:
        """The frame of global step ``index`` (0 <= index < num_steps)."""
        return self._file["frames"][index]

    def final_frame(self, episode: int) -> np.ndarray:
        """o_T of one episode, the observation after its last action."""
        return self._file["final_frames"][episode]

    def view_frames(self, name: str, episode: int) -> np.ndarray:
        """View ``name``'s T + 1 frames of one episode (the final one last)."""
        if name not in self.views:
            raise StoreError(f"{self.path}: no view '{name}'; views: {list(self.views)}")
        steps, finals = view_keys(name)
        f = self._file
        return np.concatenate([f[steps][self.episode_slice(episode)], f[finals][episode][None]])

    def episode(self, episode: int) -> Episode:
        s = self.episode_slice(episode)
        f = self._file
        keys = {name: view_keys(name) for name in self.views}
        return Episode(
            frames=f["frames"][s],
            final_frame=f["final_frames"][episode],
            actions=f["actions"][s],
            env_rewards=f["env_rewards"][s],
            terminated=f["terminated"][s],
            truncated=f["truncated"][s],
            success=bool(self.success[episode]),
            level_seed=int(self.level_seeds[episode]),
            views={name: f[steps][s] for name, (steps, _) in keys.items()},
            final_views={name: f[finals][episode] for name, (_, finals) in keys.items()},
        )

    def iter_frames(self, batch_size: int):
        """Yield ``(start, frames)`` chunks over all steps, in order, ``batch_size`` at a time."""
        d = self._file["frames"]
        for a in range(0, self.num_steps, batch_size):
            yield a, d[a : a + batch_size]

    def names(self, group: str) -> list[str]:
        """The names of ``labels`` or ``features``: side files and those inside the store."""
        inside = [k for k in self._file.get(group, {}) if not k.endswith(PARTIAL_SUFFIX)]
        return sorted({*side_names(self.path, group), *inside})

    def labels(self) -> dict[str, dict[str, Any]]:
        """Label name -> the attributes that record what produced it."""
        return {name: self.label_attrs(name) for name in self.names("labels")}

    def label_attrs(self, name: str) -> dict[str, Any]:
        item = self._item("labels", name)
        if item is None:
            raise StoreError(f"{self.path}: no label '{name}'; present: {self.names('labels')}")
        return dict(item.attrs)

    def features_attrs(self, name: str) -> dict[str, Any] | None:
        item = self._item("features", name)
        return dict(item.attrs) if item is not None else None

    def current_attrs(self, group: str, name: str) -> dict[str, Any]:
        """The attributes of ``<group>/<name>``, or {} where it is missing or unusable (a side
        file made for another store, or damaged): what a writer about to replace it needs."""
        try:
            item = self._item(group, name)
        except StoreError:
            return {}
        return dict(item.attrs) if item is not None else {}


_OPEN_STORES: weakref.WeakSet[TrajectoryStore] = weakref.WeakSet()


def close_readers(path: Path | None = None) -> None:
    """Close this process's read handles on ``path`` (every store's if None), so that they
    see side files written since; the readers reopen lazily on their next access."""
    for store in list(_OPEN_STORES):
        if path is None or store.path.resolve() == path.resolve():
            store.close()
