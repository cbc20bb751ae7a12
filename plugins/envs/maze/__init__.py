"""The maze game (Maze I, II, III of the paper and user-defined variants), natively in Gymnasium.

Importing this package registers every shipped variant (``variants/*.yaml``) as a
Gymnasium id with a batched ``vector_entry_point``; :func:`register_variant` registers a
user's own YAML file the same way.
"""

from arp_lightning_plugins.envs.maze.env import MazeEnv, MazeVectorEnv
from arp_lightning_plugins.envs.maze.register import register_shipped_variants, register_variant
from arp_lightning_plugins.envs.maze.variant import Variant, VariantError, load_variant

__all__ = ["MazeEnv", "MazeVectorEnv", "Variant", "VariantError", "load_variant",
           "register_variant"]

register_shipped_variants()
