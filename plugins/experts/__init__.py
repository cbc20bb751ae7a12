"""Built-in experts plugins."""

from plugins.experts import coinrun, maze  # noqa: F401
