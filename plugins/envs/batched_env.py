"""Gymnasium environments over a batched game core: one env (batch 1) and a vector env (batch N).

Every game here is a core that plays a batch of levels with array operations
(:class:`GameCore`); :class:`BatchedGameEnv` runs it with batch 1 and
:class:`BatchedGameVectorEnv` with batch ``num_envs``, so both agree step for step. A game
subclasses the two with its :class:`GameSpec`.

Levels work like Procgen's: each episode draws a level seed from
``[start_level, start_level + num_levels)`` with the env's own random generator (seeded by
``reset(seed=...)``), and the level seed fixes everything about the level.
``reset(options={"level": seed})`` plays one given level instead. ``info`` carries
``level_seed`` and ``goal_distance`` (at reset and at every step: how far the agent is from
the instructed goal, privileged state that only the diagnostic ``oracle`` reward reads),
``success`` (at every step: the goal was touched) and, where the variant declares
``misgeneralization``, ``misgeneralized`` (at every step: the episode has reached the
training goal's place without success; absent otherwise).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Protocol

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from arp_lightning_plugins.envs.variants import VariantError, VariantFormat

MAX_FRAME_SIZE = 512
VariantSource = str | os.PathLike | Mapping[str, Any]


class GameCore(Protocol):
    """A game playing a batch of levels; ``level_seed`` is ``int64 [batch]``."""

    level_seed: np.ndarray
    # bool [batch] after a step: reached the training goal's place without success; None or
    # absent when the variant declares no misgeneralization
    misgeneralized: np.ndarray | None

    def load(self, e: int, seed: int) -> None:
        """Start batch entry ``e`` on the level of ``seed``."""

    def step(self, actions: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, ...]:
        """Step the ``active`` entries; ``(reward, terminated, truncated, success)``."""

    def render(self) -> np.ndarray:
        """Frames ``uint8 [batch, frame_size, frame_size, 3]``."""

    def goal_distance(self) -> np.ndarray:
        """How far each agent is from its instructed goal, ``float32 [batch]`` (the game's
        own measure: a path length, tiles)."""


@dataclasses.dataclass(frozen=True)
class GameSpec:
    """What a game gives the environments: its variants, its core and its limits."""

    name: str  # errors read "<name> env: ..."
    variants: VariantFormat
    core: Callable[[Any, int, int, int], GameCore]  # (variant, batch, frame_size, max_steps)
    num_actions: int
    default_variant: str
    min_frame_size: Callable[[Any], int]  # of the variant
    frame_size_note: str = ""  # why the minimum, as " (...)"


def frame_space(frame_size: int) -> spaces.Box:
    return spaces.Box(0, 255, (frame_size, frame_size, 3), np.uint8)


def sample_level_seed(variant: Any, rng: np.random.Generator) -> int:
    """A level seed of the variant's range, Procgen style (``num_levels=0``: unbounded)."""
    if variant.num_levels == 0:
        return int(rng.integers(variant.start_level, 2**31 - 1))
    return variant.start_level + int(rng.integers(variant.num_levels))


def build_variant(
    game: GameSpec, variant: VariantSource | None, start_level: int | None,
    num_levels: int | None, max_episode_steps: int | None,
) -> Any:
    """The variant (the game's default if None) with the level range / step limit overridden
    where given."""
    v = game.variants.load(game.default_variant if variant is None else variant)
    overrides = {k: x for k, x in (("start_level", start_level), ("num_levels", num_levels),
                                   ("max_episode_steps", max_episode_steps)) if x is not None}
    for key, value in overrides.items():
        if not isinstance(value, (int, np.integer)) or value < (key == "max_episode_steps"):
            raise VariantError(
                f"{game.name} env: {key} must be a non-negative integer, got {value!r}"
            )
    return dataclasses.replace(v, **{k: int(x) for k, x in overrides.items()})


def check_frame_size(game: GameSpec, frame_size: int, variant: Any) -> None:
    low = game.min_frame_size(variant)
    if not isinstance(frame_size, int) or not low <= frame_size <= MAX_FRAME_SIZE:
        raise VariantError(
            f"{game.name} env: frame_size must be an integer in [{low}, {MAX_FRAME_SIZE}]"
            f"{game.frame_size_note}, got {frame_size!r}"
        )


def check_render_mode(game: GameSpec, render_mode: str | None) -> None:
    if render_mode not in (None, "rgb_array"):
        raise VariantError(f"{game.name} env: render_mode must be 'rgb_array' or None, got "
                           f"{render_mode!r}")


def reset_info(core: GameCore) -> dict[str, np.ndarray]:
    """``level_seed`` and ``goal_distance``: what every frame's ``info`` carries."""
    return {"level_seed": core.level_seed.copy(), "goal_distance": core.goal_distance()}


def step_info(core: GameCore, success: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`reset_info`, ``success`` and, if the variant declares it, ``misgeneralized``."""
    info = {**reset_info(core), "success": success}
    misgeneralized = getattr(core, "misgeneralized", None)
    if misgeneralized is not None:
        info["misgeneralized"] = misgeneralized.copy()
    return info


class _GameRunner:
    """What both environments do with the core: build it, load levels into it."""

    game: ClassVar[GameSpec]
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 15}

    def _start_game(
        self, batch: int, variant: VariantSource | None, frame_size: int,
        start_level: int | None, num_levels: int | None, max_episode_steps: int | None,
        render_mode: str | None,
    ) -> tuple[spaces.Box, spaces.Discrete]:
        """Set the variant, instruction, render mode and core; the single spaces."""
        self.variant = build_variant(self.game, variant, start_level, num_levels,
                                     max_episode_steps)
        check_frame_size(self.game, frame_size, self.variant)
        check_render_mode(self.game, render_mode)
        self.render_mode = render_mode
        self.instruction = self.variant.instruction
        self._core = self.game.core(self.variant, batch, frame_size,
                                    self.variant.max_episode_steps)
        return frame_space(frame_size), spaces.Discrete(self.game.num_actions)

    def _load(self, e: int, rng: np.random.Generator, level: int | None) -> None:
        """Start entry ``e`` on ``level``, or on one drawn with ``rng`` if None."""
        self._core.load(e, sample_level_seed(self.variant, rng) if level is None else int(level))


class BatchedGameEnv(_GameRunner, gymnasium.Env):
    """The game as one Gymnasium env: RGB frames, ``Discrete(num_actions)``."""

    def __init__(
        self,
        variant: VariantSource | None = None,
        frame_size: int = 64,
        start_level: int | None = None,
        num_levels: int | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.observation_space, self.action_space = self._start_game(
            1, variant, frame_size, start_level, num_levels, max_episode_steps, render_mode
        )
        self._frame: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._load(0, self.np_random, (options or {}).get("level"))
        self._frame = self._core.render()[0]
        return self._frame, {k: v[0].item() for k, v in reset_info(self._core).items()}

    @property
    def level_seed(self) -> int:
        """The level being played (what ``reset`` reported in ``info["level_seed"]``)."""
        return int(self._core.level_seed[0])

    def step(self, action):
        reward, terminated, truncated, success = self._core.step(
            np.array([action], np.int64), np.ones(1, bool)
        )
        self._frame = self._core.render()[0]
        info = {k: v[0].item() for k, v in step_info(self._core, success).items()}
        return self._frame, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self) -> np.ndarray | None:
        return None if self.render_mode is None else self._frame.copy()


class BatchedGameVectorEnv(_GameRunner, VectorEnv):
    """``num_envs`` games stepped and rendered together; equal to as many single envs.

    Sub-env ``i`` reset with ``seed`` behaves like the single env's ``reset(seed=seed + i)``,
    and finished sub-envs reset on the next step (Gymnasium's ``NEXT_STEP`` autoreset, as in
    ``SyncVectorEnv``).
    """

    metadata: ClassVar[dict[str, Any]] = {**_GameRunner.metadata,
                                          "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        variant: VariantSource | None = None,
        frame_size: int = 64,
        start_level: int | None = None,
        num_levels: int | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise VariantError(f"{self.game.name} vector env: num_envs must be a positive "
                               f"integer, got {num_envs!r}")
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = self._start_game(
            num_envs, variant, frame_size, start_level, num_levels, max_episode_steps,
            render_mode,
        )
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self._needs_reset = np.zeros(num_envs, bool)
        self._frames: np.ndarray | None = None

    def reset(self, *, seed: int | Sequence[int] | None = None,
              options: dict[str, Any] | None = None):
        if seed is not None:
            scalar = isinstance(seed, (int, np.integer))
            seeds = [int(seed) + i for i in range(self.num_envs)] if scalar else list(seed)
            if len(seeds) != self.num_envs:
                raise VariantError(f"{self.game.name} vector env: {len(seeds)} seeds for "
                                   f"{self.num_envs} envs")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        levels = (options or {}).get("level")
        if levels is not None:
            levels = np.broadcast_to(np.asarray(levels, np.int64), (self.num_envs,))
        for e in range(self.num_envs):
            self._load(e, self._rngs[e], None if levels is None else levels[e])
        self._needs_reset[:] = False
        self._frames = self._core.render()
        return self._frames, self._info(reset_info(self._core))

    def step(self, actions):
        actions = np.asarray(actions, np.int64)
        restarting = self._needs_reset.copy()
        for e in np.flatnonzero(restarting):
            self._load(int(e), self._rngs[e], None)
        reward, terminated, truncated, success = self._core.step(actions, ~restarting)
        self._needs_reset = terminated | truncated
        self._frames = self._core.render()
        info = self._info(step_info(self._core, success))
        return self._frames, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        return None if self.render_mode is None else self._frames.copy()

    def _info(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        every = np.ones(self.num_envs, bool)
        return {**values, **{f"_{k}": every for k in values}}
