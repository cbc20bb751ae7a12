"""Replaying a store's episodes in their env: what the env's ``info`` said at each stored frame.

A store records every episode's level seed and actions, and in its provenance the env's id
and keyword arguments. The games are deterministic, so playing the actions from
``reset(options={"level": seed})`` gives the stored frames back, and with them the env's
privileged state at each frame (``info["goal_distance"]``), which the diagnostic ``oracle``
reward labels instead of the pixels (:class:`~arp_lightning.reward.StateReward`). Every
replayed frame is compared with the stored one, so a store collected with another version of
the env is one line naming the store, the episode and the step, never a wrong label.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium
import numpy as np

from arp_lightning.errors import StoreError
from arp_lightning.store import TrajectoryStore


def replayed_info(store: TrajectoryStore, key: str, batch_size: int = 64,
                  progress: Callable[[int], object] | None = None) -> np.ndarray:
    """``info[key]`` of every stored frame o_t (t < T of each episode), float32 [num_steps],
    replaying ``batch_size`` episodes at a time in one vector env; ``progress(n)`` is called
    with the frames done."""
    values = np.zeros(store.num_steps, np.float32)
    for first in range(0, store.num_episodes, batch_size):
        episodes = range(first, min(first + batch_size, store.num_episodes))
        _replay_batch(store, key, list(episodes), values)
        if progress is not None:
            progress(int(store.lengths[list(episodes)].sum()))
    return values


def _replay_batch(store: TrajectoryStore, key: str, episodes: list[int],
                  values: np.ndarray) -> None:
    """Replay ``episodes`` together, writing their frames' ``info[key]`` into ``values``."""
    played = [store.episode(e) for e in episodes]
    envs = gymnasium.make_vec(store.env_id, num_envs=len(played),
                              vectorization_mode="vector_entry_point", **store.env_kwargs)
    try:
        obs, info = envs.reset(seed=0, options={"level": [p.level_seed for p in played]})
        idle = np.zeros_like(envs.single_action_space.sample())
        for t in range(max(len(p.actions) for p in played)):
            for i, (episode, p) in enumerate(zip(episodes, played, strict=True)):
                if t < len(p.actions):
                    _check_frame(store, episode, t, p.frames[t], obs[i])
                    values[store.offsets[episode] + t] = _info_value(info, key, i, store)
            actions = np.stack([p.actions[t] if t < len(p.actions) else idle for p in played])
            obs, _, _, _, info = envs.step(actions.astype(envs.single_action_space.dtype))
    finally:
        envs.close()


def _check_frame(store: TrajectoryStore, episode: int, t: int, stored: np.ndarray,
                 replayed: np.ndarray) -> None:
    if not np.array_equal(stored, replayed):
        raise StoreError(
            f"{store.path}: episode {episode} (level {int(store.level_seeds[episode])}) "
            f"replays to another frame at step {t}: the store was collected with another "
            f"version of {store.env_id}; collect it again"
        )


def _info_value(info: dict, key: str, i: int, store: TrajectoryStore) -> float:
    if key not in info:
        raise StoreError(f"{store.path}: {store.env_id} reports no info[{key!r}] (it has "
                         f"{sorted(k for k in info if not k.startswith('_'))})")
    return float(info[key][i])
