"""Built-in experts plugins."""
