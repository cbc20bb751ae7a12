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

``place`` is a corner (``top-left``, ``top-right``, ``bottom-left``, ``bottom-right``) or
``random`` (uniform over free cells). Every error names the file and field.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from plugins.envs import assets

CORNERS = ("top-left", "top-right", "bottom-left", "bottom-right")
PLACEMENTS = (*CORNERS, "random")
MIN_MAZE_SIZE, MAX_MAZE_SIZE = 3, 25
VARIANT_KEYS = {
    "id", "instruction", "objects", "start", "maze_size", "start_level", "num_levels",
    "max_episode_steps",
}
OBJECT_KEYS = {"shape", "colour", "place", "goal"}


class VariantError(ValueError):
    """A variant file or mapping that does not describe a valid maze."""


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

    @property
    def goal_index(self) -> int:
        return next(i for i, o in enumerate(self.objects) if o.goal)


def shipped_variant_files() -> list[Path]:
    """The YAML variants that ship in this package."""
    folder = resources.files("plugins.envs.maze.variants")
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_variant(source: str | os.PathLike | Mapping[str, Any] | Variant) -> Variant:
    """A :class:`Variant` from a YAML path, a shipped variant's file stem, or a mapping."""
    if isinstance(source, Variant):
        return source
    if isinstance(source, Mapping):
        return parse_variant(source, "variant")
    path = Path(source)
    if not path.suffix:
        shipped = {p.stem: p for p in shipped_variant_files()}
        if str(source) not in shipped:
            raise VariantError(
                f"unknown maze variant '{source}'; shipped variants: {', '.join(shipped)} "
                "(or give a path to a .yaml file)"
            )
        path = shipped[str(source)]
    if not path.is_file():
        raise VariantError(f"{path}: maze variant file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise VariantError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
    return parse_variant(data, str(path))


def parse_variant(data: Any, where: str) -> Variant:
    if not isinstance(data, Mapping):
        raise VariantError(f"{where}: a maze variant must be a mapping, got {type(data).__name__}")
    _no_unknown_keys(data, VARIANT_KEYS, where)
    for key in ("instruction", "objects"):
        if key not in data:
            raise VariantError(f"{where}: missing field '{key}'")
    if not isinstance(data["instruction"], str) or not data["instruction"].strip():
        raise VariantError(f"{where}: instruction must be a non-empty string")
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
    _check_choice(start, PLACEMENTS, f"{where}: start")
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
    ints = {k: data.get(k, d) for k, d in
            (("start_level", 0), ("num_levels", 500), ("max_episode_steps", 500))}
    for key, value in ints.items():
        if not isinstance(value, int) or value < (1 if key == "max_episode_steps" else 0):
            raise VariantError(f"{where}: {key} must be a non-negative integer, got {value!r}")
    if "id" in data and not isinstance(data["id"], str):
        raise VariantError(f"{where}: id must be a string like 'arp/MyMaze-v0'")
    return Variant(
        instruction=data["instruction"].strip(),
        objects=objects,
        start=start,
        maze_size=(maze_size[0], maze_size[1]),
        id=data.get("id"),
        **ints,
    )


def _parse_object(data: Any, where: str) -> ObjectSpec:
    if not isinstance(data, Mapping):
        raise VariantError(f"{where}: an object must be a mapping with shape, colour, place")
    _no_unknown_keys(data, OBJECT_KEYS, where)
    for key in ("shape", "colour"):
        if key not in data:
            raise VariantError(f"{where}: missing field '{key}'")
    _check_choice(data["shape"], sorted(assets.SHAPES), f"{where}.shape", "shape")
    _check_choice(data["colour"], list(assets.COLOURS), f"{where}.colour", "colour")
    place = data.get("place", "random")
    _check_choice(place, PLACEMENTS, f"{where}.place")
    goal = data.get("goal", False)
    if not isinstance(goal, bool):
        raise VariantError(f"{where}.goal must be true or false, got {goal!r}")
    return ObjectSpec(data["shape"], data["colour"], place, goal)


def _check_choice(value: Any, choices, where: str, what: str = "value") -> None:
    if value not in choices:
        raise VariantError(
            f"{where}: unknown {what} {value!r}; expected one of {', '.join(choices)}"
        )


def _no_unknown_keys(data: Mapping, allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise VariantError(
            f"{where}: unknown field '{unknown[0]}'; allowed fields: {', '.join(sorted(allowed))}"
        )
