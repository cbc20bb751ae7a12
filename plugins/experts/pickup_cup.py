"""The scripted Pick Up Cup expert: above the red cup, descend, close, lift (section 4.2).

The paper's demonstrations come from RLBench's scripted policy, reduced to keypoints
(appendix D); this expert gives the same keypoints as actions. It reads the exact state
(the target cup's centre, the gripper's position and whether it holds the cup) at every
step and picks the phase from it, so a move that falls short or a grasp that misses is
simply followed by the move that fixes it:

1. gripper closed but not holding the cup: open it;
2. closed and holding: lift the cup ``lift_height`` plus a margin above its resting height;
3. open, at grasp height around the cup: close;
4. open, above the cup: descend to grasp height;
5. open and elsewhere: rise to the hover height, then go above the cup at that height.

So from a perturbed state (a missed grasp, an approach that stopped short or overshot, a
descent that stopped short:
:mod:`~arp_lightning_plugins.experts.pickup_cup_perturbations`) it re-plans from where the
gripper is, and ``perturbed_fraction`` of its episodes show such a recovery (issue 23).
"""

from __future__ import annotations

import gymnasium
import numpy as np

from arp_lightning.expert import Expert
from arp_lightning.registry import EXPERTS
from arp_lightning_plugins.envs.pickup_cup.arm import REACH_HIGH
from arp_lightning_plugins.envs.pickup_cup.env import MAX_TRANSLATION, PickUpCupEnv
from arp_lightning_plugins.envs.pickup_cup.geometry import CUP_HEIGHT
from arp_lightning_plugins.experts.pickup_cup_perturbations import (
    DEFAULT_KINDS,
    Perturbation,
    check_kinds,
    draw_perturbation,
)

HOVER_Z = 0.20  # the fingertips well above the cups (0.08 m tall)
GRASP_Z = CUP_HEIGHT / 2  # the fingertips around the middle of the cup
LIFT_MARGIN = 0.08
TOLERANCE = 0.01  # metres: close enough to count as there
CLOSE, OPEN = 1.0, -1.0


CUPS = ("target", "distractor")
CUP_STREAM = 29  # seeds the swapped levels apart from the mistakes' draws (STREAM = 23)


@EXPERTS.register("pickup_cup_script")
class PickUpCupScriptExpert(Expert):
    """Scripted keypoints from the exact state: above the red cup, descend, close, lift.

    ``cup: distractor`` picks up the other cup the same way (the wrong goal, for measuring
    whether a reward tells the two apart: ``arp reward-map --distractor_expert``).

    ``approach_noise`` (metres, default 0) misses the first approach above the cup by a
    Gaussian offset per axis, drawn from the level seed, so the demonstration then shows
    the corrective move that a policy landing short needs to learn (noise injection into
    the expert's actions, as in DART: Laskey et al. 2017).

    ``perturbed_fraction`` (default 0) of the levels, drawn from the level seed, get one
    structured mistake of the ``perturbations`` kinds (default ``missed_grasp``, ``short``,
    ``overshoot``; also ``short_descent``) in place of a keypoint, and the rest of the
    episode recovers from it; ``perturbation`` is the current episode's (None: a clean one)
    and ``pending`` says whether it is still to come. Either way the move it meant is
    ``intended`` (the label a policy learns; collection stores it beside the executed move).

    ``distractor_fraction`` (default 0) of the levels, drawn from the level seed apart from
    the mistakes, are played for the other cup instead: mixed demonstrations, in which the
    first frame does not tell which cup the episode lifts and only the episode's return can
    (collect them with ``keep_failures: true``: lifting the distractor ends as a failure).
    ``episode_cup`` is the current episode's."""

    drives = (PickUpCupEnv,)

    def __init__(self, cup: str = "target", approach_noise: float = 0.0,
                 perturbed_fraction: float = 0.0, perturbations: list[str] | None = None,
                 distractor_fraction: float = 0.0) -> None:
        if cup not in CUPS:
            raise ValueError(f"pickup_cup_script: cup must be one of {CUPS}, got {cup!r}")
        if approach_noise < 0:
            raise ValueError(
                f"pickup_cup_script: approach_noise must be >= 0, got {approach_noise}")
        if not 0.0 <= distractor_fraction <= 1.0:
            raise ValueError("pickup_cup_script: distractor_fraction must be in [0, 1], "
                             f"got {distractor_fraction}")
        self.cup, self.approach_noise = cup, approach_noise
        self.distractor_fraction = distractor_fraction
        self.episode_cup = cup
        self.perturbed_fraction = perturbed_fraction
        self.kinds = check_kinds(DEFAULT_KINDS if perturbations is None else perturbations,
                                 perturbed_fraction, "pickup_cup_script")
        self._miss = np.zeros(2)
        self.perturbation: Perturbation | None = None
        self.pending = False

    def reset(self, env: gymnasium.Env) -> None:
        level = env.unwrapped.level_seed
        rng = np.random.default_rng(level)
        self._miss = rng.normal(0.0, self.approach_noise, 2) if self.approach_noise else np.zeros(2)
        self.perturbation = draw_perturbation(level, self.perturbed_fraction, self.kinds)
        self.pending = self.perturbation is not None
        has_other = env.unwrapped.distractor_position is not None
        self.episode_cup = self.drawn_cup(level) if has_other else self.cup

    def drawn_cup(self, level_seed: int) -> str:
        """The cup level ``level_seed`` is played for: ``cup``, or the other one on the
        ``distractor_fraction`` of the levels drawn for it (on a level with both cups)."""
        other = CUPS[1 - CUPS.index(self.cup)]
        return other if swaps_cup(level_seed, self.distractor_fraction) else self.cup

    @property
    def records_intended_actions(self) -> bool:
        return self.approach_noise > 0 or self.perturbed_fraction > 0

    def act(self, env: gymnasium.Env) -> np.ndarray:
        game = env.unwrapped
        here = game.gripper_position
        cup, holding, other = self._cups(game)
        phase, goal, close = _keypoint(game, here, cup, holding)
        meant = _toward(here, goal, CLOSE if close else OPEN)
        if phase == "approach":
            goal = goal + np.array([*self._miss, 0.0])
            self._miss = np.zeros(2)  # only the first approach misses
        if self.pending and self.perturbation.phase == phase:
            goal, close = self.perturbation.apply(here, goal, other)
            self.pending = False
        action = _toward(here, goal, CLOSE if close else OPEN)
        self.intended = None if np.array_equal(action, meant) else meant
        return action

    def _cups(self, game: PickUpCupEnv) -> tuple[np.ndarray, bool, np.ndarray | None]:
        """The cup to lift, whether it is held, and the other cup's centre (None: none)."""
        if self.episode_cup == "target":
            return game.target_cup_position, game.holding_target, game.distractor_position
        if game.distractor_position is None:
            raise ValueError("pickup_cup_script: cup: distractor on a level without one")
        return game.distractor_position, game.holding_distractor, game.target_cup_position


def swaps_cup(level_seed: int, fraction: float) -> bool:
    """Whether mixed demonstrations play level ``level_seed`` for the other cup (with
    probability ``fraction``, drawn from the level seed)."""
    return bool(np.random.default_rng((CUP_STREAM, int(level_seed))).random() < fraction)


def _keypoint(game: PickUpCupEnv, here: np.ndarray, cup: np.ndarray,
              holding: bool) -> tuple[str, np.ndarray, bool]:
    """The next keypoint by the rules of the module docstring: (phase, goal, close)."""
    if game.gripper_closed:
        if not holding:
            return "open", here, False
        lift = min(GRASP_Z + game.variant.lift_height + LIFT_MARGIN, REACH_HIGH[2])
        return "lift", np.array([here[0], here[1], lift]), True
    grasp = np.array([cup[0], cup[1], GRASP_Z])
    aligned = np.hypot(*(here[:2] - cup[:2])) <= TOLERANCE
    if aligned and abs(here[2] - GRASP_Z) <= TOLERANCE:
        return "close", here, True
    if aligned:
        return "descend", grasp, False
    if here[2] < HOVER_Z - TOLERANCE:
        return "rise", np.array([here[0], here[1], HOVER_Z]), False
    return "approach", np.array([cup[0], cup[1], HOVER_Z]), False


def _toward(here: np.ndarray, goal: np.ndarray, gripper: float) -> np.ndarray:
    """The action moving the gripper from ``here`` to ``goal`` (as far as one action goes)."""
    move = np.clip((goal - here) / MAX_TRANSLATION, -1.0, 1.0)
    return np.array([*move, gripper], np.float32)
