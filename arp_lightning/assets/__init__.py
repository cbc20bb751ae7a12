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

:mod:`.sprites` holds the colours, the shape registry, the masks and the sprites;
:mod:`.shapes` the shapes, registered on import; :mod:`.themes` the themes and the
platformer's tiles (:func:`platform_tiles`, :func:`tiled`).
"""

from arp_lightning.assets.shapes import ENEMY_LAYERS, MOUSE_LAYERS, RUNNER_LAYERS, SAW_LAYERS
from arp_lightning.assets.sprites import (
    COLOURS,
    SHAPES,
    AssetError,
    Sprite,
    colour,
    layered_sprite,
    paste,
    shape,
    shape_mask,
    sprite,
)
from arp_lightning.assets.themes import (
    PATTERNS,
    Theme,
    pattern,
    platform_tiles,
    sample_theme,
    tiled,
)

__all__ = ["COLOURS", "ENEMY_LAYERS", "MOUSE_LAYERS", "PATTERNS", "RUNNER_LAYERS", "SAW_LAYERS",
           "SHAPES", "AssetError", "Sprite", "Theme", "colour", "layered_sprite", "paste",
           "pattern", "platform_tiles", "sample_theme", "shape", "shape_mask", "sprite", "tiled"]
