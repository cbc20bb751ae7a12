"""Integer, deterministic CoinRun physics, batched over any number of (level, state) pairs.

Positions are in *units*: a tile is :data:`TILE` units wide and tall, ``x`` is a box's left
edge and ``y`` its bottom edge, ``y`` grows upwards and row 0 of a level is its bottom row.
One step (move, then fall, then check what the agent touches):

1. a jump (any UP action) while standing on solid ground sets ``vy = JUMP``;
2. the agent moves ``dx`` in {-1, 0, +1} units and stays put if that would enter a tile;
3. gravity: ``vy = max(vy - GRAVITY, -MAX_FALL)`` unless it just jumped; the agent moves
   ``vy`` units and a solid tile stops it flush (landing or bumping its head), ``vy = 0``;
4. outcome: falling below the level bottom, touching a saw or an enemy ends the episode
   (:data:`DIED`); touching the goal object succeeds (:data:`GOAL`); touching the far-right
   wall without it ends the episode without success (:data:`WALL`). A hazard wins a tie.

Every speed is at most one tile per step, so nothing can tunnel through a tile, a saw or an
enemy. Enemies pace back and forth along :data:`ENEMY_RANGE` units at one unit per step,
so their positions are a function of time with period :data:`ENEMY_PERIOD`; the whole
dynamics is therefore a function of ``(x, y, vy, t mod ENEMY_PERIOD)``, which is what makes
the exact planner of ``plugins/experts/coinrun.py`` possible. Both environments and the
planner step through :func:`step`, so they agree exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TILE = 4
AGENT_W, AGENT_H = 3, 4
ENEMY_W, ENEMY_H = 4, 4
JUMP = 4
GRAVITY = 1
MAX_FALL = 4
ENEMY_RANGE = 8
ENEMY_PERIOD = 2 * ENEMY_RANGE

ALIVE, DIED, GOAL, WALL = 0, 1, 2, 3

# Procgen's Discrete(15) button combos: LEFT+DOWN, LEFT, LEFT+UP, DOWN, none, UP, RIGHT+DOWN,
# RIGHT, RIGHT+UP, then D, A, W, S, Q, E (no-ops in CoinRun). DOWN does nothing here either.
ACTION_NAMES = (
    "LEFT+DOWN", "LEFT", "LEFT+UP", "DOWN", "NOOP", "UP", "RIGHT+DOWN", "RIGHT", "RIGHT+UP",
    "D", "A", "W", "S", "Q", "E",
)
NUM_ACTIONS = len(ACTION_NAMES)
ACTION_DX = np.array([-1, -1, -1, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0], np.int32)
ACTION_JUMP = np.array([0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0], bool)


@dataclass
class LevelArrays:
    """Levels stacked for batched stepping; ``level`` arrays of :func:`step` index axis 0.

    ``solid`` and ``saw`` are ``[L, rows, cols]`` tile grids (columns past a level's width
    are solid); enemies are ``[L, K]`` arrays (``enemy_valid`` masks the padding); the goal
    is one tile per level; ``wall_x`` is the left edge of each level's far-right wall.
    """

    solid: np.ndarray
    saw: np.ndarray
    enemy_x0: np.ndarray
    enemy_y: np.ndarray
    enemy_phase: np.ndarray
    enemy_valid: np.ndarray
    goal_row: np.ndarray
    goal_col: np.ndarray
    wall_x: np.ndarray


@dataclass
class State:
    """Dynamic state of a batch of agents: ``int32`` arrays of one shape (ints for one agent).

    ``t`` counts steps since the episode began; it sets the enemies' positions.
    """

    x: np.ndarray
    y: np.ndarray
    vy: np.ndarray
    t: np.ndarray


def _spans(lo: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """First and last tile index covered by the units ``[lo, lo + size)`` (size <= TILE)."""
    return lo // TILE, (lo + size - 1) // TILE


def box_hits_tiles(grid: np.ndarray, level: np.ndarray, x: np.ndarray, y: np.ndarray,
                   w: int, h: int) -> np.ndarray:
    """Whether a ``w x h`` box at ``(x, y)`` overlaps a set tile of ``grid[level]``.

    Rows outside the grid are empty (open sky above, the pit below); columns are always
    inside because every level is closed by walls.
    """
    rows = grid.shape[1]
    c0, c1 = _spans(x, w)
    hit = np.zeros(np.shape(x), bool)
    for r in _spans(y, h):
        inside = (r >= 0) & (r < rows)
        rc = np.minimum(np.maximum(r, 0), rows - 1)
        hit |= inside & (grid[level, rc, c0] | grid[level, rc, c1])
    return hit


def enemy_x(levels: LevelArrays, level: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Left edges ``[..., K]`` of the enemies at time ``t``: a triangle wave of period 16."""
    u = (t[..., None] + levels.enemy_phase[level]) % ENEMY_PERIOD
    return levels.enemy_x0[level] + np.minimum(u, ENEMY_PERIOD - u)


def touches_enemy(levels: LevelArrays, level: np.ndarray, x: np.ndarray, y: np.ndarray,
                  t: np.ndarray) -> np.ndarray:
    ex = enemy_x(levels, level, t)
    ey = levels.enemy_y[level]
    overlap = (
        (x[..., None] < ex + ENEMY_W) & (ex < x[..., None] + AGENT_W)
        & (y[..., None] < ey + ENEMY_H) & (ey < y[..., None] + AGENT_H)
    )
    return (overlap & levels.enemy_valid[level]).any(axis=-1)


def touches_goal(levels: LevelArrays, level: np.ndarray, x: np.ndarray,
                 y: np.ndarray) -> np.ndarray:
    gx, gy = levels.goal_col[level] * TILE, levels.goal_row[level] * TILE
    return (x < gx + TILE) & (gx < x + AGENT_W) & (y < gy + TILE) & (gy < y + AGENT_H)


def on_ground(levels: LevelArrays, level: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return box_hits_tiles(levels.solid, level, x, y - 1, AGENT_W, AGENT_H)


def step(levels: LevelArrays, level: np.ndarray, state: State,
         action: np.ndarray) -> tuple[State, np.ndarray]:
    """One step of every agent; returns the new state and the outcome codes (module doc)."""
    dx, jump = ACTION_DX[action], ACTION_JUMP[action]
    jumped = jump & on_ground(levels, level, state.x, state.y)

    x = state.x + dx
    x = np.where(box_hits_tiles(levels.solid, level, x, state.y, AGENT_W, AGENT_H), state.x, x)

    vy = np.where(jumped, JUMP, np.maximum(state.vy - GRAVITY, -MAX_FALL)).astype(np.int32)
    y = state.y + vy
    blocked = box_hits_tiles(levels.solid, level, x, y, AGENT_W, AGENT_H)
    landed_y = (y // TILE + 1) * TILE
    bumped_y = ((y + AGENT_H - 1) // TILE) * TILE - AGENT_H
    y = np.where(blocked, np.where(vy < 0, landed_y, bumped_y), y).astype(np.int32)
    vy = np.where(blocked, 0, vy).astype(np.int32)
    t = state.t + 1

    died = (
        (y < 0)
        | box_hits_tiles(levels.saw, level, x, y, AGENT_W, AGENT_H)
        | touches_enemy(levels, level, x, y, t)
    )
    goal = touches_goal(levels, level, x, y)
    wall = x + AGENT_W >= levels.wall_x[level]
    outcome = np.select([died, goal, wall], [DIED, GOAL, WALL], ALIVE).astype(np.int8)
    return State(x.astype(np.int32), y, vy, t.astype(np.int32)), outcome
