"""The exact maze expert: a shortest path to the goal that touches no other object."""

from __future__ import annotations

import gymnasium

from arp_lightning.expert import Expert
from arp_lightning.registry import EXPERTS
from arp_lightning_plugins.envs.maze.env import MazeEnv
from arp_lightning_plugins.envs.maze.game import DOWN, LEFT, NOOP, RIGHT, UP
from arp_lightning_plugins.envs.maze.level import shortest_path

STEP_ACTIONS = {(0, -1): LEFT, (1, 0): DOWN, (-1, 0): UP, (0, 1): RIGHT}


@EXPERTS.register("maze_bfs")
class MazeBFSExpert(Expert):
    """Breadth-first search to the goal around walls and non-goal objects (maze envs)."""

    drives = (MazeEnv,)

    def __init__(self) -> None:
        self._next: dict[tuple[int, int], tuple[int, int]] = {}

    def reset(self, env: gymnasium.Env) -> None:
        self._next = {}

    def act(self, env: gymnasium.Env) -> int:
        maze = env.unwrapped
        here = maze.agent_position
        if here not in self._next:
            self._plan(maze, here)
        if here not in self._next:
            return NOOP
        there = self._next[here]
        return STEP_ACTIONS[(there[0] - here[0], there[1] - here[1])]

    def _plan(self, maze, here: tuple[int, int]) -> None:
        level = maze.level
        others = frozenset(o.position for o in level.objects if not o.goal)
        path = shortest_path(level.walls, here, level.goal.position, blocked=others) or [here]
        self._next = dict(zip(path[:-1], path[1:], strict=True))
