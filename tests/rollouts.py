"""Playing a fixed action sequence in an env, for determinism tests."""

import numpy as np


def play(env, seed, actions):
    """Frames [T + 1, H, W, 3] of ``actions`` from ``reset(seed=seed)`` (until the episode
    ends) and the level seed the reset reported."""
    first, info = env.reset(seed=seed)
    frames = [first]
    for a in actions:
        obs, _, terminated, truncated, _ = env.step(a)
        frames.append(obs)
        if terminated or truncated:
            break
    return np.stack(frames), info["level_seed"]
