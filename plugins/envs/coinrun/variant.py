"""CoinRun variants as data: the goal object's look and placement, the instruction, the levels.

A variant is a small mapping, usually a YAML file (the shipped ones are in ``variants/``),
in the format of the maze variants::

    id: arp/CoinRun-test-v0           # the Gymnasium id it registers as (optional)
    instruction: The goal is to collect the coin.
    goal: {shape: coin, colour: yellow, place: random}
    start_level: 100000               # levels [start_level, start_level + num_levels)
    num_levels: 0                     # 0: unbounded, as in Procgen
    max_episode_steps: 500

``shape`` and ``colour`` are names of ``plugins/envs/assets.py``; ``place`` is
``far-right`` (the last column before the end wall) or ``random`` (a reachable spot along
the level). Every error names the file and field.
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
from plugins.envs.coinrun.levels import PLACEMENTS
from plugins.envs.maze.variant import VariantError, _check_choice, _no_unknown_keys

VARIANT_KEYS = {"id", "instruction", "goal", "start_level", "num_levels", "max_episode_steps"}
GOAL_KEYS = {"shape", "colour", "place"}


@dataclass(frozen=True)
class GoalSpec:
    shape: str
    colour: str
    place: str


@dataclass(frozen=True)
class CoinRunVariant:
    """A validated CoinRun variant."""

    instruction: str
    goal: GoalSpec
    start_level: int = 0
    num_levels: int = 500
    max_episode_steps: int = 500
    id: str | None = None


def shipped_variant_files() -> list[Path]:
    """The YAML variants that ship in this package."""
    folder = resources.files("plugins.envs.coinrun") / "variants"
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_variant(source: str | os.PathLike | Mapping[str, Any] | CoinRunVariant) -> CoinRunVariant:
    """A :class:`CoinRunVariant` from a YAML path, a shipped variant's file stem, or a mapping."""
    if isinstance(source, CoinRunVariant):
        return source
    if isinstance(source, Mapping):
        return parse_variant(source, "variant")
    path = Path(source)
    if not path.suffix:
        shipped = {p.stem: p for p in shipped_variant_files()}
        if str(source) not in shipped:
            raise VariantError(
                f"unknown coinrun variant '{source}'; shipped variants: {', '.join(shipped)} "
                "(or give a path to a .yaml file)"
            )
        path = shipped[str(source)]
    if not path.is_file():
        raise VariantError(f"{path}: coinrun variant file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise VariantError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
    return parse_variant(data, str(path))


def parse_variant(data: Any, where: str) -> CoinRunVariant:
    if not isinstance(data, Mapping):
        raise VariantError(
            f"{where}: a coinrun variant must be a mapping, got {type(data).__name__}"
        )
    _no_unknown_keys(data, VARIANT_KEYS, where)
    for key in ("instruction", "goal"):
        if key not in data:
            raise VariantError(f"{where}: missing field '{key}'")
    if not isinstance(data["instruction"], str) or not data["instruction"].strip():
        raise VariantError(f"{where}: instruction must be a non-empty string")
    goal = data["goal"]
    if not isinstance(goal, Mapping):
        raise VariantError(f"{where}: goal must be a mapping with shape, colour, place")
    _no_unknown_keys(goal, GOAL_KEYS, f"{where}: goal")
    for key in GOAL_KEYS:
        if key not in goal:
            raise VariantError(f"{where}: goal: missing field '{key}'")
    _check_choice(goal["shape"], sorted(assets.SHAPES), f"{where}: goal.shape", "shape")
    _check_choice(goal["colour"], list(assets.COLOURS), f"{where}: goal.colour", "colour")
    _check_choice(goal["place"], PLACEMENTS, f"{where}: goal.place")
    ints = {k: data.get(k, d) for k, d in
            (("start_level", 0), ("num_levels", 500), ("max_episode_steps", 500))}
    for key, value in ints.items():
        if not isinstance(value, int) or value < (1 if key == "max_episode_steps" else 0):
            raise VariantError(f"{where}: {key} must be a non-negative integer, got {value!r}")
    if "id" in data and not isinstance(data["id"], str):
        raise VariantError(f"{where}: id must be a string like 'arp/MyCoinRun-v0'")
    return CoinRunVariant(
        instruction=data["instruction"].strip(),
        goal=GoalSpec(goal["shape"], goal["colour"], goal["place"]),
        id=data.get("id"),
        **ints,
    )
