"""Where the toolkit keeps its files.

* ``DDGC_BENCH_HOME`` (default ``~/.local/share/ddgc-bench``): the object library that
  ``ddgc-bench objects import`` fills with sanitised real meshes (EGAD, KIT, YCB).
* ``DDGC_BENCH_CACHE`` (default ``~/.cache/ddgc-bench``): derived data keyed by content
  (generated meshes, stable poses, SDF grids, surface samples, canonical grasps). Safe to delete.
"""

from __future__ import annotations

import os
from pathlib import Path


def home_dir() -> Path:
    """The object library root, ``$DDGC_BENCH_HOME`` or ``~/.local/share/ddgc-bench``."""
    return Path(os.environ.get("DDGC_BENCH_HOME", Path.home() / ".local" / "share" / "ddgc-bench"))


def cache_dir() -> Path:
    """The derived-data cache root, ``$DDGC_BENCH_CACHE`` or ``~/.cache/ddgc-bench``."""
    return Path(os.environ.get("DDGC_BENCH_CACHE", Path.home() / ".cache" / "ddgc-bench"))
