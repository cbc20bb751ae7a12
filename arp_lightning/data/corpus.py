"""A synthetic captioned corpus for pretraining the mini-CLIP (stands in for web pretraining).

Random top-down scenes drawn with the games' shared asset module (``plugins/envs/assets.py``):
a random grid of floor and wall tiles in a random theme, a few objects of every shape and
colour the module knows (including ones no task trains with, such as a blue gem or red
lines), usually the mouse. Each scene gets a caption from a small template grammar naming
the objects, their colours and coarse relations ("the mouse is next to the yellow cheese",
"the red key is in the top left corner"). Scenes never come from a task's levels or
demonstrations: layouts are random fields of walls, not mazes of any variant.

Scene ``i`` of a corpus with seed ``s`` depends only on ``(s, i)``, so the corpus needs no
storage, any split is reproducible, and held-out scenes use a different seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plugins.envs import assets

FRAME_SIZE = 64
GRID_SIZES = (5, 7, 9, 11, 13)
AGENT = "mouse"


def object_shapes() -> list[str]:
    """Every whole shape of the asset module but the agent (parts like ``saw_hub`` are out)."""
    names = set(assets.SHAPES)
    parts = {s for s in names if any(s.startswith(f"{other}_") for other in names)}
    return sorted(names - parts - {AGENT})


def object_colours() -> list[str]:
    return sorted(assets.COLOURS)


def noun(shape: str) -> str:
    return shape.replace("_", " ")


@dataclass(frozen=True)
class SceneObject:
    shape: str
    colour: str
    cell: tuple[int, int]

    @property
    def name(self) -> str:
        return f"{self.colour} {noun(self.shape)}"


@dataclass(frozen=True)
class Scene:
    size: int
    walls: np.ndarray  # bool [size, size]
    objects: tuple[SceneObject, ...]
    mouse: tuple[int, int] | None
    theme: assets.Theme


def sample_scene(rng: np.random.Generator) -> Scene:
    """A random grid, theme, 1-3 distinct objects and (most of the time) the mouse."""
    size = int(rng.choice(GRID_SIZES))
    walls = rng.random((size, size)) < rng.uniform(0.0, 0.5)
    shapes, colours = object_shapes(), object_colours()
    count = int(rng.integers(1, 4))
    kinds: set[tuple[str, str]] = set()
    while len(kinds) < count:
        kinds.add((str(rng.choice(shapes)), str(rng.choice(colours))))
    has_mouse = rng.random() < 0.8
    cells = rng.choice(size * size, size=count + has_mouse, replace=False)
    cells = [(int(c) // size, int(c) % size) for c in cells]
    for r, c in cells:
        walls[r, c] = False
    objects = tuple(SceneObject(s, col, cell) for (s, col), cell in zip(sorted(kinds), cells,
                                                                         strict=False))
    return Scene(size, walls, objects, cells[-1] if has_mouse else None,
                 assets.sample_theme(rng))


def draw_scene(scene: Scene, frame_size: int = FRAME_SIZE) -> np.ndarray:
    """The scene as a uint8 [frame_size, frame_size, 3] frame, tiles centred in the margin."""
    tile = frame_size // scene.size
    margin = (frame_size - tile * scene.size) // 2
    frame = np.empty((frame_size, frame_size, 3), np.uint8)
    frame[:] = scene.theme.background
    wall, floor = scene.theme.tile("wall", tile), scene.theme.tile("floor", tile)
    for r in range(scene.size):
        for c in range(scene.size):
            y, x = margin + r * tile, margin + c * tile
            frame[y : y + tile, x : x + tile] = wall if scene.walls[r, c] else floor
    sprites = [(assets.sprite(o.shape, o.colour, tile), o.cell) for o in scene.objects]
    if scene.mouse is not None:
        sprites.append((assets.layered_sprite(assets.MOUSE_LAYERS, tile), scene.mouse))
    for sprite, (r, c) in sprites:
        assets.paste(frame, sprite, margin + r * tile, margin + c * tile)
    return frame


# --- the caption grammar ---------------------------------------------------------------

INVENTORY = ("a maze with {things}", "{things} in a maze", "a view of {things}")
NEXT_TO = ("the mouse is next to the {o}", "the mouse is about to collect the {o}",
           "the {o} is right beside the mouse")
FAR_FROM = ("the mouse is far from the {o}", "the {o} is far away from the mouse")
DIRECTION = ("the {o} is {d} the mouse", "the mouse is {inverse} the {o}")
INVERSE = {"above": "below", "below": "above", "to the left of": "to the right of",
           "to the right of": "to the left of"}
POSITION = ("the {o} is in the {region}", "there is a {o} in the {region}")


def a(name: str) -> str:
    return ("an " if name[0] in "aeiou" else "a ") + name


def listing(names: list[str]) -> str:
    items = [a(n) for n in names]
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def region(cell: tuple[int, int], size: int) -> str:
    """Coarse position: a corner, a side or the middle of the grid (thirds of each axis)."""
    third = lambda v: 0 if v < size / 3 else (2 if v >= 2 * size / 3 else 1)  # noqa: E731
    row, col = third(cell[0] + 0.5), third(cell[1] + 0.5)
    vertical, horizontal = ("top", "", "bottom")[row], ("left", "", "right")[col]
    if vertical and horizontal:
        return f"{vertical} {horizontal} corner"
    return vertical or horizontal or "middle"


def relation_to_mouse(obj: SceneObject, mouse: tuple[int, int], size: int) -> tuple[str, str]:
    """("next", ""), ("far", "") or ("direction", "above" | "below" | "to the left of" | ...)."""
    dr, dc = obj.cell[0] - mouse[0], obj.cell[1] - mouse[1]
    if abs(dr) + abs(dc) == 1:
        return "next", ""
    if abs(dr) + abs(dc) >= size:
        return "far", ""
    if abs(dr) >= abs(dc):
        return "direction", "above" if dr < 0 else "below"
    return "direction", "to the left of" if dc < 0 else "to the right of"


def caption(scene: Scene, rng: np.random.Generator) -> str:
    """Two clauses from the grammar: what is there, and a relation or position of one object."""
    in_reading_order = sorted(scene.objects, key=lambda o: o.cell)  # what the image shows
    things = listing([o.name for o in in_reading_order])
    if scene.mouse is not None:
        things += " and a mouse"
    clauses = [str(rng.choice(INVENTORY)).format(things=things)]
    obj = scene.objects[int(rng.integers(len(scene.objects)))]
    if scene.mouse is not None and rng.random() < 0.7:
        kind, direction = relation_to_mouse(obj, scene.mouse, scene.size)
        template = str(rng.choice({"next": NEXT_TO, "far": FAR_FROM, "direction": DIRECTION}[kind]))
        clauses.append(template.format(o=obj.name, d=direction, inverse=INVERSE.get(direction)))
    else:
        clauses.append(str(rng.choice(POSITION)).format(o=obj.name,
                                                        region=region(obj.cell, scene.size)))
    return ". ".join(clauses)


def captioned_scene(seed: int, index: int, frame_size: int = FRAME_SIZE) -> tuple[np.ndarray, str]:
    """Scene ``index`` of the corpus with ``seed``: a uint8 frame and its caption."""
    rng = np.random.default_rng([seed, index])
    scene = sample_scene(rng)
    return draw_scene(scene, frame_size), caption(scene, rng)
