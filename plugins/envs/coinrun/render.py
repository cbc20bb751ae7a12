"""Drawing CoinRun: a static image per level and a camera window that follows the agent.

Ground, sky, saws and the goal object never move (the episode ends when the goal is
touched), so each level is drawn once, at ``tile`` pixels per tile. A frame is the window
of ``VIEW_TILES x VIEW_TILES`` tiles centred on the agent, cut from that image (the world
outside the level is the theme's background colour), with the enemies and the agent pasted
over it. The agent sits at a fixed spot of the window, so pasting it is one slice for the
whole batch; enemies are gathered, blended and scattered with array indexing.

Frames are drawn at ``VIEW_TILES * tile`` pixels with ``tile`` the smallest multiple of
``TILE`` covering ``frame_size / VIEW_TILES`` (so that one physics unit is a whole number of
pixels), then resized to ``frame_size`` by nearest neighbour when the two differ.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from arp_lightning import assets
from arp_lightning_plugins.envs.coinrun.levels import ROWS, Level, generate_level
from arp_lightning_plugins.envs.coinrun.physics import (
    AGENT_W,
    ENEMY_H,
    ENEMY_RANGE,
    TILE,
    LevelArrays,
    State,
    enemy_x,
)
from arp_lightning_plugins.envs.coinrun.variant import GoalSpec

VIEW_TILES = 8
PIT_ROWS = VIEW_TILES // 2 + 1


@dataclass(frozen=True)
class Geometry:
    """Pixel sizes for one ``frame_size``: tile, unit, drawn window and pasting margin."""

    frame_size: int
    tile: int
    unit: int
    window: int
    margin: int

    @property
    def canvas(self) -> int:
        return self.window + 2 * self.margin


@lru_cache(maxsize=64)
def geometry(frame_size: int) -> Geometry:
    unit = -(-frame_size // (VIEW_TILES * TILE))
    tile = unit * TILE
    return Geometry(frame_size, tile, unit, VIEW_TILES * tile, tile)


@dataclass(frozen=True)
class LevelDrawing:
    """A level with its static image and the look of the world around it (read-only)."""

    level: Level
    image: np.ndarray  # uint8 [(ROWS + PIT_ROWS) * tile, cols * tile, 3], level top first
    outside: np.ndarray  # uint8 [canvas, 3]: a row of the theme's background colour


def draw_image(level: Level, goal: GoalSpec, geo: Geometry) -> LevelDrawing:
    """Sky, ground (lit where it meets the sky), saws and the goal object of ``level``."""
    theme = assets.sample_theme(np.random.default_rng(level.theme))
    tile = geo.tile
    tiles = assets.platform_tiles(theme, tile)
    sky = tiles[0]
    # Below the level the ground goes on down and the chasms are bottomless pits.
    solid = np.vstack([level.solid()[::-1], np.repeat(level.ground[None] > 0, PIT_ROWS, 0)])
    exposed = solid & ~np.vstack([np.zeros((1, level.cols), bool), solid[:-1]])
    kinds = np.where(exposed, 2, solid.astype(np.int64))
    image = assets.tiled(tiles, kinds)
    things = [(level.goal, assets.sprite(goal.shape, goal.colour, tile))]
    things += [(s, assets.layered_sprite(assets.SAW_LAYERS, tile)) for s in level.saws]
    for (row, col), sprite in things:
        top, left = (ROWS - 1 - row) * tile, col * tile
        image[top : top + tile, left : left + tile] = sprite.over(sky)
    # A whole row, so that filling a canvas broadcasts over rows only (much faster).
    outside = np.tile(np.array(theme.background, np.uint8), (geo.canvas, 1))
    for array in (image, outside):
        array.setflags(write=False)
    return LevelDrawing(level, image, outside)


@lru_cache(maxsize=512)
def draw_level(seed: int, goal: GoalSpec, frame_size: int) -> LevelDrawing:
    """Generate and draw level ``seed`` (cached: training envs revisit their levels)."""
    return draw_image(generate_level(seed, goal.place), goal, geometry(frame_size))


@dataclass(frozen=True)
class Paint:
    """A sprite ready to blend in float32: ``rgb * alpha`` and ``1 - alpha``."""

    rgb_alpha: np.ndarray  # float32 [..., t, t, 3]
    keep: np.ndarray  # float32 [..., t, t, 1]

    def over(self, patch: np.ndarray) -> np.ndarray:
        return np.rint(self.rgb_alpha + patch * self.keep).astype(np.uint8)


def _facing_pair(layers: tuple[tuple[str, str], ...], tile: int) -> Paint:
    """Right- and left-facing versions of a layered sprite, stacked on axis 0."""
    s = assets.layered_sprite(layers, tile)
    rgb = np.stack([s.rgb, s.rgb[:, ::-1]]).astype(np.float32)
    alpha = np.stack([s.alpha, s.alpha[:, ::-1]])[..., None]
    return Paint(rgb * alpha, 1 - alpha)


@lru_cache(maxsize=64)
def moving_sprites(tile: int) -> tuple[Paint, Paint]:
    """The agent and enemy sprites, each ``[2 (right, left), tile, tile, ...]``."""
    return _facing_pair(assets.RUNNER_LAYERS, tile), _facing_pair(assets.ENEMY_LAYERS, tile)


def render_frames(
    geo: Geometry, drawings: list[LevelDrawing], levels: LevelArrays, state: State,
    facing_left: np.ndarray,
) -> np.ndarray:
    """Frames ``uint8 [B, frame_size, frame_size, 3]`` of a batch, one drawing per slot."""
    n, c, u = len(drawings), geo.canvas, geo.unit
    # The window's top-left corner in level-image pixels, the agent's centre in the middle.
    left = state.x * u + (AGENT_W * u) // 2 - geo.window // 2 - geo.margin
    top = (ROWS * TILE - state.y - 2) * u - geo.window // 2 - geo.margin
    canvas = np.empty((n, c, c, 3), np.uint8)
    for e, (d, t, l) in enumerate(zip(drawings, top.tolist(), left.tolist(), strict=True)):
        h, w = d.image.shape[:2]
        y0, x0, y1, x1 = max(t, 0), max(l, 0), min(t + c, h), min(l + c, w)
        if y1 - y0 != c or x1 - x0 != c:
            canvas[e] = d.outside
        if y0 < y1 and x0 < x1:
            canvas[e, y0 - t : y1 - t, x0 - l : x1 - l] = d.image[y0:y1, x0:x1]
    agent, enemy = moving_sprites(geo.tile)
    _paste_enemies(geo, canvas, enemy, levels, state, left, top)
    ax = geo.margin + geo.window // 2 - (AGENT_W * u) // 2 - u // 2
    ay = geo.margin + geo.window // 2 - 2 * u
    patch = canvas[:, ay : ay + geo.tile, ax : ax + geo.tile]
    side = facing_left.astype(np.int64)
    canvas[:, ay : ay + geo.tile, ax : ax + geo.tile] = Paint(
        agent.rgb_alpha[side], agent.keep[side]).over(patch)
    frames = canvas[:, geo.margin : geo.margin + geo.window, geo.margin : geo.margin + geo.window]
    if geo.window != geo.frame_size:
        idx = np.arange(geo.frame_size) * geo.window // geo.frame_size
        frames = frames[:, idx][:, :, idx]
    return np.ascontiguousarray(frames)


def _paste_enemies(geo: Geometry, canvas: np.ndarray, enemy: Paint, levels: LevelArrays,
                   state: State, left: np.ndarray, top: np.ndarray) -> None:
    """Blend every enemy that overlaps the window into ``canvas``, all at once."""
    slots = np.arange(len(canvas))
    ex = enemy_x(levels, slots, state.t)
    px = ex * geo.unit - left[:, None]
    py = (ROWS * TILE - levels.enemy_y[slots] - ENEMY_H) * geo.unit - top[:, None]
    lo, hi = geo.margin - geo.tile, geo.margin + geo.window
    shown = levels.enemy_valid[slots] & (px > lo) & (px < hi) & (py > lo) & (py < hi)
    e, k = np.nonzero(shown)
    if not len(e):
        return
    moving_left = (state.t[e] + levels.enemy_phase[e, k]) % (2 * ENEMY_RANGE) >= ENEMY_RANGE
    span = np.arange(geo.tile)
    rows = (py[e, k][:, None] + span)[:, :, None]
    cols = (px[e, k][:, None] + span)[:, None, :]
    side = moving_left.astype(np.int64)
    paint = Paint(enemy.rgb_alpha[side], enemy.keep[side])
    canvas[e[:, None, None], rows, cols] = paint.over(canvas[e[:, None, None], rows, cols])
