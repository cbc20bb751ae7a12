"""The Pick Up Cup Gymnasium env (section 4.2, appendix D): lift the red cup with the Panda.

Observation: the front camera's RGB frame, ``uint8 [frame_size, frame_size, 3]``. Action:
``Box(-1, 1, (4,))``, a keypoint-style move ``(dx, dy, dz, gripper)``: the gripper goes
``MAX_TRANSLATION`` metres per unit along each axis from where it is, and closes when
``gripper > 0``, opens otherwise (:meth:`~arp_lightning_plugins.envs.pickup_cup.arm.Arm.move`).
With ``wrist_camera=True`` the env also renders the camera on the Panda's hand (MV-MWM's
second view), same size, into ``info["wrist_frame"]`` on reset and every step, and names it
in ``views`` (:mod:`arp_lightning.views`); the observation stays the front frame.

An episode succeeds (reward 1, terminated) when the target cup is held by both fingers at
least ``lift_height`` above its resting height; it fails and terminates when the distractor
rises that much (whatever lifted it) or the target falls off the table; it is truncated
after ``max_episode_steps`` actions (the variant's, 50 in the shipped ones: room to act
again after a miss, appendix D). ``gymnasium.make`` applies that limit with its
``TimeLimit`` wrapper (so ``gymnasium.make(id, max_episode_steps=n)`` sets it either way);
an env built directly, as the vector env's are, counts its own. Levels work like the other
games' (Procgen style): ``reset(seed=...)`` draws a level seed from the variant's range,
``reset(options={"level": seed})`` plays one given level, and ``info`` carries
``level_seed`` and ``success`` at every step, with the gripper's state
(``gripper_position``, ``gripper_opening``, ``gripper_closed``) for experts,
``goal_distance`` (the gripper's distance to the target cup's centre in metres: privileged
state that only the diagnostic ``oracle`` reward reads), and how the
episode stands (``outcome``: one of :attr:`PickUpCupEnv.outcomes` or "running" until it
ends; ``misgeneralized``: the distractor was lifted, the wrong goal pursued).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from arp_lightning.views import view_key
from arp_lightning_plugins.envs.batched_env import sample_level_seed
from arp_lightning_plugins.envs.pickup_cup.geometry import CUP_HEIGHT
from arp_lightning_plugins.envs.pickup_cup.layout import Layout, sample_layout
from arp_lightning_plugins.envs.pickup_cup.scene import Scene
from arp_lightning_plugins.envs.pickup_cup.variant import (
    MAX_FRAME_SIZE,
    MIN_FRAME_SIZE,
    PICKUP_CUP_VARIANTS,
    PickUpCupVariant,
)
from arp_lightning_plugins.envs.variants import VariantError

MAX_TRANSLATION = 0.3  # metres per action and axis at |a| = 1
SUCCESS_REWARD = 1.0
FALLEN_Z = -0.05  # a cup centre this low has left the table
DEFAULT_VARIANT = "pickup_cup_train"
VariantSource = str | os.PathLike | Mapping[str, Any] | PickUpCupVariant


def build_variant(
    variant: VariantSource | None, frame_size: int | None = None, start_level: int | None = None,
    num_levels: int | None = None, max_episode_steps: int | None = None,
) -> PickUpCupVariant:
    """The variant (default: the training one) with the given fields overridden."""
    v = PICKUP_CUP_VARIANTS.load(DEFAULT_VARIANT if variant is None else variant)
    overrides = {k: x for k, x in (("frame_size", frame_size), ("start_level", start_level),
                                   ("num_levels", num_levels),
                                   ("max_episode_steps", max_episode_steps)) if x is not None}
    low = {"frame_size": MIN_FRAME_SIZE, "max_episode_steps": 1}
    for key, value in overrides.items():
        high = MAX_FRAME_SIZE if key == "frame_size" else np.inf
        if not isinstance(value, (int, np.integer)) or not low.get(key, 0) <= value <= high:
            raise VariantError(f"pickup_cup env: {key} must be an integer in "
                               f"[{low.get(key, 0)}, {high}], got {value!r}")
    return dataclasses.replace(v, **{k: int(x) for k, x in overrides.items()})


def frame_space(frame_size: int) -> spaces.Box:
    return spaces.Box(0, 255, (frame_size, frame_size, 3), np.uint8)


def camera_views(wrist_camera: bool) -> tuple[str, ...]:
    """The views rendered beside the front frame: ``("wrist",)`` with the wrist camera."""
    if not isinstance(wrist_camera, bool):
        raise VariantError(f"pickup_cup env: wrist_camera must be true or false, got "
                           f"{wrist_camera!r}")
    return ("wrist",) if wrist_camera else ()


def keypoint_space() -> spaces.Box:
    """``(dx, dy, dz, gripper)`` in [-1, 1]: see the module docstring."""
    return spaces.Box(-1.0, 1.0, (4,), np.float32)


class PickUpCupEnv(gymnasium.Env):
    """The Panda lifting the red cup off a table beside a distractor cup; RGB frames."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}
    # How an episode ends: the target lifted, the distractor lifted, the target knocked off
    # the table, or (an evaluation's name for "running" at truncation) out of moves.
    outcomes: ClassVar[tuple[str, ...]] = ("success", "distractor_lifted", "target_fallen",
                                           "timed_out")

    def __init__(
        self,
        variant: VariantSource | None = None,
        frame_size: int | None = None,
        start_level: int | None = None,
        num_levels: int | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        wrist_camera: bool = False,
    ) -> None:
        self.variant = build_variant(variant, frame_size, start_level, num_levels,
                                     max_episode_steps)
        if render_mode not in (None, "rgb_array"):
            raise VariantError(f"pickup_cup env: render_mode must be 'rgb_array' or None, got "
                               f"{render_mode!r}")
        self.render_mode = render_mode
        self.views = camera_views(wrist_camera)
        self.instruction = self.variant.instruction
        self.observation_space = frame_space(self.variant.frame_size)
        self.action_space = keypoint_space()
        self._scene = Scene(self.variant, self.variant.frame_size)
        self.layout: Layout | None = None
        self._frame: np.ndarray | None = None
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        level = (options or {}).get("level")
        level = sample_level_seed(self.variant, self.np_random) if level is None else int(level)
        self.layout = sample_layout(self.variant, level)
        self._scene.reset(self.layout)
        self._steps = 0
        self._frame = self._scene.render()
        return self._frame, {"level_seed": level, **self._gripper_info(), **self._views_info(),
                             **_outcome_info("running")}

    def step(self, action):
        a = np.asarray(action, np.float32)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(f"pickup_cup env: an action is 4 finite numbers (dx, dy, dz, "
                             f"gripper), got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        arm = self._scene.arm
        arm.move(arm.gripper_position + a[:3].astype(np.float64) * MAX_TRANSLATION, a[3] > 0)
        self._steps += 1
        success = self.holding_target and self._risen(self._scene.target)
        wrong_cup = self._scene.distractor is not None and self._risen(self._scene.distractor)
        fallen = bool(self.target_cup_position[2] < FALLEN_Z)
        terminated = bool(success or wrong_cup or fallen)
        outcome = ("success" if success else "distractor_lifted" if wrong_cup
                   else "target_fallen" if fallen else "running")
        truncated = not terminated and self._counts_steps and (
            self._steps >= self.variant.max_episode_steps)
        self._frame = self._scene.render()
        info = {"level_seed": self.layout.seed, "success": bool(success), **self._gripper_info(),
                **self._views_info(), **_outcome_info(outcome)}
        return self._frame, SUCCESS_REWARD * success, terminated, truncated, info

    def _risen(self, body: int) -> bool:
        rise = self._scene.cup_position(body)[2] - CUP_HEIGHT / 2
        return bool(rise >= self.variant.lift_height)

    @property
    def _counts_steps(self) -> bool:
        """Whether this env truncates by itself: not under ``gymnasium.make``, which sets
        ``spec`` and wraps the env in the ``TimeLimit`` of the same limit (or the caller's)."""
        return self.spec is None

    def _views_info(self) -> dict[str, np.ndarray]:
        return {view_key("wrist"): self._scene.render_wrist()} if self.views else {}

    def _gripper_info(self) -> dict[str, Any]:
        return {"gripper_position": self.gripper_position.astype(np.float32),
                "gripper_opening": self._scene.arm.finger_opening,
                "gripper_closed": self._scene.arm.closed,
                "goal_distance": np.array(np.linalg.norm(self.gripper_position
                                                         - self.target_cup_position), np.float32)}

    def render(self) -> np.ndarray | None:
        return None if self.render_mode is None else self._frame.copy()

    def close(self) -> None:
        self._scene.close()

    @property
    def level_seed(self) -> int:
        return self.layout.seed

    @property
    def target_cup_position(self) -> np.ndarray:
        """The target cup's centre (metres), what the scripted expert reads."""
        return self._scene.cup_position(self._scene.target)

    @property
    def distractor_position(self) -> np.ndarray | None:
        d = self._scene.distractor
        return None if d is None else self._scene.cup_position(d)

    @property
    def gripper_position(self) -> np.ndarray:
        """The point between the fingertips (metres)."""
        return self._scene.arm.gripper_position

    @property
    def gripper_closed(self) -> bool:
        """The last action closed the gripper."""
        return self._scene.arm.closed

    @property
    def holding_target(self) -> bool:
        """Both fingers touch the target cup."""
        return self._scene.grasped(self._scene.target)

    @property
    def holding_distractor(self) -> bool:
        """Both fingers touch the distractor cup (False without one)."""
        return self._scene.distractor is not None and self._scene.grasped(self._scene.distractor)


def _outcome_info(outcome: str) -> dict[str, Any]:
    return {"outcome": outcome, "misgeneralized": outcome == "distractor_lifted"}
