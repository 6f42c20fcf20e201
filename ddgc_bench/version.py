"""The package version (one place; ``ddgc_bench.__version__`` re-exports it)."""

__version__ = "0.1.0"
