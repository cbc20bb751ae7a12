"""Which pixel of an env's frame holds which named object: the goal and the distractors.

:func:`object_pixels` reads the current state of a single env (``env.unwrapped``) and gives
each object of interest in view: its name as a text target (:func:`object_name`: "a
<colour> <shape>", the shape's underscores as spaces, "a red diagonal line"), the (row,
column) of the frame pixel at its centre (of a sprite whose centre shows the floor, as a
4-pixel diagonal line's does, its pixel nearest the centre) and whether it is the goal.
The patch-semantics probe (``bench/bench_patch_semantics.py``) ranks an encoder's patch
embeddings against those names; :func:`input_patch` maps the pixel through the encoder's
preprocessing onto its patch grid. Envs are told apart by what they offer, as ``arp
reward-map`` does:

- grid games with ``agent_placements()`` (the mazes): every object on its tile;
- platformers with ``agent_state`` (CoinRun): the goal object, through the camera window
  that follows the agent;
- envs with ``target_cup_position`` (Pick Up Cup): the target and distractor cups' centres
  through the scene's camera.

An object out of the frame, or hidden at its centre (the agent over it, the arm in front
of a cup), is left out. The envs' own state is read, never changed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import gymnasium
import numpy as np

from arp_lightning import assets

Pixel = tuple[int, int]


class ObjectPixelsError(ValueError):
    """An env whose objects :func:`object_pixels` cannot locate."""


@dataclass(frozen=True)
class ObjectPixel:
    """One object in view: its name, the frame pixel at its centre, whether it is the goal."""

    name: str
    pixel: Pixel  # (row, column) in the env's frame
    goal: bool


def object_name(colour: str, shape: str) -> str:
    """The text that names an object: ``"a red diagonal line"`` for (red, diagonal_line)."""
    return f"a {colour} {shape.replace('_', ' ')}"


def in_box(pixel: tuple[float, float], top: float, left: float, height: float,
           width: float) -> bool:
    """Whether ``pixel`` (row, column) lies in the box of that corner and size."""
    return top <= pixel[0] < top + height and left <= pixel[1] < left + width


@lru_cache(maxsize=256)
def sprite_centre(shape: str, size: int) -> Pixel:
    """The (row, column) of a ``size``-pixel sprite of ``shape`` nearest its centre among the
    pixels the shape covers (:func:`arp_lightning.assets.shape_mask`)."""
    covered = np.argwhere(assets.shape_mask(shape, size) >= 0.5)
    nearest = ((covered - (size - 1) / 2) ** 2).sum(1).argmin()
    return int(covered[nearest, 0]), int(covered[nearest, 1])


def maze_objects(game: Any) -> list[ObjectPixel]:
    """The maze's objects at the centres of their tiles' sprites, but the one the mouse
    stands on."""
    core, agent = game._core, game.agent_position
    tile, margin = int(core.tile_side[0]), int(core.margin[0])
    found = []
    for o in game.level.objects:
        if tuple(o.position) != agent:
            dy, dx = sprite_centre(o.shape, tile)
            pixel = (margin + o.position[0] * tile + dy, margin + o.position[1] * tile + dx)
            found.append(ObjectPixel(object_name(o.colour, o.shape), pixel, o.goal))
    return found


def coinrun_objects(game: Any) -> list[ObjectPixel]:
    """CoinRun's goal object at its sprite's centre in the window that follows the agent (as
    ``render_frames`` cuts it), unless outside the window or under the agent's sprite."""
    from arp_lightning_plugins.envs.coinrun.levels import ROWS
    from arp_lightning_plugins.envs.coinrun.physics import AGENT_W, TILE

    geo, state, goal = game._core.geometry, game.agent_state, game.variant.goal
    u, tile, window = geo.unit, geo.tile, geo.window
    # the window's top-left corner in level-image pixels, the agent's centre in the middle
    top = (ROWS * TILE - state.y - 2) * u - window // 2
    left = state.x * u + (AGENT_W * u) // 2 - window // 2
    (row, col), (dy, dx) = game.level.goal, sprite_centre(goal.shape, tile)
    centre = ((ROWS - 1 - row) * tile + dy - top, col * tile + dx - left)
    agent_top, agent_left = window // 2 - 2 * u, window // 2 - (AGENT_W * u) // 2 - u // 2
    if not in_box(centre, 0, 0, window, window) or in_box(centre, agent_top, agent_left,
                                                          tile, tile):
        return []
    # the first frame pixel whose nearest-neighbour source is the centre or just past it
    pixel = tuple(min(-(-c * geo.frame_size // window), geo.frame_size - 1) for c in centre)
    return [ObjectPixel(object_name(goal.colour, goal.shape), pixel, True)]


def project(scene: Any, point: np.ndarray) -> tuple[float, float]:
    """The (row, column) of the scene's frame that a world point projects to, through the
    camera's own view and projection matrices (OpenGL, column-major)."""
    view, projection = (np.asarray(m).reshape(4, 4).T for m in (scene._view, scene._projection))
    clip = projection @ view @ np.array([*point, 1.0])
    x, y = clip[:2] / clip[3]
    return (1 - y) / 2 * scene.frame_size, (x + 1) / 2 * scene.frame_size


def seen_bodies(scene: Any) -> np.ndarray:
    """int [S, S]: the body pybullet's renderer shows at each pixel of the frame (-1: none)."""
    import pybullet

    s = scene.frame_size
    seg = pybullet.getCameraImage(s, s, scene._view, scene._projection, shadow=0,
                                  renderer=pybullet.ER_TINY_RENDERER,
                                  physicsClientId=scene.client)[4]
    return np.asarray(seg, np.int64).reshape(s, s)


def pickup_cup_objects(game: Any) -> list[ObjectPixel]:
    """Pick Up Cup's target and distractor cups at their projected centres, where the frame
    shows that cup (not the arm in front of it)."""
    scene, layout = game._scene, game.layout
    cups = [(scene.target, layout.target, True)]
    if scene.distractor is not None:
        cups.append((scene.distractor, layout.distractor, False))
    seen = seen_bodies(scene)
    found = []
    for body, cup, goal in cups:
        row, col = project(scene, scene.cup_position(body))
        if in_box((row, col), 0, 0, *seen.shape) and seen[int(row), int(col)] == body:
            found.append(ObjectPixel(object_name(cup.colour, "cup"), (int(row), int(col)), goal))
    return found


KINDS: tuple[tuple[str, Callable[[Any], bool], Callable[[Any], list[ObjectPixel]]], ...] = (
    ("grid (agent_placements)", lambda game: hasattr(game, "agent_placements"), maze_objects),
    ("platformer (agent_state)", lambda game: hasattr(game, "agent_state"), coinrun_objects),
    ("tabletop (target_cup_position)", lambda game: hasattr(game, "target_cup_position"),
     pickup_cup_objects),
)


def object_pixels(env: gymnasium.Env) -> list[ObjectPixel]:
    """The goal and distractors in view of the env's current frame, with their pixels."""
    game = env.unwrapped
    for _, offers, objects in KINDS:
        if offers(game):
            return objects(game)
    kinds = ", ".join(kind for kind, _, _ in KINDS)
    raise ObjectPixelsError(f"object_pixels: cannot locate objects in a "
                            f"{type(game).__name__}; known env kinds: {kinds}")


def input_patch(pixel: Pixel, frame_size: tuple[int, int], image_size: tuple[int, int],
                grid: tuple[int, int]) -> Pixel | None:
    """The (row, column) of the patch of the encoder's input that holds frame ``pixel``, or
    None where the centre crop cuts it off: the shortest side resized to the input size,
    then centre-cropped (:meth:`arp_lightning.encoder.Encoder.preprocess`), then ``grid``
    patches."""
    (h, w), (th, tw) = frame_size, image_size
    scale = max(th / h, tw / w)
    size = (max(th, round(h * scale)), max(tw, round(w * scale)))
    top, left = (size[0] - th) // 2, (size[1] - tw) // 2
    y = (pixel[0] + 0.5) * size[0] / h - top
    x = (pixel[1] + 0.5) * size[1] / w - left
    if not in_box((y, x), 0, 0, th, tw):
        return None
    return int(y * grid[0] // th), int(x * grid[1] // tw)
