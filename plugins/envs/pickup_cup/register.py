"""Registering Pick Up Cup variants as Gymnasium ids (single env and process-parallel vector env).

The entry points are strings, so registering imports neither pybullet nor the scene.
"""

from __future__ import annotations

import os
from pathlib import Path

from arp_lightning.registry import register_env
from arp_lightning_plugins.envs.pickup_cup.variant import (
    PICKUP_CUP_VARIANTS,
    PickUpCupVariant,
    shipped_variant_files,
)
from arp_lightning_plugins.envs.variants import VariantError

ENTRY_POINT = "arp_lightning_plugins.envs.pickup_cup.env:PickUpCupEnv"
VECTOR_ENTRY_POINT = "arp_lightning_plugins.envs.pickup_cup.vector:PickUpCupVectorEnv"


def register_variant(path: str | os.PathLike, env_id: str | None = None) -> str:
    """Register the variant in a YAML file under ``env_id`` (default: its ``id`` field)."""
    variant = PICKUP_CUP_VARIANTS.load(Path(path))
    env_id = env_id or variant.id
    if not env_id:
        raise VariantError(f"{path}: give the variant an 'id' field (like "
                           f"'{PICKUP_CUP_VARIANTS.example_id}')")
    register_env(env_id, ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                 kwargs={"variant": str(Path(path).resolve())},
                 max_episode_steps=variant.max_episode_steps, description=describe(variant))
    return env_id


def describe(variant: PickUpCupVariant) -> str:
    """One line for ``arp plugins``: the cups, their regions (depth fractions), the levels."""
    cups = f"{'/'.join(variant.target.colours)} cup in {list(variant.target.region)}"
    if variant.distractor is not None:
        cups += (f", {'/'.join(variant.distractor.colours)} distractor in "
                 f"{list(variant.distractor.region)}")
    end = variant.start_level + variant.num_levels if variant.num_levels else "inf"
    return f"pickup_cup (pybullet Panda): {cups}; levels [{variant.start_level}, {end})"


def register_shipped_variants() -> list[str]:
    return [register_variant(path) for path in shipped_variant_files()]
