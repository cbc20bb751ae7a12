"""Side-view corpus scenes: a runner, objects, saws and enemies in a platformer level.

Levels come from the corpus's own generator (a random walk of ground heights with chasms
and floating platforms, walls at both ends), never from a task's levels. A frame is the
window of :data:`VIEW_TILES` tiles square centred on the runner, as a platformer's camera
shows it, so objects far along the level are out of sight; their distance is still a fact
of the scene, which lets captions teach what the view says about how far the goal may be.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arp_lightning import assets
from arp_lightning.corpus.scene import (
    IGNORE,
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

ROWS = 12
PIT_ROWS = 5
VIEW_TILES = 8
MIN_COLS, MAX_COLS = 14, 40
MAX_GROUND = 5
PICKUPS = ("coin", "gem")


@dataclass(frozen=True)
class Level:
    """A level's solid tiles and things; grid rows are counted from the top (row 0)."""

    solid: np.ndarray  # bool [ROWS, cols]
    ground: np.ndarray  # int [cols]: ground height in tiles (0: a chasm)
    objects: tuple[SceneObject, ...]
    saws: tuple[tuple[int, int], ...]
    enemies: tuple[tuple[int, int], ...]
    theme: assets.Theme

    @property
    def cols(self) -> int:
        return self.solid.shape[1]

    def top(self, col: int) -> int:
        """The grid row just above column ``col``'s ground."""
        return ROWS - 1 - int(self.ground[col])


def ground_walk(cols: int, rng: np.random.Generator) -> np.ndarray:
    """Column heights: a random walk in [1, MAX_GROUND] with chasms 1-2 tiles wide."""
    heights = np.zeros(cols, np.int64)
    h, c = int(rng.integers(1, 4)), 0
    while c < cols:
        if c > 2 and rng.random() < 0.1:
            c += int(rng.integers(1, 3))  # a chasm stays at height 0
            continue
        if rng.random() < 0.2:
            h = int(np.clip(h + rng.choice([-2, -1, 1, 2]), 1, MAX_GROUND))
        heights[c] = h
        c += 1
    heights[0] = heights[-1] = ROWS
    return heights


def sample_layout(rng: np.random.Generator) -> Level:
    cols = int(rng.integers(MIN_COLS, MAX_COLS + 1))
    ground = ground_walk(cols, rng)
    solid = (ROWS - 1 - np.arange(ROWS))[:, None] < ground[None, :]
    for _ in range(int(rng.integers(0, 3))):  # floating platforms
        start, length = int(rng.integers(2, cols - 4)), int(rng.integers(2, 5))
        height = int(ground[start]) + 3
        if height < ROWS - 2:
            solid[ROWS - 1 - height, start : start + length] = True
    standing = [c for c in range(1, cols - 1) if 0 < ground[c] < ROWS]
    kinds = sample_objects(rng, int(rng.integers(1, 4)))
    if rng.random() < 0.5:  # platformers are full of coins and gems
        kinds[0] = (str(rng.choice(PICKUPS)), kinds[0][1])
        kinds = list(dict.fromkeys(kinds))
    # Objects and hazards take at most half of the columns to stand on; the runner the rest.
    columns = rng.choice(standing, size=max(1, min(len(kinds) + 4, len(standing) // 2)),
                         replace=False)
    objects = tuple(
        SceneObject(s, c, (ROWS - 1 - int(ground[col]) - int(rng.integers(0, 2)), int(col)))
        for (s, c), col in zip(kinds, columns, strict=False))
    rest = [int(col) for col in columns[len(objects):]]
    hazards = [(ROWS - 1 - int(ground[col]), col) for col in rest]
    n_saws = int(rng.integers(0, len(hazards) + 1))
    return Level(solid, ground, objects, tuple(hazards[:n_saws]), tuple(hazards[n_saws:]),
                 assets.sample_theme(rng))


def graded_positions(level: Level, focus: int, count: int,
                     rng: np.random.Generator) -> list[tuple[int, int]]:
    """``count`` runner tiles at spread distances from object ``focus`` (one often right
    beside it), standing on the ground or, a fifth of the time, in mid-jump."""
    things = {o.cell[1] for o in level.objects} | {c for _, c in level.saws + level.enemies}
    columns = [c for c in range(1, level.cols - 1)
               if 0 < level.ground[c] < ROWS and c not in things]
    target = level.objects[focus].cell[1]
    columns.sort(key=lambda c: abs(c - target))
    picks = []
    if count > 1 and rng.random() < 0.5 and abs(columns[0] - target) <= 1:
        picks.append(columns[0])
    strata = np.array_split(np.array(columns), count - len(picks))
    picks += [int(s[int(rng.integers(len(s)))]) for s in strata if len(s)]
    while len(picks) < count:
        picks.append(int(rng.choice(columns)))
    return [(level.top(c) - (int(rng.integers(1, 3)) if rng.random() < 0.2 else 0), c)
            for c in picks]


def pose(rng: np.random.Generator) -> dict[str, bool]:
    """How the runner is drawn besides where: facing left a third of the time."""
    return {"facing_left": bool(rng.random() < 1 / 3)}


def in_view(runner: tuple[int, int], cell: tuple[int, int]) -> bool:
    half = VIEW_TILES // 2
    return abs(cell[0] - runner[0]) < half and abs(cell[1] - runner[1]) < half


def facts(level: Level, runner: tuple[int, int], focus: int) -> Facts:
    steps = tuple(abs(o.cell[0] - runner[0]) + abs(o.cell[1] - runner[1]) for o in level.objects)
    hazards = tuple(sorted({noun for noun, cells in (("saw", level.saws), ("enemy", level.enemies))
                            for cell in cells if in_view(runner, cell)}))
    return Facts("side-view", "runner", level.objects, steps,
                 tuple(direction(runner, o.cell) for o in level.objects),
                 tuple(in_view(runner, o.cell) for o in level.objects), hazards, focus)


def agent_pixel(level: Level, runner: tuple[int, int], frame_size: int) -> tuple[int, int]:
    """The camera window is centred on the runner's tile: the frame's centre."""
    return frame_size // 2, frame_size // 2


def region_texts() -> set[str]:
    """Every name :func:`regions` can give a pixel."""
    return ({object_text(SceneObject(s, c, (0, 0))) for s in object_shapes()
             for c in object_colours()}
            | {"a runner", "a saw", "an enemy", "the ground", "the sky"})


def _level_solid(level: Level) -> np.ndarray:
    """The level's solid tiles with the pits below it (ground continues where there is no
    chasm)."""
    return np.vstack([level.solid, np.repeat((level.ground > 0)[None], PIT_ROWS, 0)])


def _sprites(level: Level, tile: int) -> list[tuple[assets.Sprite, str, tuple[int, int]]]:
    """(sprite, region name, tile) of every thing but the runner, drawn in this order."""
    things = [(assets.sprite(o.shape, o.colour, tile), object_text(o), o.cell)
              for o in level.objects]
    things += [(assets.layered_sprite(assets.SAW_LAYERS, tile), "a saw", s) for s in level.saws]
    things += [(assets.layered_sprite(assets.ENEMY_LAYERS, tile), "an enemy", e)
               for e in level.enemies]
    return things


def _runner_sprite(tile: int, facing_left: bool) -> assets.Sprite:
    sprite = assets.layered_sprite(assets.RUNNER_LAYERS, tile)
    if facing_left:
        sprite = assets.Sprite(sprite.rgb[:, ::-1], sprite.alpha[:, ::-1])
    return sprite


def _window(canvas: np.ndarray, runner: tuple[int, int], tile: int, fill, frame_size: int
            ) -> np.ndarray:
    """The camera window of :data:`VIEW_TILES` tiles centred on the runner's tile, cut from
    the level ``canvas`` (``fill`` outside it) and resized to ``frame_size``."""
    window = VIEW_TILES * tile
    frame = np.empty((window, window, *canvas.shape[2:]), canvas.dtype)
    frame[:] = fill
    top = runner[0] * tile + tile // 2 - window // 2
    left = runner[1] * tile + tile // 2 - window // 2
    h, w = canvas.shape[:2]
    y0, x0, y1, x1 = max(top, 0), max(left, 0), min(top + window, h), min(left + window, w)
    frame[y0 - top : y1 - top, x0 - left : x1 - left] = canvas[y0:y1, x0:x1]
    if window != frame_size:
        idx = np.arange(frame_size) * window // frame_size
        frame = frame[idx][:, idx]
    return np.ascontiguousarray(frame)


def regions(level: Level, runner: tuple[int, int], frame_size: int,
            facing_left: bool = False) -> Regions:
    """What each pixel of :func:`draw`'s frame shows: ground, sky, the things' and the
    runner's sprite pixels; outside the level is left out."""
    tile = -(-frame_size // VIEW_TILES)
    solid = _level_solid(level)
    paint = RegionPainter((solid.shape[0] * tile, solid.shape[1] * tile))
    tiles = np.repeat(np.repeat(solid, tile, 0), tile, 1)
    paint.paint(tiles, "the ground", False)
    paint.paint(~tiles, "the sky", False)
    things = _sprites(level, tile)
    things.append((_runner_sprite(tile, facing_left), "a runner", runner))
    for sprite, name, (r, c) in things:
        paint.paint(sprite.alpha >= 0.5, name, True, r * tile, c * tile)
    return paint.regions(_window(paint.ids, runner, tile, IGNORE, frame_size))


def draw(level: Level, runner: tuple[int, int], frame_size: int,
         facing_left: bool = False) -> np.ndarray:
    """The camera window around the runner, ``uint8 [frame_size, frame_size, 3]``."""
    tile = -(-frame_size // VIEW_TILES)
    tiles = assets.platform_tiles(level.theme, tile)
    solid = _level_solid(level)
    exposed = solid & ~np.vstack([np.zeros((1, level.cols), bool), solid[:-1]])
    image = assets.tiled(tiles, np.where(exposed, 2, solid.astype(np.int64)))
    things = [(sprite, cell) for sprite, _, cell in _sprites(level, tile)]
    things.append((_runner_sprite(tile, facing_left), runner))
    for sprite, (r, c) in things:
        assets.paste(image, sprite, r * tile, c * tile)
    return _window(image, runner, tile, level.theme.background, frame_size)
