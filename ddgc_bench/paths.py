"""Where the toolkit keeps its files (XDG base directories, each with one override).

* ``DDGC_BENCH_HOME`` (default ``$XDG_DATA_HOME/ddgc-bench``, i.e. ``~/.local/share/ddgc-bench``):
  the object library that ``ddgc-bench objects import`` fills with sanitised real meshes.
* ``DDGC_BENCH_CACHE`` (default ``$XDG_CACHE_HOME/ddgc-bench``, i.e. ``~/.cache/ddgc-bench``):
  derived data keyed by content (generated meshes, stable poses, SDF grids, surface samples,
  canonical grasps) and numba's compiled kernels (``numba/<sources digest>/``, unless
  ``NUMBA_CACHE_DIR`` is set).
  Safe to delete.

Nothing is ever written inside the installed package: a cache file left there survives
``pip uninstall`` and can shadow a later editable install.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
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
    """Where numba caches the compiled kernels: ``$NUMBA_CACHE_DIR``, or
    ``<cache_dir>/numba/<kernel_sources_digest()>``.

    numba checks a cached kernel against its own file only: a kernel that inlines one from
    another file (the planner's chain, the evaluation it calls) would keep running the old
    callee after that file changed (an upgrade, an edit). One folder per state of the sources
    rules that out; a ``$NUMBA_CACHE_DIR`` of the user's is taken as it is."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    return Path(env) if env else cache_dir() / "numba" / kernel_sources_digest()


@functools.lru_cache(maxsize=1)
def kernel_sources_digest() -> str:
    """16 hex digits over the path, size and modification time of every ``.py`` file of the
    toolkit's packages with compiled kernels (``ddgc_bench``, ``ddgc_baselines``)."""
    roots = [Path(__file__).resolve().parent]
    spec = importlib.util.find_spec("ddgc_baselines")
    roots += [Path(p).resolve() for p in (spec.submodule_search_locations or [])] if spec else []
    return sources_digest(roots)


def sources_digest(roots) -> str:
    """16 hex digits over (relative path, size, mtime) of the ``.py`` files under ``roots``."""
    h = hashlib.sha256()
    for root in roots:
        root = Path(root)
        for f in sorted(root.rglob("*.py")):
            st = f.stat()
            h.update(f"{root.name}/{f.relative_to(root).as_posix()}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()[:16]
