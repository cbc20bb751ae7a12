"""CoinRun and CoinRun-bluegem of the paper, natively in Gymnasium.

Importing this package registers every shipped variant (``variants/*.yaml``) as a
Gymnasium id with a batched ``vector_entry_point``; :func:`register_variant` registers a
user's own YAML file the same way.
"""

from __future__ import annotations

import os
from pathlib import Path

from arp_lightning.registry import register_env
from plugins.envs.coinrun.env import CoinRunEnv, CoinRunVectorEnv
from plugins.envs.coinrun.variant import CoinRunVariant, load_variant, shipped_variant_files
from plugins.envs.maze.variant import VariantError

__all__ = ["CoinRunEnv", "CoinRunVariant", "CoinRunVectorEnv", "load_variant",
           "register_variant"]

ENTRY_POINT = "plugins.envs.coinrun.env:CoinRunEnv"
VECTOR_ENTRY_POINT = "plugins.envs.coinrun.env:CoinRunVectorEnv"


def register_variant(path: str | os.PathLike, env_id: str | None = None) -> str:
    """Register the variant in a YAML file under ``env_id`` (default: its ``id`` field)."""
    variant = load_variant(Path(path))
    env_id = env_id or variant.id
    if not env_id:
        raise VariantError(f"{path}: give the variant an 'id' field (like 'arp/MyCoinRun-v0')")
    register_env(
        env_id,
        ENTRY_POINT,
        vector_entry_point=VECTOR_ENTRY_POINT,
        kwargs={"variant": str(path)},
        max_episode_steps=variant.max_episode_steps,
        description=f"coinrun: {variant.instruction}",
    )
    return env_id


for _path in shipped_variant_files():
    register_variant(_path)
