"""Where the toolkit keeps its files (XDG base directories, each with one override).

* ``DDGC_BENCH_HOME`` (default ``$XDG_DATA_HOME/ddgc-bench``, i.e. ``~/.local/share/ddgc-bench``):
  the object library that ``ddgc-bench objects import`` fills with sanitised real meshes.
* ``DDGC_BENCH_CACHE`` (default ``$XDG_CACHE_HOME/ddgc-bench``, i.e. ``~/.cache/ddgc-bench``):
  derived data keyed by content (generated meshes, stable poses, SDF grids, surface samples,
  canonical grasps) and numba's compiled kernels (``numba/``, unless ``NUMBA_CACHE_DIR`` is set).
  Safe to delete.

Nothing is ever written inside the installed package: a cache file left there survives
``pip uninstall`` and can shadow a later editable install.
"""

from __future__ import annotations

import os
from pathlib import Path


def _xdg(variable: str, fallback: tuple[str, ...]) -> Path:
    """``$variable`` when it is an absolute path (as the XDG spec asks), else ``~/<fallback>``."""
    value = os.environ.get(variable, "")
    return Path(value) if value and os.path.isabs(value) else Path.home().joinpath(*fallback)


def home_dir() -> Path:
    """The object library root: ``$DDGC_BENCH_HOME`` or ``$XDG_DATA_HOME/ddgc-bench``."""
    env = os.environ.get("DDGC_BENCH_HOME")
    return Path(env) if env else _xdg("XDG_DATA_HOME", (".local", "share")) / "ddgc-bench"


def cache_dir() -> Path:
    """The derived-data cache root: ``$DDGC_BENCH_CACHE`` or ``$XDG_CACHE_HOME/ddgc-bench``."""
    env = os.environ.get("DDGC_BENCH_CACHE")
    return Path(env) if env else _xdg("XDG_CACHE_HOME", (".cache",)) / "ddgc-bench"


def numba_cache_dir() -> Path:
    """Where numba caches the compiled kernels: ``$NUMBA_CACHE_DIR`` or ``<cache_dir>/numba``."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    return Path(env) if env else cache_dir() / "numba"
