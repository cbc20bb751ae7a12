"""Tiny labelled trajectory stores for the policy tests (random frames, known values)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces

from arp_lightning.store import StoreWriter, write_step_group


def write_tiny_store(
    path: Path, lengths=(3, 6, 2, 5), size: int = 16, seed: int = 0, label: str = "arp",
    num_actions: int = 15,
) -> Path:
    """Episodes whose frame at step t of episode e is filled with the value 10 * e + t + 1
    (so windows are recognisable), random actions of ``Discrete(num_actions)``, reward 1 per
    step, return-to-go labels."""
    rng = np.random.default_rng(seed)
    with StoreWriter(
        path, env_id="tiny", instruction="collect the cheese",
        action_space=spaces.Discrete(num_actions), frame_shape=(size, size, 3),
    ) as writer:
        for e, t in enumerate(lengths):
            frames = np.stack(
                [np.full((size, size, 3), 10 * e + i + 1, np.uint8) for i in range(t + 1)]
            )
            writer.add_episode(frames, rng.integers(0, num_actions, t), np.zeros(t), True, False,
                               True, level_seed=e)
    rewards = np.ones(sum(lengths), np.float32)
    returns = np.concatenate([np.arange(t, 0, -1) for t in lengths]).astype(np.float32)
    write_step_group(path, "labels", label, {"reward": rewards, "return": returns}, {})
    return path
