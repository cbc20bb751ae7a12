"""Gymnasium environments of CoinRun: :class:`CoinRunEnv` and the batched :class:`CoinRunVectorEnv`.

They follow the maze environments' conventions: levels work like Procgen's (each episode
draws a level seed from ``[start_level, start_level + num_levels)`` with the env's own
random generator, seeded by ``reset(seed=...)``; the level seed fixes layout, goal and
theme), ``reset(options={"level": seed})`` plays one given level, and ``info`` carries
``level_seed`` (at reset and every step) and ``success`` (every step: the goal was touched).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from plugins.envs.coinrun.game import CoinRunGame
from plugins.envs.coinrun.levels import Level
from plugins.envs.coinrun.physics import NUM_ACTIONS, State
from plugins.envs.coinrun.variant import CoinRunVariant, load_variant
from plugins.envs.maze.env import frame_space
from plugins.envs.maze.level import sample_level_seed
from plugins.envs.maze.variant import VariantError

MIN_FRAME_SIZE, MAX_FRAME_SIZE = 16, 512
VariantSource = str | os.PathLike | Mapping[str, Any] | CoinRunVariant


def build_variant(
    variant: VariantSource, start_level: int | None, num_levels: int | None,
    max_episode_steps: int | None, frame_size: int,
) -> CoinRunVariant:
    """The variant with the level range / step limit overridden where given."""
    v = load_variant(variant)
    overrides = {k: x for k, x in (("start_level", start_level), ("num_levels", num_levels),
                                   ("max_episode_steps", max_episode_steps)) if x is not None}
    for key, value in overrides.items():
        if not isinstance(value, (int, np.integer)) or value < (key == "max_episode_steps"):
            raise VariantError(f"coinrun env: {key} must be a non-negative integer, got {value!r}")
    if not isinstance(frame_size, int) or not MIN_FRAME_SIZE <= frame_size <= MAX_FRAME_SIZE:
        raise VariantError(f"coinrun env: frame_size must be an integer in [{MIN_FRAME_SIZE}, "
                           f"{MAX_FRAME_SIZE}], got {frame_size!r}")
    return dataclasses.replace(v, **{k: int(x) for k, x in overrides.items()})


def check_render_mode(render_mode: str | None) -> None:
    if render_mode not in (None, "rgb_array"):
        raise VariantError(f"coinrun env: render_mode must be 'rgb_array' or None, got "
                           f"{render_mode!r}")


class CoinRunEnv(gymnasium.Env):
    """A runner heading right past chasms, saws and enemies to the goal object; RGB frames."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}

    def __init__(
        self,
        variant: VariantSource = "coinrun_train",
        frame_size: int = 64,
        start_level: int | None = None,
        num_levels: int | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.variant = build_variant(variant, start_level, num_levels, max_episode_steps,
                                     frame_size)
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.instruction = self.variant.instruction
        self.observation_space = frame_space(frame_size)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self._game = CoinRunGame(self.variant, 1, frame_size, self.variant.max_episode_steps)
        self._frame: np.ndarray | None = None

    @property
    def level(self) -> Level:
        """The current level (layout, hazards, goal): what the exact expert reads."""
        return self._game.level(0)

    @property
    def agent_state(self) -> State:
        """The agent's ``(x, y, vy, t)`` as scalars (t: steps since reset)."""
        s = self._game.state
        return State(*(int(getattr(s, k)[0]) for k in ("x", "y", "vy", "t")))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        level = (options or {}).get("level")
        self._game.load(0, sample_level_seed(self.variant, self.np_random) if level is None
                        else int(level))
        self._frame = self._game.render()[0]
        return self._frame, {"level_seed": int(self._game.level_seed[0])}

    def step(self, action):
        reward, terminated, truncated, success = self._game.step(
            np.array([action], np.int64), np.ones(1, bool)
        )
        self._frame = self._game.render()[0]
        info = {"level_seed": int(self._game.level_seed[0]), "success": bool(success[0])}
        return self._frame, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self) -> np.ndarray | None:
        return None if self.render_mode is None else self._frame.copy()


class CoinRunVectorEnv(VectorEnv):
    """``num_envs`` CoinRun episodes stepped and rendered together; equal to as many
    :class:`CoinRunEnv`.

    Sub-env ``i`` reset with ``seed`` behaves like ``CoinRunEnv().reset(seed=seed + i)``,
    and finished sub-envs reset on the next step (Gymnasium's ``NEXT_STEP`` autoreset, as
    in ``SyncVectorEnv``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        variant: VariantSource = "coinrun_train",
        frame_size: int = 64,
        start_level: int | None = None,
        num_levels: int | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise VariantError(f"coinrun vector env: num_envs must be a positive integer, got "
                               f"{num_envs!r}")
        self.variant = build_variant(variant, start_level, num_levels, max_episode_steps,
                                     frame_size)
        check_render_mode(render_mode)
        self.num_envs, self.render_mode = num_envs, render_mode
        self.instruction = self.variant.instruction
        self.single_observation_space = frame_space(frame_size)
        self.single_action_space = spaces.Discrete(NUM_ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._game = CoinRunGame(self.variant, num_envs, frame_size,
                                 self.variant.max_episode_steps)
        self._rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self._needs_reset = np.zeros(num_envs, bool)
        self._frames: np.ndarray | None = None

    def reset(self, *, seed: int | Sequence[int] | None = None,
              options: dict[str, Any] | None = None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else seed
            if len(seeds) != self.num_envs:
                raise VariantError(
                    f"coinrun vector env: {len(seeds)} seeds for {self.num_envs} envs")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        levels = (options or {}).get("level")
        if levels is not None:
            levels = np.broadcast_to(np.asarray(levels, np.int64), (self.num_envs,))
        for e in range(self.num_envs):
            self._load(e, None if levels is None else int(levels[e]))
        self._needs_reset[:] = False
        self._frames = self._game.render()
        return self._frames, self._info({"level_seed": self._game.level_seed.copy()})

    def step(self, actions):
        actions = np.asarray(actions, np.int64)
        restarting = self._needs_reset.copy()
        for e in np.flatnonzero(restarting):
            self._load(int(e), None)
        reward, terminated, truncated, success = self._game.step(actions, ~restarting)
        self._needs_reset = terminated | truncated
        self._frames = self._game.render()
        info = self._info({"level_seed": self._game.level_seed.copy(), "success": success})
        return self._frames, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        return None if self.render_mode is None else self._frames.copy()

    def _load(self, e: int, level: int | None) -> None:
        self._game.load(e, sample_level_seed(self.variant, self._rngs[e]) if level is None
                        else level)

    def _info(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        every = np.ones(self.num_envs, bool)
        return {**values, **{f"_{k}": every for k in values}}
