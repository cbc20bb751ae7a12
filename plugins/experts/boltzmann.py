"""A stochastic maze expert: a Boltzmann (softmax) policy over the planner's distances.

The paper's Procgen demonstrations are PPG agents' sampled rollouts (section 4.1), ours an
exact planner's, so the action is a function of the frame and the return-to-go carries
nothing the frame does not; ``epsilon_greedy``'s single random moves cost about a step each
(bench/RESULTS.md, "A stochastic expert"). ``boltzmann`` samples each move from

    p(a) ∝ exp(-(d(next(a)) - d_min) / temperature)

over the four moves, where ``d`` is the BFS distance to the goal (one search from the goal
per episode, around walls and the objects that are not the goal, as ``maze_bfs``) and
``next(a)`` the tile the move leads to. A move into a wall leaves the mouse in place
(``d`` unchanged: staying is a choice, as bumping a wall is for a Procgen agent); a move onto
an object that is not the goal has ``d`` = +inf, probability 0, since touching one ends the
episode in failure. The other 11 Procgen actions are no-ops like a wall move and are never
played. Temperature 0 is the planner: levels are perfect mazes, so exactly one move brings
the mouse closer, the one ``maze_bfs`` plays.

Detours that last (``persistence``). A softmax alone turns back right after a move away
from the goal, so a detour would again cost two steps and the return say little. Here a
sampled move away from the goal starts an excursion down that wrong branch: each step it
goes on away from the goal with probability ``persistence`` (one of the ways at a fork, at
random), turning back at the latest at a dead end, and then walks the planner's moves back
to the tile it left from, where sampling resumes. ``temperature`` says how often detours
start, ``persistence`` how far they go (about ``1 / (1 - persistence)`` tiles where the
branch is that deep). Because every excursion returns to where it began, the mouse's
distance outside excursions never grows, so it recovers at any temperature: the step limit
is the only way to fail. Randomness comes from a stream of the level's seed, so a level's
demonstration replays.

Measured on Maze I train levels 0-199 (500-step limit; mean length, its standard deviation,
success): temperature 0 (the planner) 19.8 (8.5), 100%; the defaults (temperature 0.7,
persistence 0.9) 42.9 (26.9), 100%, 1.6 detours an episode of 4.7 tiles out on average;
temperature 2: 128.8 (80.9), 100%; temperature 100 (detours start from nearly uniform
moves): 277.8 (146.3), 88%.

CoinRun is not driven: its planner (``coinrun_planner``) searches forwards from one state over
the time-expanded physics, so the cost-to-goal of each action's successor would be one more
search per action per step.

    expert: {name: boltzmann, temperature: 0.7, persistence: 0.9}
"""

from __future__ import annotations

import gymnasium
import numpy as np

from arp_lightning.expert import Expert
from arp_lightning.registry import EXPERTS
from arp_lightning_plugins.envs.maze.env import MazeEnv
from arp_lightning_plugins.envs.maze.game import DOWN, LEFT, MOVES, RIGHT, UP
from arp_lightning_plugins.envs.maze.level import UNREACHABLE, Level, distances_to

STREAM = 31  # seeds the sampled moves apart from other per-level draws (epsilon_greedy: 29)
MOVE_ACTIONS = np.array([LEFT, DOWN, UP, RIGHT])


def distance_field(level: Level) -> np.ndarray:
    """BFS distance in moves from each tile to the goal; +inf on walls, on the objects that
    are not the goal and on tiles that reach the goal only through one."""
    blocked = level.walls.copy()
    for obj in level.objects:
        blocked[obj.position] = not obj.goal
    distance = distances_to(blocked, level.goal.position).astype(float)
    distance[distance >= UNREACHABLE] = np.inf
    return distance


def successor_distances(distance: np.ndarray, walls: np.ndarray,
                        here: tuple[int, int]) -> np.ndarray:
    """The distance to the goal after each of ``MOVE_ACTIONS`` from ``here``; a move out of
    the grid or into a wall leaves the mouse in place (the game's rule)."""
    targets = np.clip(np.asarray(here) + MOVES[MOVE_ACTIONS], 0, walls.shape[0] - 1)
    rows, cols = targets.T
    return np.where(walls[rows, cols], distance[here], distance[rows, cols])


def move_probabilities(after: np.ndarray, temperature: float) -> np.ndarray:
    """p(a) ∝ exp(-(d(next(a)) - d_min) / temperature); at temperature 0, the closest moves."""
    gap = after - after.min()
    weights = (gap == 0).astype(float) if temperature == 0 else np.exp(-gap / temperature)
    return weights / weights.sum()


@EXPERTS.register("boltzmann")
class BoltzmannExpert(Expert):
    """Softmax over the BFS distance after each move, with detours that last (maze envs)."""

    drives = (MazeEnv,)

    def __init__(self, temperature: float = 0.7, persistence: float = 0.9) -> None:
        if not 0 <= temperature < np.inf:
            raise ValueError(f"boltzmann: temperature must be >= 0 and finite, got {temperature}")
        if not 0.0 <= persistence <= 1.0:
            raise ValueError(f"boltzmann: persistence must be in [0, 1], got {persistence}")
        self.temperature, self.persistence = temperature, persistence
        self.rng = np.random.default_rng(STREAM)
        self.walls = self.distance = np.zeros((0, 0))
        self.departure: float | None = None  # on a detour: the distance of the tile it left
        self.outward = False  # on a detour: still going away from the goal

    def reset(self, env: gymnasium.Env) -> None:
        maze = env.unwrapped
        self.walls, self.distance = maze.level.walls, distance_field(maze.level)
        self.rng = np.random.default_rng((STREAM, int(maze.level_seed)))
        self.departure, self.outward = None, False

    def act(self, env: gymnasium.Env) -> int:
        here = env.unwrapped.agent_position
        after = successor_distances(self.distance, self.walls, here)
        distance = float(self.distance[here])
        away = (distance < after) & (after < np.inf)
        if self.departure is None:
            move = self._sample(after, away, distance)
        else:
            move = self._detour(after, away)
        return int(MOVE_ACTIONS[move])

    def _sample(self, after: np.ndarray, away: np.ndarray, distance: float) -> int:
        """A move from the softmax; one away from the goal starts a detour."""
        move = int(self.rng.choice(len(MOVE_ACTIONS),
                                   p=move_probabilities(after, self.temperature)))
        if away[move]:
            self.departure, self.outward = distance, True
        return move

    def _detour(self, after: np.ndarray, away: np.ndarray) -> int:
        """Further away with probability ``persistence`` until the detour turns (or meets a
        dead end), then the planner's moves back to the tile it left from."""
        if self.outward and away.any() and self.rng.random() < self.persistence:
            return int(self.rng.choice(np.flatnonzero(away)))
        self.outward = False
        move = int(np.argmin(after))
        if after[move] <= self.departure:
            self.departure = None
        return move
