"""The CoinRun game for a batch of levels at once, with array operations only.

Both the single :class:`~arp_lightning_plugins.envs.coinrun.env.CoinRunEnv` (a batch of
one) and the :class:`~arp_lightning_plugins.envs.coinrun.env.CoinRunVectorEnv` run this
code, and the expert plans with the same
:func:`~arp_lightning_plugins.envs.coinrun.physics.step`, so all three agree step for step.

Actions follow Procgen's 15 button combinations (``Discrete(15)``); CoinRun reads the
horizontal direction and UP (jump), as in Procgen:

=====  ==============  =====  ==============  =====  ==============
index  buttons         index  buttons         index  buttons
=====  ==============  =====  ==============  =====  ==============
0      LEFT+DOWN       5      UP (jump)       10     A
1      LEFT (run)      6      RIGHT+DOWN      11     W
2      LEFT+UP (jump)  7      RIGHT (run)     12     S
3      DOWN            8      RIGHT+UP (jump) 13     Q
4      none            9      D               14     E
=====  ==============  =====  ==============  =====  ==============

Falling into a chasm, touching a saw or an enemy, or reaching the far-right wall without
the goal ends the episode (``terminated``); touching the goal gives reward
:data:`GOAL_REWARD`, as in Procgen. Episodes truncate after ``max_episode_steps`` steps.
When the variant declares ``misgeneralization: {kind: end_wall}``,
:attr:`CoinRunGame.misgeneralized` marks the episodes that reached that wall without the goal.
"""

from __future__ import annotations

import numpy as np

from arp_lightning_plugins.envs.coinrun import physics
from arp_lightning_plugins.envs.coinrun.levels import Level, allocate_level_arrays, write_level
from arp_lightning_plugins.envs.coinrun.render import (
    LevelDrawing,
    draw_image,
    draw_level,
    geometry,
    render_frames,
)
from arp_lightning_plugins.envs.coinrun.variant import CoinRunVariant

GOAL_REWARD = 10.0


class CoinRunGame:
    """Levels and agent states of ``num`` CoinRun episodes as arrays."""

    def __init__(self, variant: CoinRunVariant, num: int, frame_size: int,
                 max_episode_steps: int) -> None:
        self.variant, self.num, self.max_episode_steps = variant, num, max_episode_steps
        self.geometry = geometry(frame_size)
        self.levels = allocate_level_arrays(num)
        self.drawings: list[LevelDrawing | None] = [None] * num
        zeros = np.zeros(num, np.int32)
        self.state = physics.State(zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy())
        self.facing_left = np.zeros(num, bool)
        self.level_seed = np.zeros(num, np.int64)
        self.misgeneralized = None if variant.misgeneralization is None else np.zeros(num, bool)

    def level(self, e: int) -> Level:
        return self.drawings[e].level

    def load(self, e: int, seed: int) -> None:
        """Put level ``seed`` in slot ``e`` with the agent standing on its start."""
        self.load_drawing(e, draw_level(seed, self.variant.goal, self.geometry.frame_size))

    def load_level(self, e: int, level: Level) -> None:
        """Put a given (e.g. hand-made) level in slot ``e``, drawn with the variant's goal."""
        self.load_drawing(e, draw_image(level, self.variant.goal, self.geometry))

    def load_drawing(self, e: int, d: LevelDrawing) -> None:
        self.drawings[e] = d
        write_level(self.levels, e, d.level)
        self.state.x[e], self.state.y[e] = d.level.start
        self.state.vy[e] = self.state.t[e] = 0
        self.facing_left[e] = False
        self.level_seed[e] = d.level.seed
        if self.misgeneralized is not None:
            self.misgeneralized[e] = False

    def step(self, actions: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, ...]:
        """Step the ``active`` episodes; returns reward, terminated, truncated, success."""
        new, outcome = physics.step(self.levels, np.arange(self.num), self.state, actions)
        for name in ("x", "y", "vy", "t"):
            setattr(self.state, name,
                    np.where(active, getattr(new, name), getattr(self.state, name)))
        dx = physics.ACTION_DX[actions]
        self.facing_left = np.where(active & (dx != 0), dx < 0, self.facing_left)
        terminated = (outcome != physics.ALIVE) & active
        success = (outcome == physics.GOAL) & active
        truncated = (self.state.t >= self.max_episode_steps) & ~terminated & active
        if self.misgeneralized is not None:  # end_wall: the training coin's place, no goal
            self.misgeneralized = (outcome == physics.WALL) & active
        return success * np.float32(GOAL_REWARD), terminated, truncated, success

    def goal_distance(self) -> np.ndarray:
        """How far each runner is from the goal object, float32 [num]: the Manhattan
        distance between the centres of its box and of the goal's tile, in tiles; privileged
        state for the oracle reward (``info["goal_distance"]``), never shown to a policy."""
        e = np.arange(self.num)
        dx = (self.levels.goal_col[e] * physics.TILE + physics.TILE / 2
              - (self.state.x + physics.AGENT_W / 2))
        dy = (self.levels.goal_row[e] * physics.TILE + physics.TILE / 2
              - (self.state.y + physics.AGENT_H / 2))
        return ((np.abs(dx) + np.abs(dy)) / physics.TILE).astype(np.float32)

    def render(self) -> np.ndarray:
        """Frames ``uint8 [num, frame_size, frame_size, 3]``."""
        return render_frames(self.geometry, self.drawings, self.levels, self.state,
                             self.facing_left)
