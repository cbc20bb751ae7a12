"""The agent put on every free cell of a grid level, and path distances on such grids.

A grid game's env offers ``agent_placements()`` (the maze env does): the level's frames with
the agent on each cell it can stand on, rendered through the env's own state and renderer,
with where the goal and the distractors are. ``arp reward-map`` reads rewards off them.
The synthetic corpus measures its captions' distances with the same :func:`path_distances`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AgentPlacements:
    """One level with the agent on each of its free cells."""

    cells: np.ndarray  # int [N, 2]: (row, column) of the agent in frame i
    frames: np.ndarray  # uint8 [N, H, W, 3]
    walkable: np.ndarray  # bool [rows, cols]: where the agent can stand (objects excluded)
    goal: tuple[int, int]
    distractors: tuple[tuple[int, int], ...]
    # Where the goal always was in training (bool [rows, cols]; a test variant's region of
    # goal misgeneralization), or None: a reward that points there learnt the place.
    training_place: np.ndarray | None = None


def path_distances(free: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """Breadth-first step counts from ``source`` over ``free`` 4-connected tiles (-1: none)."""
    rows, cols = free.shape
    dist = np.full(free.shape, -1, np.int64)
    dist[source] = 0
    queue = deque([source])
    while queue:
        r, c = queue.popleft()
        for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nr < rows and 0 <= nc < cols and free[nr, nc] and dist[nr, nc] < 0:
                dist[nr, nc] = dist[r, c] + 1
                queue.append((nr, nc))
    return dist


def adjacent(cells: np.ndarray, target: tuple[int, int]) -> np.ndarray:
    """bool [N]: which ``cells`` [N, 2] are a 4-neighbour of ``target``."""
    return np.abs(cells - np.asarray(target)).sum(1) == 1
