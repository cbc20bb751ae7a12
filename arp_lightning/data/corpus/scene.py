"""What a corpus scene knows about itself, in either visual domain: the facts captions use.

A scene is drawn from a layout (a top-down maze or a side-view platformer level, each with a
generator of the corpus's own) and an agent position. Its facts are what a caption may say
truthfully: which objects there are, how many agent steps each is away along free tiles,
in which direction, and where the objects are relative to each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arp_lightning import assets

LINE_SHAPES = ("diagonal_line", "straight_line")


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
    # Where the agent is drawn, (row, column) of the frame; None where it is always in the
    # middle (the platformer's camera follows the runner). The pretraining's locating loss.
    agent_pixel: tuple[int, int] | None = None
