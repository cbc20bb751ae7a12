"""The mistakes a Pick Up Cup demonstration recovers from (section 4.2, appendix D; issue 23).

The paper's episodes last up to 500 steps (appendix D), so an agent whose move missed can act
again from what it now sees; it learns how only from demonstrations that show recoveries. A
perturbed episode has one of the scripted expert's keypoints replaced by a mistake of the
kind a policy makes, after which the expert re-plans from where the gripper is (noise
injected into the expert's actions, as in DART: Laskey et al. 2017, here structured):

- ``short``: the first approach above the cup stops ``distance`` short of it, along its way;
- ``overshoot``: it goes ``distance`` beyond the cup, along its way;
- ``missed_grasp``: the descent lands ``distance`` beside the cup along the table's depth,
  where the fingers (across the table, 4 cm either side) clear it, and closes on nothing;
- ``short_descent``: the descent stops ``distance`` above the grasp height, over the cup,
  where the policies trained on the other three stop in the unseen part of the table
  (bench/RESULTS.md, "The keypoint experiment's records"); the expert descends again.

The default kinds are the first three, so the configs that name none keep their draws.

Whether an episode is perturbed, how and by how much is drawn from its level seed (like
the expert's approach noise, from a stream of its own), so a level's demonstration replays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from arp_lightning_plugins.envs.pickup_cup.arm import clip_to_reach

KINDS = ("missed_grasp", "short", "overshoot", "short_descent")
DEFAULT_KINDS = KINDS[:3]
APPROACH_ERROR = (0.04, 0.12)  # metres: several times the expert's 1 cm tolerance
DISTANCES = {  # metres, the range each kind's size is drawn from
    "missed_grasp": (0.07, 0.10),  # the fingers clear the cup (3 cm radius) by 2 cm or more
    "short": APPROACH_ERROR,
    "overshoot": APPROACH_ERROR,
    "short_descent": (0.03, 0.08),  # the fingertips 7-12 cm above the table, as measured
}
DESCENT_PHASE_KINDS = ("missed_grasp", "short_descent")
OTHER_CUP_CLEARANCE = 0.10  # metres from the other cup's centre a missed grasp keeps
STREAM = 23  # seeds the draws apart from the approach noise's


@dataclass(frozen=True)
class Perturbation:
    """One mistake: its kind, its size (metres) and, for a missed grasp, which side."""

    kind: str
    distance: float
    side: int = 1  # +1: the camera's side of the cup, -1: the arm's

    @property
    def phase(self) -> str:
        """The expert's keypoint it replaces: ``descend`` or ``approach``."""
        return "descend" if self.kind in DESCENT_PHASE_KINDS else "approach"

    def apply(self, here: np.ndarray, goal: np.ndarray,
              other_cup: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """The mistaken goal for the keypoint ``goal`` and whether the gripper closes."""
        if self.kind == "missed_grasp":
            return _beside(goal, self.distance, self.side, other_cup), True
        if self.kind == "short_descent":
            return goal + np.array([0.0, 0.0, self.distance]), False
        way = goal[:2] - here[:2]
        length = float(np.hypot(*way))
        direction = way / length if length > 1e-3 else np.array([1.0, 0.0])
        sign = -1.0 if self.kind == "short" else 1.0
        return goal + np.array([*(sign * self.distance * direction), 0.0]), False


def _beside(grasp: np.ndarray, distance: float, side: int,
            other_cup: np.ndarray | None) -> np.ndarray:
    """The grasp point moved ``distance`` along the table's depth on ``side``, or on the
    other side where that one comes near the other cup or leaves the arm's reach."""
    def bad(s: int) -> bool:
        point = grasp + np.array([s * distance, 0.0, 0.0])
        near = other_cup is not None and np.hypot(*(point[:2] - other_cup[:2])) < (
            OTHER_CUP_CLEARANCE)
        return near or not np.allclose(clip_to_reach(point), point)

    s = -side if bad(side) and not bad(-side) else side
    return grasp + np.array([s * distance, 0.0, 0.0])


def draw_perturbation(level_seed: int, fraction: float,
                      kinds: Sequence[str] = DEFAULT_KINDS) -> Perturbation | None:
    """Level ``level_seed``'s mistake: with probability ``fraction``, one of ``kinds``."""
    rng = np.random.default_rng((STREAM, int(level_seed)))
    if rng.random() >= fraction:
        return None
    kind = kinds[int(rng.integers(len(kinds)))]
    low, high = DISTANCES[kind]
    return Perturbation(kind, float(rng.uniform(low, high)), int(rng.choice((-1, 1))))


def check_kinds(kinds: Sequence[str], fraction: float, where: str) -> tuple[str, ...]:
    """``kinds`` as a tuple, or one line naming ``where`` if a kind or the fraction is wrong."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"{where}: perturbed_fraction must be in [0, 1], got {fraction}")
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not kinds:
        raise ValueError(f"{where}: perturbations must be a non-empty list of {list(KINDS)}, "
                         f"got {list(kinds)}")
    return tuple(kinds)
