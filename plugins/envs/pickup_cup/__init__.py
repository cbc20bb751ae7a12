"""Pick Up Cup of the paper (RLBench, section 4.2 and appendix D), in pybullet.

Importing this package registers every shipped variant (``variants/*.yaml``) as a
Gymnasium id with a process-parallel ``vector_entry_point``, without importing pybullet
(the env modules load on ``gymnasium.make``); :func:`register_variant` registers a user's
own YAML file the same way.
"""

from arp_lightning_plugins.envs.pickup_cup.register import (
    register_shipped_variants,
    register_variant,
)
from arp_lightning_plugins.envs.pickup_cup.variant import PickUpCupVariant, load_variant
from arp_lightning_plugins.envs.variants import VariantError

__all__ = ["PickUpCupVariant", "VariantError", "load_variant", "register_variant"]

register_shipped_variants()
