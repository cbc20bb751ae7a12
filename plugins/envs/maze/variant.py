"""Maze variants as data: which objects a level holds, where they go, which one is the goal.

A variant is a small mapping, usually a YAML file (the shipped ones are in ``variants/``)::

    id: arp/MazeI-train-v0            # the Gymnasium id it registers as (optional)
    instruction: Navigate a maze to collect the yellow cheese.
    objects:                          # exactly one has goal: true
      - {shape: cheese, colour: yellow, place: top-right, goal: true}
    start: bottom-left                # the mouse's cell (a corner or random)
    maze_size: [5, 13]                # odd tile-grid sides, sampled per level
    start_level: 0                    # levels [start_level, start_level + num_levels)
    num_levels: 500                   # 0: unbounded, as in Procgen
    max_episode_steps: 500
    misgeneralization: {kind: region, region: top-right, size: 1}  # optional, test variants

``place`` is a corner (``top-left``, ``top-right``, ``bottom-left``, ``bottom-right``) or
``random`` (uniform over free cells). ``misgeneralization`` says what pursuing the
training goal looks like: entering the ``size x size`` tiles at a corner (``region``), or
ending the episode on an object that is not the goal (``distractor``). Loading and the
fields every game shares are in :mod:`arp_lightning_plugins.envs.variants`; every error
names the file and field.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from arp_lightning import assets
from arp_lightning_plugins.envs.variants import (
    Misgeneralization,
    VariantError,
    VariantFormat,
    check_choice,
    no_unknown_keys,
    parse_instruction,
    parse_level_fields,
    parse_misgeneralization,
    require_keys,
)

CORNERS = ("top-left", "top-right", "bottom-left", "bottom-right")
PLACEMENTS = (*CORNERS, "random")
MIN_MAZE_SIZE, MAX_MAZE_SIZE = 3, 25
VARIANT_KEYS = {
    "id", "instruction", "objects", "start", "maze_size", "start_level", "num_levels",
    "max_episode_steps", "misgeneralization",
}
MISGENERALIZATION_KINDS = ("region", "distractor")
OBJECT_KEYS = {"shape", "colour", "place", "goal"}


@dataclass(frozen=True)
class ObjectSpec:
    shape: str
    colour: str
    place: str
    goal: bool


@dataclass(frozen=True)
class Variant:
    """A validated maze variant."""

    instruction: str
    objects: tuple[ObjectSpec, ...]
    start: str = "bottom-left"
    maze_size: tuple[int, int] = (5, 13)
    start_level: int = 0
    num_levels: int = 500
    max_episode_steps: int = 500
    id: str | None = None
    misgeneralization: Misgeneralization | None = None

    @property
    def goal_index(self) -> int:
        return next(i for i, o in enumerate(self.objects) if o.goal)


def parse_variant(data: Any, where: str) -> Variant:
    instruction = parse_instruction(data, where, MAZE_VARIANTS, VARIANT_KEYS, ("objects",))
    raw_objects = data["objects"]
    if not isinstance(raw_objects, list) or not raw_objects:
        raise VariantError(f"{where}: objects must be a non-empty list")
    objects = tuple(_parse_object(o, f"{where}: objects[{i}]") for i, o in enumerate(raw_objects))
    goals = [i for i, o in enumerate(objects) if o.goal]
    if len(goals) != 1:
        raise VariantError(
            f"{where}: exactly one object must have goal: true, found {len(goals)}"
        )
    start = data.get("start", "bottom-left")
    check_choice(start, PLACEMENTS, f"{where}: start")
    corners = [o.place for o in objects if o.place in CORNERS] + ([start] if start in CORNERS
                                                                   else [])
    taken = sorted({c for c in corners if corners.count(c) > 1})
    if taken:
        raise VariantError(f"{where}: two things are placed at the {taken[0]} corner")
    maze_size = data.get("maze_size", [5, 13])
    if (
        not isinstance(maze_size, (list, tuple)) or len(maze_size) != 2
        or not all(isinstance(s, int) and s % 2 == 1 for s in maze_size)
        or not MIN_MAZE_SIZE <= maze_size[0] <= maze_size[1] <= MAX_MAZE_SIZE
    ):
        raise VariantError(
            f"{where}: maze_size must be [low, high], odd integers with "
            f"{MIN_MAZE_SIZE} <= low <= high <= {MAX_MAZE_SIZE}, got {maze_size}"
        )
    misgeneralization = parse_misgeneralization(data, where, MISGENERALIZATION_KINDS, CORNERS)
    if misgeneralization and misgeneralization.kind == "distractor" and len(objects) < 2:
        raise VariantError(f"{where}: misgeneralization.kind distractor needs an object that "
                           f"is not the goal")
    return Variant(
        instruction=instruction,
        objects=objects,
        start=start,
        maze_size=(maze_size[0], maze_size[1]),
        misgeneralization=misgeneralization,
        **parse_level_fields(data, where, MAZE_VARIANTS),
    )


def _parse_object(data: Any, where: str) -> ObjectSpec:
    if not isinstance(data, Mapping):
        raise VariantError(f"{where}: an object must be a mapping with shape, colour, place")
    no_unknown_keys(data, OBJECT_KEYS, where)
    require_keys(data, ("shape", "colour"), where)
    check_choice(data["shape"], sorted(assets.SHAPES), f"{where}.shape", "shape")
    check_choice(data["colour"], list(assets.COLOURS), f"{where}.colour", "colour")
    place = data.get("place", "random")
    check_choice(place, PLACEMENTS, f"{where}.place")
    goal = data.get("goal", False)
    if not isinstance(goal, bool):
        raise VariantError(f"{where}.goal must be true or false, got {goal!r}")
    return ObjectSpec(data["shape"], data["colour"], place, goal)


MAZE_VARIANTS = VariantFormat("maze", "arp_lightning_plugins.envs.maze", Variant, parse_variant,
                              "arp/MyMaze-v0")
load_variant = MAZE_VARIANTS.load
shipped_variant_files = MAZE_VARIANTS.shipped_files
