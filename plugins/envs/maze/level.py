"""One maze level from its seed: Kruskal layout, theme, start cell and object positions.

The level is a ``size x size`` grid of tiles (``size`` odd), as in Procgen's maze: the
cells are the tiles at even (row, column), the tiles between two cells are walls unless
Kruskal's algorithm knocked them down, and everything outside the grid is wall. Row 0 is
the top of the image. The layout is a perfect maze (a spanning tree), so there is exactly
one path between two cells; objects that are not the goal are kept off the start-to-goal
path, otherwise no policy could reach the goal without touching them.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from arp_lightning import assets
from arp_lightning_plugins.envs.maze.variant import CORNERS, Variant
from arp_lightning_plugins.envs.variants import VariantError

MAX_LAYOUT_DRAWS = 100
UNREACHABLE = 10_000  # the distance of a wall tile


@dataclass(frozen=True)
class PlacedObject:
    shape: str
    colour: str
    position: tuple[int, int]
    goal: bool


@dataclass(frozen=True)
class Level:
    """Everything a level seed fixes."""

    seed: int
    walls: np.ndarray  # bool [size, size]
    start: tuple[int, int]
    objects: tuple[PlacedObject, ...]
    theme: assets.Theme

    @property
    def size(self) -> int:
        return self.walls.shape[0]

    @property
    def goal(self) -> PlacedObject:
        return next(o for o in self.objects if o.goal)

    def goal_distances(self) -> np.ndarray:
        """Every tile's BFS path length to the goal (:func:`distances_to`)."""
        return distances_to(self.walls, self.goal.position)


def kruskal_maze(cells: int, rng: np.random.Generator) -> np.ndarray:
    """Walls ``bool [2 * cells - 1]^2`` of a perfect maze by randomized Kruskal.

    Every wall between two adjacent cells is a candidate edge; in random order, a wall
    is removed when the cells on its sides are not yet connected (union-find).
    """
    size = 2 * cells - 1
    walls = np.ones((size, size), bool)
    walls[::2, ::2] = False
    parent = list(range(cells * cells))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    edges = [(r, c, r + dr, c + dc) for r in range(cells) for c in range(cells)
             for dr, dc in ((0, 1), (1, 0)) if r + dr < cells and c + dc < cells]
    for k in rng.permutation(len(edges)):
        r0, c0, r1, c1 = edges[k]
        a, b = root(r0 * cells + c0), root(r1 * cells + c1)
        if a != b:
            parent[a] = b
            walls[r0 + r1, c0 + c1] = False
    return walls


def shortest_path(
    walls: np.ndarray, start: tuple[int, int], goal: tuple[int, int],
    blocked: frozenset[tuple[int, int]] = frozenset(),
) -> list[tuple[int, int]] | None:
    """Tiles of a shortest 4-connected path from ``start`` to ``goal`` (BFS), or None."""
    size = walls.shape[0]
    previous: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    queue = deque([start])
    while queue:
        tile = queue.popleft()
        if tile == goal:
            path = [tile]
            while previous[path[-1]] is not None:
                path.append(previous[path[-1]])
            return path[::-1]
        r, c = tile
        for nxt in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if (0 <= nxt[0] < size and 0 <= nxt[1] < size and not walls[nxt]
                    and nxt not in previous and nxt not in blocked):
                previous[nxt] = tile
                queue.append(nxt)
    return None


def distances_to(walls: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """BFS path length from every tile to ``goal`` around walls, int64 [size, size];
    :data:`UNREACHABLE` on walls and on tiles no path leads from.

    Objects do not block it: in a perfect maze the path from any tile the mouse can reach to
    the goal passes no other object (they are kept off the start-to-goal path), so this is
    the planner's distance wherever the mouse can be.
    """
    size = walls.shape[0]
    distance = np.full((size, size), UNREACHABLE, np.int64)
    distance[goal] = 0
    queue = deque([goal])
    while queue:
        r, c = queue.popleft()
        for nxt in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if (0 <= nxt[0] < size and 0 <= nxt[1] < size and not walls[nxt]
                    and distance[nxt] == UNREACHABLE):
                distance[nxt] = distance[r, c] + 1
                queue.append(nxt)
    return distance


def corner_cell(corner: str, size: int) -> tuple[int, int]:
    return (0 if corner.startswith("top") else size - 1,
            size - 1 if corner.endswith("right") else 0)


def generate_level(variant: Variant, seed: int) -> Level:
    """The level of ``seed``: size, layout, theme, start and objects, in that draw order.

    A layout on which the objects do not fit (too few cells off the start-to-goal path,
    or a cornered object on it) is drawn again from the same generator.
    """
    rng = np.random.default_rng(seed)
    for _ in range(MAX_LAYOUT_DRAWS):
        level = _draw_level(variant, seed, rng)
        if level is not None:
            return level
    raise VariantError(
        f"maze variant {variant.id or ''}: the objects do not fit off the path to the goal on "
        f"level {seed} in {MAX_LAYOUT_DRAWS} layouts; use a larger maze_size or fewer objects"
    )


def _draw_level(variant: Variant, seed: int, rng: np.random.Generator) -> Level | None:
    low, high = variant.maze_size
    size = int(rng.choice(np.arange(low, high + 1, 2)))
    walls = kruskal_maze((size + 1) // 2, rng)
    theme = assets.sample_theme(rng)
    cells = [(r, c) for r in range(0, size, 2) for c in range(0, size, 2)]
    rules = [variant.start, *(o.place for o in variant.objects)]
    corners = {corner_cell(rule, size) for rule in rules if rule in CORNERS}

    def place(rule: str, avoid: set[tuple[int, int]]) -> tuple[int, int] | None:
        if rule in CORNERS:
            cell = corner_cell(rule, size)
            return None if cell in avoid else cell
        free = [cell for cell in cells if cell not in avoid and cell not in corners]
        return free[int(rng.integers(len(free)))] if free else None

    start = place(variant.start, set())
    goal_spec = variant.objects[variant.goal_index]
    goal_cell = place(goal_spec.place, {start})
    taken = {start, goal_cell}
    avoid = taken | set(shortest_path(walls, start, goal_cell))
    positions = {variant.goal_index: goal_cell}
    for i, spec in enumerate(variant.objects):
        if i != variant.goal_index:
            cell = place(spec.place, avoid)
            if cell is None:
                return None
            positions[i] = cell
            avoid.add(cell)
    objects = tuple(
        PlacedObject(spec.shape, spec.colour, positions[i], spec.goal)
        for i, spec in enumerate(variant.objects)
    )
    return Level(seed, walls, start, objects, theme)
