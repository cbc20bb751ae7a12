"""The trajectory store: one HDF5 file per split holding many expert episodes.

Layout (schema version :data:`SCHEMA_VERSION`), N steps over E episodes::

    /                 attrs: schema_version, env_id, instruction, action_space (JSON),
                             frame_shape [H, W, 3], complete, provenance (JSON, optional:
                             what wrote the store, e.g. ``arp collect``'s env_kwargs)
    frames            (N, H, W, 3) uint8   o_t, the observation the action a_t was taken on
    final_frames      (E, H, W, 3) uint8   o_T, the observation after an episode's last action
    actions           (N,) int64 | (N, d) float32
    env_rewards       (N,) float32
    terminated        (N,) bool
    truncated         (N,) bool
    episodes/offsets  (E + 1,) int64       steps of episode e are offsets[e]:offsets[e + 1]
    episodes/length   (E,) int64
    episodes/success  (E,) bool
    episodes/level_seed (E,) int64
    labels/<name>/reward, labels/<name>/return   (N,) float32, attrs say what made them
    features/<name>   (N, D) float32 | float16 image embeddings, or (N, h, w, C) float16
                      patch tokens (attrs "kind": embedding | patches), attrs say what made them

A paper trajectory (o_0, a_0, ..., o_T) of T actions is T steps plus one final frame.

Writers and readers in different processes coordinate through ``<store>.lock``
(:class:`StoreLock`): a writer (``arp collect``, ``arp label``) holds it exclusively for its
whole run, readers that stay open (the fit DataModules) hold it shared, so a second writer,
or a writer beside a running fit, stops at once with one line naming the holder.
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import functools
import json
import os
import sys
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

SCHEMA_VERSION = 1
PARTIAL_SUFFIX = ".partial"
LOCK_SUFFIX = ".lock"
STEP_KEYS = ("frames", "actions", "env_rewards", "terminated", "truncated")
EPISODE_KEYS = ("offsets", "length", "success", "level_seed")
ROOT_ATTRS = ("schema_version", "env_id", "instruction", "action_space", "frame_shape")
FRAME_CHUNK = 16
CHUNK_BYTES = 1 << 16  # per-step item chunks (features, patch tokens)


class StoreError(ValueError):
    """A store that cannot be read or written as asked; the message names the file."""


class StoreBusyError(StoreError):
    """Another process holds the store's lock in a conflicting mode."""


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


def action_space_to_json(space: Any) -> str:
    """Serialize a Gymnasium ``Discrete`` or ``Box`` action space for the store's attrs."""
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return json.dumps({"type": "Discrete", "n": int(space.n), "start": int(space.start)})
    if isinstance(space, spaces.Box):
        return json.dumps(
            {
                "type": "Box",
                "low": space.low.tolist(),
                "high": space.high.tolist(),
                "shape": list(space.shape),
            }
        )
    raise StoreError(f"action space {space} is not Discrete or Box")


def action_space_from_json(text: str) -> Any:
    from gymnasium import spaces

    d = json.loads(text)
    if d["type"] == "Discrete":
        return spaces.Discrete(d["n"], start=d["start"])
    return spaces.Box(np.array(d["low"], np.float32), np.array(d["high"], np.float32))


@dataclass(frozen=True)
class Episode:
    """One episode read back whole."""

    frames: np.ndarray
    final_frame: np.ndarray
    actions: np.ndarray
    env_rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    success: bool
    level_seed: int


class StoreWriter:
    """Appends episodes to ``<path>.partial`` and renames it to ``path`` on :meth:`close`.

    Use as a context manager: leaving the block by an exception deletes the partial
    file, so only a completely written store ever carries the final name. ``provenance``
    (JSON-able) records what wrote the store (``arp collect``: env, ``env_kwargs``, expert,
    split, ``fingerprint``).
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
    ) -> None:
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + PARTIAL_SUFFIX)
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
        f.create_dataset(
            "frames", (0, h, w, c), np.uint8, maxshape=(None, h, w, c),
            chunks=(FRAME_CHUNK, h, w, c), **image,
        )
        f.create_dataset(
            "final_frames", (0, h, w, c), np.uint8, maxshape=(None, h, w, c),
            chunks=(1, h, w, c), **image,
        )
        if discrete:
            f.create_dataset("actions", (0,), np.int64, maxshape=(None,), chunks=(4096,))
        else:
            (dim,) = json.loads(self._space_json)["shape"]
            f.create_dataset(
                "actions", (0, dim), np.float32, maxshape=(None, dim), chunks=(4096, dim)
            )
        for key, dtype in (("env_rewards", np.float32), ("terminated", bool), ("truncated", bool)):
            f.create_dataset(key, (0,), dtype, maxshape=(None,), chunks=(4096,))
        ep = f.create_group("episodes")
        ep.create_dataset("offsets", data=np.zeros(1, np.int64), maxshape=(None,), chunks=(1024,))
        for key, dtype in (("length", np.int64), ("success", bool), ("level_seed", np.int64)):
            ep.create_dataset(key, (0,), dtype, maxshape=(None,), chunks=(1024,))
        f.create_group("labels")
        f.create_group("features")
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
    ) -> None:
        """Append one episode: ``frames`` holds T + 1 observations for T actions."""
        frames = np.asarray(frames)
        actions = np.asarray(actions)
        env_rewards = np.asarray(env_rewards, np.float32)
        t = len(actions)
        if t == 0:
            raise StoreError(f"{self.path}: an episode needs at least one action")
        if frames.dtype != np.uint8 or frames.shape != (t + 1, *self.frame_shape):
            raise StoreError(
                f"{self.path}: frames must be uint8 of shape {(t + 1, *self.frame_shape)} "
                f"for {t} actions, got {frames.dtype} {frames.shape}"
            )
        if env_rewards.shape != (t,):
            raise StoreError(f"{self.path}: env_rewards must have shape ({t},)")
        f = self._file
        n0, n1 = self.num_steps, self.num_steps + t
        done_flags = np.zeros(t, bool)
        for key, values in (
            ("frames", frames[:-1]),
            ("actions", actions),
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

    def close(self) -> Path:
        """Mark the file complete and give it its final name."""
        if self.num_episodes == 0:
            self.abort()
            raise StoreError(f"{self.path}: no episodes were written")
        self._file.attrs["complete"] = True
        self._file.close()
        os.replace(self.partial, self.path)
        return self.path

    def abort(self) -> None:
        if self._file.id.valid:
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


class TrajectoryStore:
    """Read access to one store file, validated on open.

    The HDF5 handle is opened lazily per process, so a store can be handed to
    DataLoader workers (fork or spawn) and each worker opens its own handle.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._handle: h5py.File | None = None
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

    @property
    def _file(self) -> h5py.File:
        if self._handle is None or self._pid != os.getpid():
            self._handle = _open_validated(self.path)
            self._pid = os.getpid()
        return self._handle

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_handle"], state["_pid"] = None, None
        return state

    def close(self) -> None:
        if self._handle is not None and self._pid == os.getpid():
            self._handle.close()
        self._handle = None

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
        return {k: self._file[k][a : a + length] for k in keys}

    def read(self, key: str, episode: int | None = None) -> np.ndarray:
        """A whole step dataset (``'labels/x/reward'``, ``'features/x'``, ...), or one episode."""
        if key not in self._file:
            raise StoreError(f"{self.path}: no dataset '{key}'")
        d = self._file[key]
        return d[self.episode_slice(episode)] if episode is not None else d[:]

    def step_frame(self, index: int) -> np.ndarray:
        """The frame of global step ``index`` (0 <= index < num_steps)."""
        return self._file["frames"][index]

    def final_frame(self, episode: int) -> np.ndarray:
        """o_T of one episode, the observation after its last action."""
        return self._file["final_frames"][episode]

    def episode(self, episode: int) -> Episode:
        s = self.episode_slice(episode)
        f = self._file
        return Episode(
            frames=f["frames"][s],
            final_frame=f["final_frames"][episode],
            actions=f["actions"][s],
            env_rewards=f["env_rewards"][s],
            terminated=f["terminated"][s],
            truncated=f["truncated"][s],
            success=bool(self.success[episode]),
            level_seed=int(self.level_seeds[episode]),
        )

    def iter_frames(self, batch_size: int):
        """Yield ``(start, frames)`` chunks over all steps, in order, ``batch_size`` at a time."""
        d = self._file["frames"]
        for a in range(0, self.num_steps, batch_size):
            yield a, d[a : a + batch_size]

    def labels(self) -> dict[str, dict[str, Any]]:
        """Label name -> the attributes that record what produced it."""
        return {
            k: dict(g.attrs)
            for k, g in self._file["labels"].items()
            if not k.endswith(PARTIAL_SUFFIX)
        }

    def label_attrs(self, name: str) -> dict[str, Any]:
        key = f"labels/{name}"
        if key not in self._file:
            raise StoreError(
                f"{self.path}: no label '{name}'; present: {sorted(self._file['labels'])}"
            )
        return dict(self._file[key].attrs)

    def features_attrs(self, name: str) -> dict[str, Any] | None:
        key = f"features/{name}"
        return dict(self._file[key].attrs) if key in self._file else None


_OPEN_STORES: weakref.WeakSet[TrajectoryStore] = weakref.WeakSet()


def close_readers(path: Path | None = None) -> None:
    """Close this process's read handles on ``path`` (every store's if None): HDF5 refuses a
    writer beside them, in this process or another. The readers reopen lazily on their next
    access."""
    for store in list(_OPEN_STORES):
        if path is None or store.path.resolve() == path.resolve():
            store.close()


def _h5_file(path: Path, mode: str) -> h5py.File:
    """``h5py.File(path, mode)``; HDF5's own file lock held by another process is one line."""
    try:
        return h5py.File(path, mode)
    except BlockingIOError:
        raise StoreBusyError(f"{path}: open in another process (HDF5 file lock); wait for "
                             "it to finish, then rerun") from None


def _open_validated(path: Path) -> h5py.File:
    if not path.exists():
        partial = path.with_name(path.name + PARTIAL_SUFFIX)
        hint = f" (an unfinished {partial.name} exists: rerun the stage)" * partial.exists()
        raise StoreError(f"{path}: store not found{hint}")
    try:
        f = _h5_file(path, "r")
    except OSError as exc:
        raise StoreError(
            f"{path}: not a readable HDF5 store (truncated or corrupt): {exc}"
        ) from None
    try:
        _validate(f, path)
    except StoreError:
        f.close()
        raise
    return f


def _validate(f: h5py.File, path: Path) -> None:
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
    for k in ("final_frames", "episodes/success", "episodes/level_seed"):
        if len(f[k]) != e:
            raise StoreError(f"{path}: '{k}' has {len(f[k])} entries for {e} episodes")
    shape = tuple(int(x) for x in f.attrs["frame_shape"])
    if f["frames"].shape[1:] != shape or f["frames"].dtype != np.uint8:
        raise StoreError(f"{path}: frames are {f['frames'].dtype} {f['frames'].shape[1:]}, "
                         f"attrs say uint8 {shape}")
    for group in ("labels", "features"):
        for name, item in f.get(group, {}).items():
            if name.endswith(PARTIAL_SUFFIX):
                continue
            datasets = item.values() if isinstance(item, h5py.Group) else [item]
            for d in datasets:
                if len(d) != n:
                    raise StoreError(f"{path}: '{group}/{name}' has {len(d)} steps, store has {n}")


def write_step_group(
    path: str | os.PathLike,
    group: str,
    name: str,
    arrays: Mapping[str, np.ndarray] | np.ndarray,
    attrs: Mapping[str, Any],
) -> None:
    """Write ``<group>/<name>`` (labels or features) into a finished store, atomically.

    The data goes to ``<group>/.<name>.partial`` first and is moved to its name only when
    complete, replacing an older version; an interrupted write leaves the old one intact.
    The store's lock is held exclusively meanwhile (re-entrant for a stage that holds it).
    """
    path = Path(path)
    with StoreLock([path], exclusive=True):
        _write_step_group(path, group, name, arrays, attrs)


def _write_step_group(path: Path, group: str, name: str,
                      arrays: Mapping[str, np.ndarray] | np.ndarray,
                      attrs: Mapping[str, Any]) -> None:
    n = TrajectoryStore(path).num_steps
    close_readers(path)
    items = arrays.items() if isinstance(arrays, Mapping) else [(None, arrays)]
    for key, values in items:
        if len(values) != n:
            where = f"{group}/{name}" + (f"/{key}" if key else "")
            raise StoreError(f"{path}: {where} has {len(values)} rows for {n} steps")
    tmp = f"{group}/.{name}{PARTIAL_SUFFIX}"
    final = f"{group}/{name}"
    with _h5_file(path, "r+") as f:
        if tmp in f:
            del f[tmp]
        if isinstance(arrays, Mapping):
            g = f.create_group(tmp)
            for key, values in arrays.items():
                g.create_dataset(key, data=values, chunks=step_chunks(values))
            target = g
        else:
            target = f.create_dataset(tmp, data=arrays, chunks=step_chunks(arrays))
        target.attrs.update({k: _attr(v) for k, v in attrs.items()})
        f.flush()
        if final in f:
            del f[final]
        f.move(tmp, final)


def step_chunks(values: np.ndarray) -> tuple[int, ...] | bool:
    """HDF5 chunks of whole steps, about 64 KiB each, for per-step items of more than one
    value (patch tokens, embeddings): a training window reads a chunk or two, never a
    slice across many; one-value steps get h5py's own choice."""
    row = values[0].nbytes if len(values) else 0
    if values.ndim < 2 or row == 0:
        return True
    return (max(1, min(len(values), CHUNK_BYTES // row)), *values.shape[1:])


def _attr(value: Any) -> Any:
    return json.dumps(value) if isinstance(value, (dict, list, tuple)) else value
