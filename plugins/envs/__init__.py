"""Built-in envs plugins."""

from arp_lightning_plugins.envs import coinrun, maze, pickup_cup  # noqa: F401
