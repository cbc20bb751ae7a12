"""What a corpus scene knows about itself, in either visual domain: the facts captions use.

A scene is drawn from a layout (a top-down maze or a side-view platformer level, each with a
generator of the corpus's own) and an agent position. Its facts are what a caption may say
truthfully: which objects there are, how many agent steps each is away along free tiles,
in which direction, and where the objects are relative to each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from arp_lightning import assets

LINE_SHAPES = ("diagonal_line", "straight_line")
IGNORE = 255  # a pixel of :class:`Regions` that shows nothing a patch should be named after
THING_COVER = 0.5  # a thing names every patch it covers this much of (and its centre's)


def noun(shape: str) -> str:
    return shape.replace("_", " ")


def object_shapes() -> list[str]:
    """Every whole shape of the asset module but the agents (parts like ``saw_hub`` are out)."""
    names = set(assets.SHAPES)
    parts = {s for s in names if any(s.startswith(f"{other}_") for other in names)}
    agents_and_scenery = {"mouse", "runner", "enemy", "saw", "square"}
    return sorted(names - parts - agents_and_scenery)


def object_colours() -> list[str]:
    return sorted(assets.COLOURS)


@dataclass(frozen=True)
class SceneObject:
    shape: str
    colour: str
    cell: tuple[int, int]  # (row, column) of the layout's grid, row 0 on top

    @property
    def name(self) -> str:
        return f"{self.colour} {noun(self.shape)}"


def sample_objects(rng: np.random.Generator, count: int) -> list[tuple[str, str]]:
    """``count`` distinct (shape, colour) kinds; half the time two share a colour or a shape,
    so that neither the colour nor the shape alone tells the named object apart."""
    shapes, colours = object_shapes(), object_colours()
    kinds: list[tuple[str, str]] = []
    while len(kinds) < count:
        if kinds and rng.random() < 0.5:
            base = kinds[int(rng.integers(len(kinds)))]
            kind = ((base[0], str(rng.choice(colours))) if rng.random() < 0.5
                    else (str(rng.choice(shapes)), base[1]))
        else:
            kind = (str(rng.choice(shapes)), str(rng.choice(colours)))
        if kind not in kinds:
            kinds.append(kind)
    return kinds


def references(objects: tuple[SceneObject, ...], obj: SceneObject) -> list[str]:
    """The ways to name ``obj`` unambiguously in this scene: its full name always; its shape
    alone when no other object has that shape; "line" when it is the only line."""
    refs = [obj.name]
    others = [o for o in objects if o is not obj]
    if all(o.shape != obj.shape for o in others):
        refs.append(noun(obj.shape))
    if obj.shape in LINE_SHAPES and all(o.shape not in LINE_SHAPES for o in others):
        refs.append("line")
        refs.append(f"{obj.colour} line")
    return refs


def direction(frm: tuple[int, int], to: tuple[int, int]) -> str:
    """Where ``to`` lies seen from ``frm``, along the larger of the two offsets."""
    dr, dc = to[0] - frm[0], to[1] - frm[1]
    if abs(dr) > abs(dc):
        return "above" if dr < 0 else "below"
    return "to the left of" if dc < 0 else "to the right of"


@dataclass(frozen=True)
class Facts:
    """What captions may say of one scene."""

    domain: str  # "top-down" or "side-view"
    agent: str  # the agent's noun ("mouse", "runner")
    objects: tuple[SceneObject, ...]
    steps: tuple[int, ...]  # agent steps to each object (-1: it cannot get there)
    directions: tuple[str, ...]  # each object seen from the agent
    visible: tuple[bool, ...]  # each object inside the frame
    hazards: tuple[str, ...]  # nouns of hazards in view ("saw", "enemy")
    focus: int  # the object a scene group's captions are mostly about
    # Where the agent is drawn, (row, column) of the frame; None where it is out of the frame.
    # The pretraining's locating loss.
    agent_pixel: tuple[int, int] | None = None
    # What each pixel shows: the pretraining's dense grounding loss.
    regions: Regions | None = field(default=None, compare=False, repr=False)


def object_text(obj: SceneObject) -> str:
    """What a patch showing ``obj`` is named: "a <colour> <shape>"."""
    return f"a {obj.name}"


@dataclass(frozen=True, eq=False)
class Regions:
    """What each pixel of a drawn scene shows, for dense grounding.

    ``ids`` uint8 [H, W] indexes ``names`` (the text a patch showing it is named by, e.g.
    "a red cup", "a mouse", "a wall"), :data:`IGNORE` where nothing should be learnt;
    ``things[i]`` says whether ``names[i]`` is an object or an agent (it wins a patch it is in)
    rather than stuff such as walls and floor (a patch's majority).
    """

    ids: np.ndarray
    names: tuple[str, ...]
    things: tuple[bool, ...]

    def patch_labels(self, grid: int) -> list[int]:
        """Per patch of a ``grid`` x ``grid`` split, row-major, the index in ``names`` of what
        it shows (-1: nothing): the largest thing among those whose centre lies in the patch
        or that cover :data:`THING_COVER` of it; else the most common stuff."""
        h, w = self.ids.shape
        if h % grid or w % grid:
            raise ValueError(f"a {h}x{w} frame does not split into {grid}x{grid} patches")
        ph, pw = h // grid, w // grid
        blocks = self.ids.reshape(grid, ph, grid, pw).transpose(0, 2, 1, 3).reshape(grid**2, -1)
        counts = np.stack([(blocks == i).sum(1) for i in range(len(self.names))], 1)
        things = np.array(self.things, bool)
        claims = np.where(things[None], counts >= THING_COVER * ph * pw, False)
        for i in np.flatnonzero(things):
            rows, cols = np.nonzero(self.ids == i)
            if len(rows):
                claims[int(rows.mean()) // ph * grid + int(cols.mean()) // pw, i] = True
        labels = []
        for patch in range(grid**2):
            if claims[patch].any():
                labels.append(int(np.argmax(np.where(claims[patch], counts[patch] + 1, 0))))
            else:
                stuff = np.where(things, -1, counts[patch])
                labels.append(int(np.argmax(stuff)) if stuff.max() > 0 else -1)
        return labels


class RegionPainter:
    """Builds a :class:`Regions`: name a text once, paint pixels with it."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.ids = np.full(shape, IGNORE, np.uint8)
        self.names: list[str] = []
        self.things: list[bool] = []

    def id(self, name: str, thing: bool) -> int:
        if name not in self.names:
            self.names.append(name)
            self.things.append(thing)
        return self.names.index(name)

    def paint(self, mask: np.ndarray, name: str, thing: bool, top: int = 0, left: int = 0) -> None:
        """Pixels where ``mask`` (bool [h, w], placed at ``top``, ``left``) holds show ``name``;
        clipped to the canvas."""
        h, w = mask.shape
        y0, x0 = max(top, 0), max(left, 0)
        y1, x1 = min(top + h, self.ids.shape[0]), min(left + w, self.ids.shape[1])
        if y0 < y1 and x0 < x1:
            part = mask[y0 - top : y1 - top, x0 - left : x1 - left]
            self.ids[y0:y1, x0:x1][part] = self.id(name, thing)

    def regions(self, ids: np.ndarray | None = None) -> Regions:
        """The painted regions (``ids``: a cropped or resized copy of the canvas instead)."""
        return Regions(self.ids if ids is None else ids, tuple(self.names), tuple(self.things))
