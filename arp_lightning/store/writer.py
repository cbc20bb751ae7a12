"""Writing: a store once, with :class:`StoreWriter`; its labels and features as side files,
with :func:`write_step_group`.

A store is written under ``<store>.partial`` and renamed when complete, and is never opened
for writing again; :func:`write_step_group` puts what later stages compute for its steps in
side files beside it (:mod:`arp_lightning.store.sidefiles`). A full disk stops either with
one line naming the file and the bytes needed, leaving every finished file as it was.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from arp_lightning.atomic import check_space, is_full_disk, no_space, partial_path, publish
from arp_lightning.errors import StoreError
from arp_lightning.store.codecs import (
    FRAME_CHUNK,
    INTENDED_ACTIONS,
    SCHEMA_VERSION,
    action_space_to_json,
    view_keys,
)
from arp_lightning.store.lock import StoreLock
from arp_lightning.store.reader import TrajectoryStore, close_readers
from arp_lightning.store.sidefiles import write_side_file

WRITE_MARGIN = 4 << 20  # what HDF5 may still hold unwritten in its chunk caches, at most

class StoreWriter:
    """Appends episodes to ``<path>.partial`` and renames it to ``path`` on :meth:`close`.

    Use as a context manager: leaving the block by an exception deletes the partial
    file, so only a completely written store ever carries the final name; a full disk is
    one line (:func:`~arp_lightning.atomic.no_space`). ``provenance``
    (JSON-able) records what wrote the store (``arp collect``: env, ``env_kwargs``, expert,
    split, ``fingerprint``). ``views`` names extra camera views (the wrist camera, section
    4.2) recorded beside the frames, each with the frames' shape, under
    ``views/<name>/frames`` and ``views/<name>/final_frames``. With ``intended_actions``
    each episode also gives the actions its expert meant (``intended_actions``, the shape
    of ``actions``: the labels of an expert that executes deliberate mistakes).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        env_id: str,
        instruction: str,
        action_space: Any,
        frame_shape: tuple[int, int, int],
        compression: str = "gzip",
        compression_opts: int | None = 4,
        provenance: Mapping[str, Any] | None = None,
        views: Sequence[str] = (),
        intended_actions: bool = False,
    ) -> None:
        self.path = Path(path)
        self.partial = partial_path(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._space_json = action_space_to_json(action_space)
        discrete = json.loads(self._space_json)["type"] == "Discrete"
        self._file = h5py.File(self.partial, "w")
        f = self._file
        f.attrs.update(
            schema_version=SCHEMA_VERSION,
            env_id=env_id,
            instruction=instruction,
            action_space=self._space_json,
            frame_shape=np.asarray(frame_shape, np.int64),
            complete=False,
        )
        if provenance is not None:
            f.attrs["provenance"] = json.dumps(dict(provenance), sort_keys=True)
        h, w, c = frame_shape
        image = dict(compression=compression, compression_opts=compression_opts, shuffle=False)
        if compression != "gzip":
            image.pop("compression_opts")
        self.views = tuple(views)
        if len(set(self.views)) != len(self.views) or not all(
                name and "/" not in name for name in self.views):
            self.abort()
            raise StoreError(f"{self.path}: views must be distinct names without '/', got "
                             f"{list(self.views)}")
        for frames_key, finals_key in [("frames", "final_frames"), *map(view_keys, self.views)]:
            f.create_dataset(frames_key, (0, h, w, c), np.uint8, maxshape=(None, h, w, c),
                             chunks=(FRAME_CHUNK, h, w, c), **image)
            f.create_dataset(finals_key, (0, h, w, c), np.uint8, maxshape=(None, h, w, c),
                             chunks=(1, h, w, c), **image)
        self.action_keys = ("actions", INTENDED_ACTIONS) if intended_actions else ("actions",)
        for key in self.action_keys:
            if discrete:
                f.create_dataset(key, (0,), np.int64, maxshape=(None,), chunks=(4096,))
            else:
                (dim,) = json.loads(self._space_json)["shape"]
                f.create_dataset(key, (0, dim), np.float32, maxshape=(None, dim),
                                 chunks=(4096, dim))
        for key, dtype in (("env_rewards", np.float32), ("terminated", bool), ("truncated", bool)):
            f.create_dataset(key, (0,), dtype, maxshape=(None,), chunks=(4096,))
        ep = f.create_group("episodes")
        ep.create_dataset("offsets", data=np.zeros(1, np.int64), maxshape=(None,), chunks=(1024,))
        for key, dtype in (("length", np.int64), ("success", bool), ("level_seed", np.int64)):
            ep.create_dataset(key, (0,), dtype, maxshape=(None,), chunks=(1024,))
        self.frame_shape = (h, w, c)
        self.num_episodes = 0
        self.num_steps = 0

    def add_episode(
        self,
        frames: np.ndarray,
        actions: np.ndarray,
        env_rewards: np.ndarray,
        terminated: bool,
        truncated: bool,
        success: bool,
        level_seed: int,
        views: Mapping[str, np.ndarray] | None = None,
        intended_actions: np.ndarray | None = None,
    ) -> None:
        """Append one episode: ``frames`` holds T + 1 observations for T actions, and
        ``views`` as many frames of each of the writer's ``views``; ``intended_actions``
        (T, as ``actions``) if and only if the writer records them."""
        frames = np.asarray(frames)
        actions = np.asarray(actions)
        records = INTENDED_ACTIONS in self.action_keys
        if (intended_actions is not None) != records:
            raise StoreError(f"{self.path}: the store {'records' if records else 'has no'} "
                             f"intended_actions, the episode {'lacks' if records else 'gives'} "
                             "them")
        if intended_actions is not None:
            intended_actions = np.asarray(intended_actions)
            if intended_actions.shape != actions.shape:
                raise StoreError(f"{self.path}: intended_actions {intended_actions.shape} "
                                 f"must have the shape of actions {actions.shape}")
        env_rewards = np.asarray(env_rewards, np.float32)
        views = {name: np.asarray(v) for name, v in (views or {}).items()}
        t = len(actions)
        if t == 0:
            raise StoreError(f"{self.path}: an episode needs at least one action")
        if sorted(views) != sorted(self.views):
            raise StoreError(f"{self.path}: the episode's views are {sorted(views)}, the "
                             f"store's {sorted(self.views)}")
        for name, values in {"frames": frames, **views}.items():
            if values.dtype != np.uint8 or values.shape != (t + 1, *self.frame_shape):
                raise StoreError(
                    f"{self.path}: {name} must be uint8 of shape {(t + 1, *self.frame_shape)} "
                    f"for {t} actions, got {values.dtype} {values.shape}"
                )
        if env_rewards.shape != (t,):
            raise StoreError(f"{self.path}: env_rewards must have shape ({t},)")
        size = sum(v.nbytes for v in (frames, actions, env_rewards, *views.values(),
                                      *([] if intended_actions is None else [intended_actions])))
        with self._space_for(size + WRITE_MARGIN):
            self._append(frames, actions, env_rewards, terminated, truncated, success,
                         level_seed, views, intended_actions)

    def _append(self, frames, actions, env_rewards, terminated, truncated, success,
                level_seed, views, intended_actions) -> None:
        f = self._file
        t = len(actions)
        n0, n1 = self.num_steps, self.num_steps + t
        done_flags = np.zeros(t, bool)
        view_steps = {view_keys(name)[0]: v[:-1] for name, v in views.items()}
        view_finals = {view_keys(name)[1]: v[-1:] for name, v in views.items()}
        intended = {} if intended_actions is None else {INTENDED_ACTIONS: intended_actions}
        for key, values in (
            ("frames", frames[:-1]),
            *view_steps.items(),
            ("actions", actions),
            *intended.items(),
            ("env_rewards", env_rewards),
            ("terminated", _last_flag(done_flags, terminated)),
            ("truncated", _last_flag(done_flags, truncated)),
        ):
            d = f[key]
            d.resize(n1, axis=0)
            d[n0:n1] = values
        e = self.num_episodes
        for key, value in (
            ("final_frames", frames[-1:]),
            *view_finals.items(),
            ("episodes/length", [t]),
            ("episodes/success", [success]),
            ("episodes/level_seed", [level_seed]),
        ):
            d = f[key]
            d.resize(e + 1, axis=0)
            d[e : e + 1] = value
        offsets = f["episodes/offsets"]
        offsets.resize(e + 2, axis=0)
        offsets[e + 1] = n1
        self.num_episodes, self.num_steps = e + 1, n1

    @contextlib.contextmanager
    def _space_for(self, needed: int):
        """Stop with one line, removing the partial file, when the disk lacks ``needed``
        bytes before the block (HDF5 is not let near a full disk: it cannot close a file
        whose write failed) or fills up inside it all the same."""
        try:
            check_space(self.path, needed)
            yield
        except StoreError:
            self.abort()
            raise
        except Exception as exc:
            if not is_full_disk(exc):
                raise
            error = no_space(self.path, needed)
            self.abort()
            raise error from exc

    def close(self) -> Path:
        """Mark the file complete and give it its final name."""
        if self.num_episodes == 0:
            self.abort()
            raise StoreError(f"{self.path}: no episodes were written")
        with self._space_for(WRITE_MARGIN):
            self._file.attrs["complete"] = True
            self._file.close()
            publish(self.partial, self.path)
        return self.path

    def abort(self) -> None:
        if self._file.id.valid:
            with contextlib.suppress(OSError, RuntimeError):  # a full disk fails the flush too
                self._file.close()
        self.partial.unlink(missing_ok=True)

    def __enter__(self) -> StoreWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _last_flag(zeros: np.ndarray, flag: bool) -> np.ndarray:
    out = zeros.copy()
    out[-1] = bool(flag)
    return out


def write_step_group(
    path: str | os.PathLike,
    group: str,
    name: str,
    arrays: Mapping[str, np.ndarray] | np.ndarray,
    attrs: Mapping[str, Any],
) -> Path:
    """Write ``<group>/<name>`` (labels or features) of a finished store as its side file,
    atomically, replacing an older one; the store itself is not touched. The store's lock is
    held exclusively meanwhile (re-entrant for a stage that holds it). Returns the side file.
    """
    path = Path(path)
    with StoreLock([path], exclusive=True):
        store = TrajectoryStore(path)
        num_steps, fingerprint = store.num_steps, store.fingerprint
        store.close()
        written = write_side_file(path, fingerprint, num_steps, group, name, arrays, attrs)
        close_readers(path)  # this process's readers reopen and see it
    return written
