"""Colours, the shape registry, anti-aliased shape masks and sprites (see
:mod:`arp_lightning.assets`)."""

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
