"""Registering maze variants as Gymnasium ids (single env and batched vector env)."""

from __future__ import annotations

import os
from pathlib import Path

from arp_lightning.registry import register_env
from plugins.envs.maze.variant import VariantError, load_variant, shipped_variant_files

ENTRY_POINT = "plugins.envs.maze.env:MazeEnv"
VECTOR_ENTRY_POINT = "plugins.envs.maze.env:MazeVectorEnv"


def register_variant(path: str | os.PathLike, env_id: str | None = None) -> str:
    """Register the variant in a YAML file under ``env_id`` (default: its ``id`` field)."""
    variant = load_variant(Path(path))
    env_id = env_id or variant.id
    if not env_id:
        raise VariantError(f"{path}: give the variant an 'id' field (like 'arp/MyMaze-v0')")
    register_env(
        env_id,
        ENTRY_POINT,
        vector_entry_point=VECTOR_ENTRY_POINT,
        kwargs={"variant": str(Path(path).resolve())},
        max_episode_steps=variant.max_episode_steps,
        description=describe(variant),
    )
    return env_id


def describe(variant) -> str:
    """One line for ``arp plugins``: the objects, their places, the level range."""
    things = "; ".join(f"{o.colour} {o.shape}{' (goal)' if o.goal else ''} {o.place}"
                       for o in variant.objects)
    end = variant.start_level + variant.num_levels if variant.num_levels else "inf"
    return f"maze: {things}; levels [{variant.start_level}, {end})"


def register_shipped_variants() -> list[str]:
    return [register_variant(path) for path in shipped_variant_files()]
