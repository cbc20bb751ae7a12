"""CoinRun and CoinRun-bluegem of the paper, natively in Gymnasium.

Importing this package registers every shipped variant (``variants/*.yaml``) as a
Gymnasium id with a batched ``vector_entry_point``; :func:`register_variant` registers a
user's own YAML file the same way.
"""

from __future__ import annotations

import os

from arp_lightning_plugins.envs.coinrun.env import CoinRunEnv, CoinRunVectorEnv
from arp_lightning_plugins.envs.coinrun.variant import (
    COINRUN_VARIANTS,
    CoinRunVariant,
    load_variant,
    shipped_variant_files,
)
from arp_lightning_plugins.envs.variants import VariantError, register_variant_file

__all__ = ["CoinRunEnv", "CoinRunVariant", "CoinRunVectorEnv", "VariantError", "load_variant",
           "register_variant"]


def register_variant(path: str | os.PathLike, env_id: str | None = None) -> str:
    """Register the variant in a YAML file under ``env_id`` (default: its ``id`` field)."""
    return register_variant_file(path, env_id, COINRUN_VARIANTS, CoinRunEnv, CoinRunVectorEnv,
                                 lambda variant: f"coinrun: {variant.instruction}")


for _path in shipped_variant_files():
    register_variant(_path)
