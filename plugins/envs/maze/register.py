"""Registering maze variants as Gymnasium ids (single env and batched vector env)."""

from __future__ import annotations

import os

from arp_lightning_plugins.envs.maze.env import MazeEnv, MazeVectorEnv
from arp_lightning_plugins.envs.maze.variant import MAZE_VARIANTS, shipped_variant_files
from arp_lightning_plugins.envs.variants import register_variant_file


def register_variant(path: str | os.PathLike, env_id: str | None = None) -> str:
    """Register the variant in a YAML file under ``env_id`` (default: its ``id`` field)."""
    return register_variant_file(path, env_id, MAZE_VARIANTS, MazeEnv, MazeVectorEnv, describe)


def describe(variant) -> str:
    """One line for ``arp plugins``: the objects, their places, the level range."""
    things = "; ".join(f"{o.colour} {o.shape}{' (goal)' if o.goal else ''} {o.place}"
                       for o in variant.objects)
    end = variant.start_level + variant.num_levels if variant.num_levels else "inf"
    return f"maze: {things}; levels [{variant.start_level}, {end})"


def register_shipped_variants() -> list[str]:
    return [register_variant(path) for path in shipped_variant_files()]
