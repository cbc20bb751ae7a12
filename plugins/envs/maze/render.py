"""Drawing a maze level: a static background per level and the mouse's tile patch.

Objects never move and disappear only when an episode ends, so everything but the mouse
is drawn once per level; a step only writes the mouse's tile into a copy of it. Tiles are
square with ``frame_size // size`` pixels, the grid centred, the margin the theme's
background colour (the world outside the maze).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from arp_lightning import assets
from arp_lightning_plugins.envs.maze.level import Level, generate_level
from arp_lightning_plugins.envs.maze.variant import Variant


@dataclass(frozen=True)
class LevelDrawing:
    """A level with its background frame and the mouse tile, ready to step and render."""

    level: Level
    background: np.ndarray  # uint8 [frame_size, frame_size, 3], read-only
    mouse_tile: np.ndarray  # uint8 [tile, tile, 3]: the mouse over the floor
    tile: int
    margin: int


def tile_geometry(frame_size: int, size: int) -> tuple[int, int]:
    """Tile side in pixels and the top/left margin that centres a ``size`` grid."""
    tile = frame_size // size
    return tile, (frame_size - tile * size) // 2


def draw_background(level: Level, frame_size: int) -> np.ndarray:
    tile, margin = tile_geometry(frame_size, level.size)
    frame = np.empty((frame_size, frame_size, 3), np.uint8)
    frame[:] = level.theme.background
    wall, floor = level.theme.tile("wall", tile), level.theme.tile("floor", tile)
    walls = np.repeat(np.repeat(level.walls, tile, 0), tile, 1)[..., None]
    grid = np.where(walls, np.tile(wall, (level.size, level.size, 1)),
                    np.tile(floor, (level.size, level.size, 1)))
    span = slice(margin, margin + tile * level.size)
    frame[span, span] = grid
    for obj in level.objects:
        r, c = obj.position
        y, x = margin + r * tile, margin + c * tile
        frame[y : y + tile, x : x + tile] = assets.sprite(obj.shape, obj.colour, tile).over(floor)
    return frame


@lru_cache(maxsize=512)
def draw_level(variant: Variant, seed: int, frame_size: int) -> LevelDrawing:
    """Generate and draw level ``seed`` (cached: training envs revisit their 500 levels)."""
    level = generate_level(variant, seed)
    tile, margin = tile_geometry(frame_size, level.size)
    background = draw_background(level, frame_size)
    mouse = assets.layered_sprite(assets.MOUSE_LAYERS, tile).over(level.theme.tile("floor", tile))
    for array in (background, mouse, level.walls):
        array.setflags(write=False)
    return LevelDrawing(level, background, mouse, tile, margin)
