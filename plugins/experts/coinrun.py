"""The exact CoinRun expert: breadth-first search over the discrete physics state.

The dynamics of ``plugins/envs/coinrun/physics.py`` depend only on ``(x, y, vy)`` and on
``t mod ENEMY_PERIOD`` (the enemies' positions), so a breadth-first search over those
states, one layer per time step, stepping every frontier state with every distinct move
through the environment's own :func:`~arp_lightning_plugins.envs.coinrun.physics.step`, finds the
fewest-steps action sequence that touches the goal without dying, or proves there is none
within the episode's remaining steps. The expert plans at the first step of an episode and
replays the plan; should the environment ever leave the planned states, it plans again
from where it is.
"""

from __future__ import annotations

import gymnasium
import numpy as np

from arp_lightning.expert import Expert
from arp_lightning.registry import EXPERTS
from arp_lightning_plugins.envs.coinrun.env import CoinRunEnv
from arp_lightning_plugins.envs.coinrun.levels import (
    MAX_COLS,
    ROWS,
    Level,
    allocate_level_arrays,
    write_level,
)
from arp_lightning_plugins.envs.coinrun.physics import (
    ALIVE,
    ENEMY_PERIOD,
    GOAL,
    JUMP,
    MAX_FALL,
    TILE,
    State,
    step,
)

# The distinct moves (Procgen ids), in the order that breaks ties between equally short
# plans: RIGHT, RIGHT+UP, NOOP, UP, LEFT, LEFT+UP.
MOVES = np.array([7, 8, 4, 5, 1, 2], np.int64)
NOOP = 4
STATE_KEYS = ("x", "y", "vy", "t")
# Heights stay below the level top plus a jump (walls are as tall as the level).
MAX_Y = (ROWS + 1) * TILE + JUMP * (JUMP + 1) // 2


def plan(level: Level, start: State, max_steps: int) -> list[tuple[int, State]] | None:
    """The fewest-steps path from ``start`` (scalars) to the goal as ``(action, next state)``
    pairs, or None when no path reaches it within ``max_steps`` steps.

    Exact over the integer physics: a state is ``(x, y, vy, t mod ENEMY_PERIOD)`` and is
    expanded once, at the earliest time it is reached.
    """
    levels = allocate_level_arrays(1)
    write_level(levels, 0, level)
    visited = np.zeros((MAX_COLS * TILE, MAX_Y, JUMP + MAX_FALL + 1, ENEMY_PERIOD), bool)
    flat = visited.reshape(-1)
    frontier = State(*(np.array([getattr(start, k)], np.int32) for k in STATE_KEYS))
    visited[frontier.x, frontier.y, frontier.vy + MAX_FALL, frontier.t % ENEMY_PERIOD] = True
    layers: list[tuple[np.ndarray, np.ndarray, State]] = []  # (parent, action, state) per step
    for _ in range(max_steps):
        n = len(frontier.x)
        action = np.tile(MOVES, n)
        parent = np.repeat(np.arange(n), len(MOVES))
        nxt, outcome = step(levels, np.zeros(len(action), np.int64),
                            State(*(getattr(frontier, k)[parent] for k in STATE_KEYS)), action)
        reached = np.flatnonzero(outcome == GOAL)
        if len(reached):
            i = int(reached[0])
            last = (parent[i:i + 1], action[i:i + 1], State(*(getattr(nxt, k)[i:i + 1]
                                                              for k in STATE_KEYS)))
            return _backtrack([*layers, last], 0)
        alive = np.flatnonzero(outcome == ALIVE)
        key = np.ravel_multi_index(
            (nxt.x[alive], nxt.y[alive], nxt.vy[alive] + MAX_FALL, nxt.t[alive] % ENEMY_PERIOD),
            visited.shape)
        fresh = np.flatnonzero(~flat[key])
        # The first candidate of each new state, in candidate order: the frontier stays in
        # lexicographic order of move preferences, so the plan found is the most preferred
        # of the shortest ones (run right, jump only when needed, as late as possible).
        first = np.sort(np.unique(key[fresh], return_index=True)[1])
        key, keep = key[fresh[first]], alive[fresh[first]]
        if not len(keep):
            return None
        flat[key] = True
        frontier = State(*(getattr(nxt, k)[keep] for k in STATE_KEYS))
        layers.append((parent[keep], action[keep], frontier))
    return None


def _backtrack(layers: list[tuple[np.ndarray, np.ndarray, State]],
               index: int) -> list[tuple[int, State]]:
    """The ``(action, state)`` steps leading to entry ``index`` of the last layer."""
    path = []
    for parent, action, states in reversed(layers):
        path.append((int(action[index]),
                     State(*(int(getattr(states, k)[index]) for k in STATE_KEYS))))
        index = int(parent[index])
    return path[::-1]


@EXPERTS.register("coinrun_planner")
class CoinRunPlannerExpert(Expert):
    """Exact breadth-first search over CoinRun's integer physics to the goal (coinrun envs)."""

    drives = (CoinRunEnv,)

    def __init__(self) -> None:
        self._path: list[tuple[int, State]] = []
        self._expected: State | None = None
        self._hopeless = False

    def reset(self, env: gymnasium.Env) -> None:
        self._path, self._expected, self._hopeless = [], None, False

    def act(self, env: gymnasium.Env) -> int:
        game = env.unwrapped
        here = game.agent_state
        if here != self._expected and not self._hopeless:
            budget = game.variant.max_episode_steps - here.t
            self._path = plan(game.level, here, budget) or []
            # Every later state is reachable from this one: no plan now, none later.
            self._hopeless = not self._path
        if self._hopeless:
            return NOOP
        action, self._expected = self._path.pop(0)
        return action
