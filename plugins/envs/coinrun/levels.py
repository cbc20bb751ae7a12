"""CoinRun level generation: a left-to-right chain of segments, each traversable by construction.

A level is ``ROWS`` tiles tall and ``cols`` tiles wide, closed by a wall column on each
side. The agent spawns at the far left on a flat start. Segments (each ends on flat ground,
so the next one always has a run-up):

- flat ground; a step up (at most 2 tiles, the jump is 2.5) or down;
- a chasm 1 or 2 tiles wide (the jump spans 2.25 tiles), landing at most 2 tiles lower,
  or 1 tile higher over a 1-tile chasm;
- a saw on flat ground with a free tile on each side;
- an enemy pacing over 3 tiles of flat ground, with free ground before and after it to
  wait and land on.

Layout and goal come from separate random streams of the level seed, so a seed gives the
same layout in every variant and only the goal object moves. The goal sits on the ground
or one tile above it, on a column away from hazards ("far-right": the last column before
the wall; "random": any such column past the start). The exact expert's success on many
levels of every variant (``tests/test_coinrun_expert.py``) checks solvability.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arp_lightning_plugins.envs.coinrun.physics import ENEMY_RANGE, TILE, LevelArrays

ROWS = 12
MIN_COLS, MAX_COLS = 20, 36
MAX_GROUND = 5
MAX_ENEMIES = (MAX_COLS - 3) // 6  # enemy segments are 6 columns long
PLACEMENTS = ("far-right", "random")
SEGMENT_WEIGHTS = {"flat": 0.2, "step": 0.25, "chasm": 0.25, "saw": 0.15, "enemy": 0.15}


@dataclass(frozen=True)
class Segment:
    """Column heights (0 = chasm), hazards at column offsets, and goal-safe columns."""

    heights: list[int]
    saws: list[int]
    enemies: list[int]
    goal_safe: list[bool]


@dataclass(frozen=True)
class Level:
    """One generated level; ``ground[c]`` is column c's height in tiles (walls: ``ROWS``)."""

    seed: int
    ground: np.ndarray
    saws: tuple[tuple[int, int], ...]
    enemies: tuple[tuple[int, int, int], ...]
    goal: tuple[int, int]
    theme: int

    @property
    def cols(self) -> int:
        return len(self.ground)

    @property
    def start(self) -> tuple[int, int]:
        return TILE, int(self.ground[1]) * TILE

    def solid(self) -> np.ndarray:
        """``[ROWS, cols]`` bool, row 0 at the bottom."""
        return np.arange(ROWS)[:, None] < self.ground[None, :]


def _flat(rng: np.random.Generator, h: int) -> Segment:
    n = int(rng.integers(1, 4))
    return Segment([h] * n, [], [], [True] * n)


def _step(rng: np.random.Generator, h: int) -> Segment:
    new = int(np.clip(h + rng.choice([-3, -2, -1, 1, 2]), 1, MAX_GROUND))
    if new == h:
        new = h - 1 if h == MAX_GROUND else h + 1
    return Segment([new] * 2, [], [], [True] * 2)


def _chasm(rng: np.random.Generator, h: int) -> Segment:
    width = int(rng.integers(1, 3))
    new = int(np.clip(h + rng.integers(-2, 1 + (width == 1)), 1, MAX_GROUND))
    return Segment([0] * width + [new] * 2, [], [], [False] * width + [True] * 2)


def _saw(rng: np.random.Generator, h: int) -> Segment:
    return Segment([h] * 5, [2], [], [True, False, False, False, True])


def _enemy(rng: np.random.Generator, h: int) -> Segment:
    return Segment([h] * 6, [], [1], [True] + [False] * 4 + [True])


SEGMENTS = {"flat": _flat, "step": _step, "chasm": _chasm, "saw": _saw, "enemy": _enemy}


def generate_level(seed: int, placement: str) -> Level:
    """The level of ``seed`` with its goal placed by ``placement`` (one of PLACEMENTS)."""
    if placement not in PLACEMENTS:
        raise ValueError(f"goal placement '{placement}' is unknown; expected one of {PLACEMENTS}")
    rng = np.random.default_rng([seed, 0])
    cols = int(rng.integers(MIN_COLS, MAX_COLS + 1))
    h = int(rng.integers(1, 4))
    heights, safe = [ROWS, h, h], [False, False, False]
    saws: list[tuple[int, int]] = []
    enemies: list[tuple[int, int, int]] = []
    kinds = list(SEGMENTS)
    odds = np.array([SEGMENT_WEIGHTS[k] for k in kinds]) / sum(SEGMENT_WEIGHTS.values())
    while True:
        seg = SEGMENTS[str(rng.choice(kinds, p=odds))](rng, h)
        if len(heights) + len(seg.heights) > cols - 3:
            break
        base = len(heights)
        saws += [(h, base + c) for c in seg.saws]
        enemies += [((base + c) * TILE, h * TILE, int(rng.integers(0, 2 * ENEMY_RANGE)))
                    for c in seg.enemies]
        heights += seg.heights
        safe += seg.goal_safe
        h = seg.heights[-1]
    fill = cols - 1 - len(heights)
    heights += [h] * fill + [ROWS]
    safe += [True] * fill + [False]
    ground = np.array(heights, np.int32)
    theme = int(rng.integers(0, 2**31))

    goal_rng = np.random.default_rng([seed, 1])
    if placement == "far-right":
        col = cols - 2
    else:
        col = int(goal_rng.choice(np.flatnonzero(safe)))
    row = int(ground[col]) + (int(goal_rng.integers(0, 2)) if placement == "random" else 0)
    return Level(int(seed), ground, tuple(saws), tuple(enemies), (row, col), theme)


def allocate_level_arrays(n: int) -> LevelArrays:
    """Room for ``n`` levels of up to ``MAX_COLS`` columns and ``MAX_ENEMIES`` enemies."""
    return LevelArrays(
        solid=np.ones((n, ROWS, MAX_COLS), bool),
        saw=np.zeros((n, ROWS, MAX_COLS), bool),
        enemy_x0=np.zeros((n, MAX_ENEMIES), np.int32),
        enemy_y=np.zeros((n, MAX_ENEMIES), np.int32),
        enemy_phase=np.zeros((n, MAX_ENEMIES), np.int32),
        enemy_valid=np.zeros((n, MAX_ENEMIES), bool),
        goal_row=np.zeros(n, np.int32),
        goal_col=np.zeros(n, np.int32),
        wall_x=np.zeros(n, np.int32),
    )


def write_level(arrays: LevelArrays, slot: int, level: Level) -> None:
    """Put ``level`` into slot ``slot`` of ``arrays`` (columns past its width stay solid)."""
    arrays.solid[slot] = True
    arrays.solid[slot, :, : level.cols] = level.solid()
    arrays.saw[slot] = False
    for row, col in level.saws:
        arrays.saw[slot, row, col] = True
    k = len(level.enemies)
    arrays.enemy_valid[slot] = np.arange(MAX_ENEMIES) < k
    arrays.enemy_x0[slot], arrays.enemy_y[slot], arrays.enemy_phase[slot] = 0, 0, 0
    if k:
        arrays.enemy_x0[slot, :k], arrays.enemy_y[slot, :k], arrays.enemy_phase[slot, :k] = (
            np.array(level.enemies, np.int32).T
        )
    arrays.goal_row[slot], arrays.goal_col[slot] = level.goal
    arrays.wall_x[slot] = (level.cols - 1) * TILE
