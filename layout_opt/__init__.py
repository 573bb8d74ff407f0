"""layout_opt: the outer search over lab layouts, and the command line."""

__version__ = "0.1.0"  # the package version (pyproject.toml reads it from here)
