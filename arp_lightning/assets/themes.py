"""Level themes: per-level colours and textures, as in Procgen's per-level visual variety,
and the platformer's tiles drawn from them (see :mod:`arp_lightning.assets`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from arp_lightning.assets.sprites import AssetError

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
