"""Small stores for tests: deterministic episodes with distinguishable frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces

from arp_lightning.store import StoreWriter

FRAME_SHAPE = (8, 8, 3)


def make_episode(seed: int, length: int) -> dict:
    """Frame t of an episode has every pixel equal to (seed * 16 + t) % 256."""
    values = (seed * 16 + np.arange(length + 1)) % 256
    frames = np.broadcast_to(values[:, None, None, None], (length + 1, *FRAME_SHAPE))
    return dict(
        frames=frames.astype(np.uint8),
        actions=(np.arange(length) + seed) % 15,
        env_rewards=np.r_[np.zeros(length - 1), 10.0].astype(np.float32),
        terminated=True,
        truncated=False,
        success=seed % 2 == 0,
        level_seed=1000 + seed,
    )


def write_store(path: Path, lengths=(5, 3, 7), views: tuple[str, ...] = ()) -> list[dict]:
    """Episodes of :func:`make_episode`; each of ``views`` (extra camera views) has the
    frames' negative, 255 - value, so no pixel of a view equals the front frame's."""
    episodes = [make_episode(i, n) for i, n in enumerate(lengths)]
    for ep in episodes:
        if views:
            ep["views"] = {name: 255 - ep["frames"] for name in views}
    with StoreWriter(
        path,
        env_id="arp/Test-v0",
        instruction="collect the coin",
        action_space=spaces.Discrete(15),
        frame_shape=FRAME_SHAPE,
        views=views,
    ) as writer:
        for ep in episodes:
            writer.add_episode(**ep)
    return episodes
