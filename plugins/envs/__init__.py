"""Built-in envs plugins."""

from plugins.envs import coinrun, maze  # noqa: F401
