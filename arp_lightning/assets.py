"""Sprites, colours and level themes drawn by the project itself, shared by every game.

The maze and platformer games render with it, and the synthetic captioned corpus of the
encoder issue draws its random scenes with it, so a shape or colour added here is at once
available to all of them.

API
---
- :data:`COLOURS` ``name -> (r, g, b)``; :func:`colour` looks one up (one clear error for an
  unknown name).
- :data:`SHAPES` ``name -> implicit function``; :func:`shape` registers one as a decorator.
  A shape is a function ``(x, y) -> bool array`` over coordinates in ``[-1, 1]`` with ``y``
  pointing up; it is inside-or-outside, nothing more, so a new shape is a few lines.
- :func:`shape_mask(name, size) <shape_mask>` -> ``float32 [size, size]`` alpha, anti-aliased
  by supersampling (crisp 0/1 below :data:`CRISP_BELOW` pixels), cached and read-only.
- :class:`Sprite` (``rgb`` uint8 ``[h, w, 3]``, ``alpha`` float32 ``[h, w]``);
  :func:`sprite(shape, colour, size) <sprite>` for one colour, :func:`layered_sprite` for
  several shapes painted in order (the mouse: body, ears, eye).
- :func:`paste(canvas, sprite, top, left) <paste>` alpha-blends a sprite into an RGB uint8
  canvas in place, clipping at the borders; :meth:`Sprite.over` blends onto a patch.
- :class:`Theme` (background, wall and floor colours plus texture patterns) and
  :func:`sample_theme(rng) <sample_theme>`; :meth:`Theme.tile(kind, size) <Theme.tile>` draws
  a ``kind`` in ``{"wall", "floor", "background"}`` texture tile, deterministic per theme.
- :data:`PATTERNS` ``name -> texture function``; :func:`pattern` registers one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np


class AssetError(ValueError):
    """An unknown shape, colour or pattern name."""


COLOURS: dict[str, tuple[int, int, int]] = {
    "yellow": (250, 215, 30),
    "red": (225, 35, 35),
    "blue": (40, 90, 235),
    "green": (40, 190, 60),
    "orange": (250, 135, 20),
    "purple": (150, 55, 200),
    "pink": (245, 130, 190),
    "cyan": (40, 210, 225),
    "white": (245, 245, 245),
    "grey": (150, 150, 150),
    "brown": (130, 85, 45),
    "black": (15, 15, 15),
}


def colour(name: str) -> np.ndarray:
    """The named colour as a ``uint8 [3]`` array."""
    try:
        return np.array(COLOURS[name], np.uint8)
    except KeyError:
        raise AssetError(f"unknown colour '{name}'; known colours: {', '.join(COLOURS)}") from None


ShapeFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
SHAPES: dict[str, ShapeFn] = {}
SUPERSAMPLING = 4
CRISP_BELOW = 10  # sprites smaller than this are drawn without anti-aliasing


def shape(name: str) -> Callable[[ShapeFn], ShapeFn]:
    """Register an implicit shape ``(x, y) -> inside`` under ``name``."""

    def register(fn: ShapeFn) -> ShapeFn:
        if name in SHAPES:
            raise AssetError(f"shape '{name}' is defined twice")
        SHAPES[name] = fn
        shape_mask.cache_clear()
        return fn

    return register


def check_shape(name: str) -> None:
    if name not in SHAPES:
        raise AssetError(f"unknown shape '{name}'; known shapes: {', '.join(sorted(SHAPES))}")


@lru_cache(maxsize=1024)
def shape_mask(name: str, size: int) -> np.ndarray:
    """Alpha mask ``float32 [size, size]`` of a shape, anti-aliased by supersampling."""
    check_shape(name)
    h = w = size
    n = SUPERSAMPLING
    ys = 1 - (np.arange(h * n) + 0.5) / (h * n) * 2
    xs = (np.arange(w * n) + 0.5) / (w * n) * 2 - 1
    x, y = np.meshgrid(xs, ys)
    inside = SHAPES[name](x, y).astype(np.float32)
    mask = inside.reshape(h, n, w, n).mean(axis=(1, 3))
    if min(h, w) < CRISP_BELOW:
        # A few pixels per sprite: blending edges would wash the colour into the floor.
        mask = (mask >= 0.4).astype(np.float32)
    mask.setflags(write=False)
    return mask


@dataclass(frozen=True)
class Sprite:
    """An RGB image with per-pixel opacity."""

    rgb: np.ndarray
    alpha: np.ndarray

    def over(self, background: np.ndarray) -> np.ndarray:
        """This sprite alpha-blended over a background patch of the same size (or a colour)."""
        a = self.alpha[..., None]
        out = self.rgb * a + np.broadcast_to(background, self.rgb.shape) * (1 - a)
        return np.rint(out).astype(np.uint8)


def sprite(shape_name: str, colour_name: str, size: int) -> Sprite:
    """One shape in one named colour, ``size`` pixels square."""
    return layered_sprite([(shape_name, colour_name)], size)


def layered_sprite(layers: Sequence[tuple[str, str]], size: int) -> Sprite:
    """Shapes painted in order, each ``(shape, colour)``, into one ``size`` square sprite."""
    rgb = np.zeros((size, size, 3), np.float32)
    alpha = np.zeros((size, size), np.float32)
    for shape_name, colour_name in layers:
        a = shape_mask(shape_name, size)
        rgb = colour(colour_name) * a[..., None] + rgb * (1 - a[..., None])
        alpha = a + alpha * (1 - a)
    safe = np.where(alpha > 0, alpha, 1)[..., None]
    # rgb so far is premultiplied by alpha; store it straight.
    return Sprite(np.clip(np.rint(rgb / safe), 0, 255).astype(np.uint8), alpha)


def paste(canvas: np.ndarray, sprite_: Sprite, top: int, left: int) -> None:
    """Alpha-blend ``sprite_`` into ``canvas`` (uint8 ``[H, W, 3]``) in place, clipped."""
    h, w = sprite_.alpha.shape
    y0, x0 = max(top, 0), max(left, 0)
    y1, x1 = min(top + h, canvas.shape[0]), min(left + w, canvas.shape[1])
    if y0 >= y1 or x0 >= x1:
        return
    part = Sprite(
        sprite_.rgb[y0 - top : y1 - top, x0 - left : x1 - left],
        sprite_.alpha[y0 - top : y1 - top, x0 - left : x1 - left],
    )
    canvas[y0:y1, x0:x1] = part.over(canvas[y0:y1, x0:x1])


# ---------------------------------------------------------------------------------------
# Shapes. Coordinates are in [-1, 1], y up; each returns a boolean "inside" array.


def _disk(x: np.ndarray, y: np.ndarray, cx: float, cy: float, r: float) -> np.ndarray:
    return (x - cx) ** 2 + (y - cy) ** 2 < r**2


def _segment(
    x: np.ndarray, y: np.ndarray, a: tuple[float, float], b: tuple[float, float], width: float
) -> np.ndarray:
    """Points within ``width / 2`` of the segment from ``a`` to ``b``."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0, 1)
    return (x - ax - t * dx) ** 2 + (y - ay - t * dy) ** 2 < (width / 2) ** 2


def _polygon(x: np.ndarray, y: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Even-odd rule point-in-polygon test."""
    inside = np.zeros(x.shape, bool)
    for (x0, y0), (x1, y1) in zip(points, np.roll(points, -1, axis=0), strict=True):
        crosses = (y0 > y) != (y1 > y)
        x_at = x0 + (y - y0) * (x1 - x0) / np.where(y1 == y0, 1e-12, y1 - y0)
        inside ^= crosses & (x < x_at)
    return inside


@shape("cheese")
def cheese(x, y):
    """A wedge of cheese with two holes."""
    body = _polygon(x, y, np.array([[-0.9, -0.7], [0.9, -0.7], [0.9, 0.75], [-0.9, 0.1]]))
    holes = _disk(x, y, -0.3, -0.25, 0.2) | _disk(x, y, 0.45, 0.1, 0.16)
    return body & ~holes


@shape("gem")
def gem(x, y):
    """A cut gem: a hexagonal crown over a pointed pavilion."""
    crown = _polygon(x, y, np.array([[-0.85, 0.25], [-0.45, 0.7], [0.45, 0.7], [0.85, 0.25]]))
    pavilion = _polygon(x, y, np.array([[-0.85, 0.25], [0.85, 0.25], [0.0, -0.85]]))
    return crown | pavilion


@shape("diagonal_line")
def diagonal_line(x, y):
    """A thick line from bottom-left to top-right."""
    return _segment(x, y, (-0.75, -0.75), (0.75, 0.75), 0.45)


@shape("straight_line")
def straight_line(x, y):
    """A thick vertical line."""
    return _segment(x, y, (0.0, -0.8), (0.0, 0.8), 0.45)


@shape("star")
def star(x, y):
    """A five-pointed star."""
    angles = np.pi / 2 + np.arange(10) * np.pi / 5
    radii = np.where(np.arange(10) % 2 == 0, 0.95, 0.4)
    return _polygon(x, y, np.stack([radii * np.cos(angles), radii * np.sin(angles) - 0.08], 1))


@shape("key")
def key(x, y):
    """A key: a ring bow, a shaft and two teeth."""
    ring = _disk(x, y, -0.5, 0.0, 0.42) & ~_disk(x, y, -0.5, 0.0, 0.2)
    shaft = (x > -0.12) & (x < 0.9) & (np.abs(y) < 0.13)
    teeth = ((np.abs(x - 0.55) < 0.09) | (np.abs(x - 0.8) < 0.09)) & (y < 0) & (y > -0.42)
    return ring | shaft | teeth


@shape("coin")
def coin(x, y):
    """A coin: a disk with an engraved ring."""
    return _disk(x, y, 0, 0, 0.85) & ~(_disk(x, y, 0, 0, 0.62) & ~_disk(x, y, 0, 0, 0.5))


@shape("square")
def square(x, y):
    """A filled square (solid tiles, crates)."""
    return (np.abs(x) < 0.9) & (np.abs(y) < 0.9)


@shape("mouse")
def mouse(x, y):
    """The maze agent seen from above: body, head and two round ears."""
    body = ((x / 0.55) ** 2 + ((y + 0.2) / 0.7) ** 2) < 1
    head = _disk(x, y, 0, 0.42, 0.32)
    ears = _disk(x, y, -0.42, 0.62, 0.24) | _disk(x, y, 0.42, 0.62, 0.24)
    tail = _segment(x, y, (0.0, -0.85), (0.35, -0.98), 0.1)
    return body | head | ears | tail


@shape("mouse_ears")
def mouse_ears(x, y):
    return _disk(x, y, -0.42, 0.62, 0.13) | _disk(x, y, 0.42, 0.62, 0.13)


@shape("mouse_eyes")
def mouse_eyes(x, y):
    return _disk(x, y, -0.13, 0.48, 0.08) | _disk(x, y, 0.13, 0.48, 0.08)


MOUSE_LAYERS = (("mouse", "grey"), ("mouse_ears", "pink"), ("mouse_eyes", "black"))


# ---------------------------------------------------------------------------------------
# Themes: per-level colours and textures, as in Procgen's per-level visual variety.

PatternFn = Callable[[int, np.random.Generator], np.ndarray]
PATTERNS: dict[str, PatternFn] = {}


def pattern(name: str) -> Callable[[PatternFn], PatternFn]:
    """Register a texture ``(size, rng) -> float32 [size, size]`` brightness map near 1."""

    def register(fn: PatternFn) -> PatternFn:
        PATTERNS[name] = fn
        return fn

    return register


@pattern("flat")
def flat(size: int, rng: np.random.Generator) -> np.ndarray:
    return np.ones((size, size), np.float32)


@pattern("noise")
def noise(size: int, rng: np.random.Generator) -> np.ndarray:
    return (1 + rng.uniform(-0.12, 0.12, (size, size))).astype(np.float32)


@pattern("bricks")
def bricks(size: int, rng: np.random.Generator) -> np.ndarray:
    """Two courses of bricks per tile, with darker mortar lines."""
    out = np.ones((size, size), np.float32)
    half = max(size // 2, 1)
    out[::half] = 0.7
    out[:half, 0] = 0.7
    out[half:, half % size] = 0.7
    return out


@pattern("checker")
def checker(size: int, rng: np.random.Generator) -> np.ndarray:
    half = max(size // 2, 1)
    yy, xx = np.indices((size, size))
    return np.where(((yy // half) + (xx // half)) % 2 == 0, 1.0, 0.88).astype(np.float32)


TILE_KINDS = ("wall", "floor", "background")


@dataclass(frozen=True)
class Theme:
    """A level's look: base colours and texture patterns of wall, floor and background."""

    wall: tuple[int, int, int]
    floor: tuple[int, int, int]
    background: tuple[int, int, int]
    wall_pattern: str
    floor_pattern: str
    texture_seed: int

    def tile(self, kind: str, size: int) -> np.ndarray:
        """A ``uint8 [size, size, 3]`` texture tile of ``wall``, ``floor`` or ``background``."""
        if kind not in TILE_KINDS:
            raise AssetError(f"unknown tile kind '{kind}'; expected wall, floor or background")
        base = np.array(getattr(self, kind), np.float32)
        name = {"wall": self.wall_pattern, "floor": self.floor_pattern}.get(kind, "flat")
        rng = np.random.default_rng([self.texture_seed, TILE_KINDS.index(kind)])
        brightness = PATTERNS[name](size, rng)
        return np.clip(np.rint(base * brightness[..., None]), 0, 255).astype(np.uint8)


def _hsv_to_rgb(h: float, s: float, v: float) -> tuple[int, int, int]:
    i = int(h * 6) % 6
    f = h * 6 - int(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    r, g, b = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]
    return int(r * 255), int(g * 255), int(b * 255)


def sample_theme(rng: np.random.Generator) -> Theme:
    """A random theme whose floor stays dark and muted, so coloured objects stand out.

    Walls are mid-bright and of another hue than the floor; the background is a darker
    wall colour. Every draw comes from ``rng``, so a level seed fixes its theme.
    """
    floor_hue, hue_shift = rng.uniform(0, 1), rng.uniform(0.25, 0.75)
    floor = _hsv_to_rgb(floor_hue, rng.uniform(0.1, 0.45), rng.uniform(0.12, 0.3))
    wall_hue = (floor_hue + hue_shift) % 1
    wall_s, wall_v = rng.uniform(0.15, 0.5), rng.uniform(0.45, 0.7)
    wall = _hsv_to_rgb(wall_hue, wall_s, wall_v)
    background = _hsv_to_rgb(wall_hue, wall_s, wall_v * 0.55)
    wall_pattern = str(rng.choice(["flat", "noise", "bricks"]))
    floor_pattern = str(rng.choice(["flat", "noise", "checker"]))
    return Theme(wall, floor, background, wall_pattern, floor_pattern,
                 int(rng.integers(2**31)))


# ---------------------------------------------------------------------------------------
# Platformer sprites (CoinRun): the runner, the saw and the pacing enemy. Shapes face right;
# mirror the sprite's columns for the left-facing version.


@shape("saw")
def saw(x, y):
    """A circular saw blade: sixteen teeth around a hub with a hole."""
    angles = np.arange(32) * np.pi / 16
    radii = np.where(np.arange(32) % 2 == 0, 0.95, 0.72)
    blade = _polygon(x, y, np.stack([radii * np.cos(angles), radii * np.sin(angles)], 1))
    return blade & ~_disk(x, y, 0, 0, 0.18)


@shape("saw_hub")
def saw_hub(x, y):
    return _disk(x, y, 0, 0, 0.42) & ~_disk(x, y, 0, 0, 0.18)


@shape("runner")
def runner(x, y):
    """The platformer agent, three quarters of a tile wide: head, torso and two legs."""
    head = _disk(x, y, 0.05, 0.5, 0.36)
    torso = ((x / 0.55) ** 2 + ((y + 0.1) / 0.42) ** 2) < 1
    legs = (_segment(x, y, (-0.25, -0.35), (-0.3, -0.92), 0.24)
            | _segment(x, y, (0.25, -0.35), (0.3, -0.92), 0.24))
    return head | torso | legs


@shape("runner_eye")
def runner_eye(x, y):
    return _disk(x, y, 0.22, 0.55, 0.14)


@shape("runner_pupil")
def runner_pupil(x, y):
    return _disk(x, y, 0.28, 0.55, 0.07)


RUNNER_LAYERS = (("runner", "green"), ("runner_eye", "white"), ("runner_pupil", "black"))


@shape("enemy")
def enemy(x, y):
    """A pacing slime: a dome with a flat, wavy base."""
    dome = ((x / 0.92) ** 2 + ((y + 0.55) / 1.2) ** 2 < 1) & (y > -0.85)
    return dome & ~((y < -0.7) & (np.cos(x * 9) > 0.6))


@shape("enemy_eyes")
def enemy_eyes(x, y):
    return _disk(x, y, 0.0, 0.05, 0.2) | _disk(x, y, 0.45, 0.05, 0.2)


@shape("enemy_pupils")
def enemy_pupils(x, y):
    return _disk(x, y, 0.08, 0.02, 0.09) | _disk(x, y, 0.53, 0.02, 0.09)


ENEMY_LAYERS = (("enemy", "purple"), ("enemy_eyes", "white"), ("enemy_pupils", "black"))
SAW_LAYERS = (("saw", "grey"), ("saw_hub", "white"))
SURFACE_BRIGHTNESS = 1.35


def platform_tiles(theme: Theme, size: int) -> np.ndarray:
    """The platformer look of a theme: ``uint8 [3, size, size, 3]`` sky, ground, and ground
    lit on its top edge where it meets the sky (the envs and the corpus draw levels with it)."""
    sky, ground = theme.tile("floor", size), theme.tile("wall", size)
    surface = ground.copy()
    lit = max(size // 8, 1)
    surface[:lit] = np.clip(surface[:lit] * SURFACE_BRIGHTNESS, 0, 255).astype(np.uint8)
    return np.stack([sky, ground, surface])


def tiled(tiles: np.ndarray, kinds: np.ndarray) -> np.ndarray:
    """An image of ``tiles[kinds[r, c]]`` laid out on the grid of ``kinds`` (row 0 on top)."""
    rows, cols = kinds.shape
    t = tiles.shape[1]
    return tiles[kinds].transpose(0, 2, 1, 3, 4).reshape(rows * t, cols * t, 3)
