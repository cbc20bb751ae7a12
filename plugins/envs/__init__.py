"""Built-in envs plugins."""

from plugins.envs import coinrun, maze, pickup_cup  # noqa: F401
