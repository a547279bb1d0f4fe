"""The built-in sgnav plugins. Each module registers through the ``sgnav`` entry-point group (pyproject.toml)."""
