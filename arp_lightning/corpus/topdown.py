"""Top-down corpus scenes: a mouse and objects on a grid of floor and wall tiles.

Layouts come from the corpus's own generators, never from a task's levels: corridor mazes
by a randomized depth-first backtracker with a few extra openings (the envs use Kruskal's
algorithm and seeded level lists, of which the test levels are part), random fields of
walls, and open rooms. Tiles are square, the grid centred, as games draw them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arp_lightning import assets
from arp_lightning.corpus.scene import (
    Facts,
    RegionPainter,
    Regions,
    SceneObject,
    direction,
    object_colours,
    object_shapes,
    object_text,
    sample_objects,
)
from arp_lightning.placement import path_distances

GRID_SIZES = (5, 7, 9, 11, 13)
LAYOUTS = {"corridors": 0.6, "wall field": 0.25, "room": 0.15}


@dataclass(frozen=True)
class Layout:
    """A grid, its theme and its objects: everything but the mouse."""

    walls: np.ndarray  # bool [size, size]
    objects: tuple[SceneObject, ...]
    theme: assets.Theme

    @property
    def size(self) -> int:
        return self.walls.shape[0]

    def free(self, but: SceneObject | None = None) -> np.ndarray:
        """Tiles the mouse may walk on: floor without objects (``but`` one of them)."""
        free = ~self.walls
        for o in self.objects:
            if o is not but:
                free[o.cell] = False
        return free


def backtracker_maze(size: int, rng: np.random.Generator) -> np.ndarray:
    """Walls of a corridor maze on the odd grid (cells at even tiles), carved depth first,
    then a few walls between cells knocked down so that some loops exist."""
    cells = (size + 1) // 2
    walls = np.ones((size, size), bool)
    start = (int(rng.integers(cells)), int(rng.integers(cells)))
    walls[2 * start[0], 2 * start[1]] = False
    stack, seen = [start], {start}
    while stack:
        r, c = stack[-1]
        nexts = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                 if 0 <= r + dr < cells and 0 <= c + dc < cells and (r + dr, c + dc) not in seen]
        if not nexts:
            stack.pop()
            continue
        nr, nc = nexts[int(rng.integers(len(nexts)))]
        walls[r + nr, c + nc] = walls[2 * nr, 2 * nc] = False
        seen.add((nr, nc))
        stack.append((nr, nc))
    between = np.argwhere(walls & (np.indices(walls.shape).sum(0) % 2 == 1))
    for r, c in between[rng.random(len(between)) < rng.uniform(0, 0.12)]:
        walls[r, c] = False
    return walls


def sample_layout(rng: np.random.Generator) -> Layout:
    """A random grid of one of the :data:`LAYOUTS`, with 1-3 objects on its floor."""
    size = int(rng.choice(GRID_SIZES))
    kind = str(rng.choice(list(LAYOUTS), p=list(LAYOUTS.values())))
    if kind == "corridors":
        walls = backtracker_maze(size, rng)
    elif kind == "wall field":
        walls = rng.random((size, size)) < rng.uniform(0.05, 0.45)
    else:
        walls = np.zeros((size, size), bool)
    kinds = sample_objects(rng, int(rng.integers(1, 4)))
    floor = np.argwhere(~walls)
    if len(floor) < len(kinds) + 4:
        walls[:] = False
        floor = np.argwhere(~walls)
    cells = floor[rng.choice(len(floor), size=len(kinds), replace=False)]
    objects = tuple(SceneObject(s, c, (int(r), int(k))) for (s, c), (r, k) in
                    zip(kinds, cells, strict=True))
    return Layout(walls, objects, assets.sample_theme(rng))


def graded_positions(layout: Layout, focus: int, count: int,
                     rng: np.random.Generator) -> list[tuple[int, int]]:
    """``count`` mouse tiles at spread path distances from object ``focus``: often one right
    beside it, the others one from each distance stratum of the tiles that can reach it."""
    target = layout.objects[focus]
    free = layout.free()
    dist = path_distances(layout.free(but=target), target.cell)
    reachable = np.argwhere((dist > 0) & free)
    if len(reachable) < count:
        spots = np.argwhere(free)
        return [tuple(int(v) for v in spots[i])
                for i in rng.choice(len(spots), size=count, replace=len(spots) < count)]
    order = reachable[np.argsort(dist[tuple(reachable.T)], kind="stable")]
    picks = []
    if count > 1 and rng.random() < 0.5:
        adjacent = order[dist[tuple(order.T)] == 1]
        picks.append(adjacent[int(rng.integers(len(adjacent)))])
    strata = np.array_split(order, count - len(picks))
    picks += [s[int(rng.integers(len(s)))] for s in strata]
    return [(int(r), int(c)) for r, c in picks]


def facts(layout: Layout, mouse: tuple[int, int], focus: int) -> Facts:
    steps = []
    for obj in layout.objects:
        dist = path_distances(layout.free(but=obj), mouse)
        steps.append(int(dist[obj.cell]))
    return Facts("top-down", "mouse", layout.objects, tuple(steps),
                 tuple(direction(mouse, o.cell) for o in layout.objects),
                 (True,) * len(layout.objects), (), focus)


def pose(rng: np.random.Generator) -> dict[str, bool]:
    """The mouse is always drawn the same way; only its tile varies."""
    return {}


def tiling(layout: Layout, frame_size: int) -> tuple[int, int]:
    """(tile size, margin) in pixels: square tiles, the grid centred in the frame."""
    tile = frame_size // layout.size
    return tile, (frame_size - tile * layout.size) // 2


def agent_pixel(layout: Layout, mouse: tuple[int, int], frame_size: int) -> tuple[int, int]:
    """The centre of the mouse's tile in a frame drawn by :func:`draw`."""
    tile, margin = tiling(layout, frame_size)
    return margin + mouse[0] * tile + tile // 2, margin + mouse[1] * tile + tile // 2


def region_texts() -> set[str]:
    """Every name :func:`regions` can give a pixel."""
    return ({object_text(SceneObject(s, c, (0, 0))) for s in object_shapes()
             for c in object_colours()} | {"a mouse", "a wall", "a floor"})


def regions(layout: Layout, mouse: tuple[int, int], frame_size: int) -> Regions:
    """What each pixel of :func:`draw`'s frame shows: walls, floor, the objects and the mouse
    (their sprites' pixels); the margin around the grid is left out."""
    tile, margin = tiling(layout, frame_size)
    paint = RegionPainter((frame_size, frame_size))
    walls = np.repeat(np.repeat(layout.walls, tile, 0), tile, 1)
    paint.paint(walls, "a wall", False, margin, margin)
    paint.paint(~walls, "a floor", False, margin, margin)
    things = [(assets.sprite(o.shape, o.colour, tile), object_text(o), o.cell)
              for o in layout.objects]
    things.append((assets.layered_sprite(assets.MOUSE_LAYERS, tile), "a mouse", mouse))
    for sprite, name, (r, c) in things:
        paint.paint(sprite.alpha >= 0.5, name, True, margin + r * tile, margin + c * tile)
    return paint.regions()


def draw(layout: Layout, mouse: tuple[int, int], frame_size: int) -> np.ndarray:
    """The scene as a uint8 [frame_size, frame_size, 3] frame, tiles centred in the margin."""
    size, theme = layout.size, layout.theme
    tile, margin = tiling(layout, frame_size)
    frame = np.empty((frame_size, frame_size, 3), np.uint8)
    frame[:] = theme.background
    wall, floor = theme.tile("wall", tile), theme.tile("floor", tile)
    grid = np.where(np.repeat(np.repeat(layout.walls, tile, 0), tile, 1)[..., None],
                    np.tile(wall, (size, size, 1)), np.tile(floor, (size, size, 1)))
    frame[margin : margin + tile * size, margin : margin + tile * size] = grid
    sprites = [(assets.sprite(o.shape, o.colour, tile), o.cell) for o in layout.objects]
    sprites.append((assets.layered_sprite(assets.MOUSE_LAYERS, tile), mouse))
    for sprite, (r, c) in sprites:
        assets.paste(frame, sprite, margin + r * tile, margin + c * tile)
    return frame
