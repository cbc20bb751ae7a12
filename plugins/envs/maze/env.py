"""Gymnasium environments of the maze game: :class:`MazeEnv` and the batched :class:`MazeVectorEnv`.

Both run :class:`~arp_lightning_plugins.envs.maze.game.MazeGame` through
:mod:`arp_lightning_plugins.envs.batched_env` (Procgen-style levels,
``reset(options={"level": seed})``, ``info`` with ``level_seed``, ``success`` and
``goal_distance``); the level seed fixes layout, objects and theme.
"""

from __future__ import annotations

import numpy as np

from arp_lightning.placement import AgentPlacements
from arp_lightning_plugins.envs.batched_env import BatchedGameEnv, BatchedGameVectorEnv, GameSpec
from arp_lightning_plugins.envs.maze.game import NUM_ACTIONS, MazeGame
from arp_lightning_plugins.envs.maze.level import Level
from arp_lightning_plugins.envs.maze.variant import MAZE_VARIANTS

MAZE = GameSpec(
    name="maze",
    variants=MAZE_VARIANTS,
    core=MazeGame,
    num_actions=NUM_ACTIONS,
    default_variant="maze_i_train",
    min_frame_size=lambda variant: variant.maze_size[1],
    frame_size_note=" (at least a pixel per tile)",
)


class MazeEnv(BatchedGameEnv):
    """A mouse in a maze looking for the goal object; RGB frames, Procgen's 15 actions."""

    game = MAZE

    @property
    def level(self) -> Level:
        """The current level (layout, objects, goal): what an exact expert reads."""
        return self._core.drawings[0].level

    @property
    def agent_position(self) -> tuple[int, int]:
        return tuple(int(x) for x in self._core.position[0])

    def agent_placements(self) -> AgentPlacements:
        """The current level's frames with the mouse on each free cell (not on objects),
        through the game's own state and renderer; the mouse is put back afterwards."""
        level, core = self.level, self._core
        walkable = ~level.walls
        for obj in level.objects:
            walkable[obj.position] = False
        cells = np.argwhere(walkable)
        saved = core.position.copy()
        frames = []
        for cell in cells:
            core.position[0] = cell
            frames.append(core.render()[0])
        core.position[:] = saved
        place = core.training_place[0][: level.size, : level.size]  # the game pads to its grid
        return AgentPlacements(cells, np.stack(frames), walkable, level.goal.position,
                               tuple(o.position for o in level.objects if not o.goal),
                               place.copy() if place.any() else None)


class MazeVectorEnv(BatchedGameVectorEnv):
    """``num_envs`` mazes stepped and rendered together; equal to as many :class:`MazeEnv`."""

    game = MAZE
