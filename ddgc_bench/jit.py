"""The numba decorator of the compiled kernels (GraspIt! planner, packed distance fields), with fallbacks.

``jit(f)`` is ``numba.njit(cache=True, nogil=True, fastmath=False)``. Compiled code is cached in
:func:`ddgc_bench.paths.numba_cache_dir` (``$NUMBA_CACHE_DIR``, else ``<user cache>/numba/<sources digest>``), never
next to the sources: numba's default, the package's ``__pycache__``, would leave files in the
installed package that ``pip uninstall`` does not remove. When that folder cannot be created the
kernel is compiled per process instead (one debug log line, no warnings). Without numba
``AVAILABLE`` is False and the callers use their numpy reference paths.
"""

from __future__ import annotations

import logging
import os
import warnings

from ddgc_bench.paths import numba_cache_dir

log = logging.getLogger(__name__)

# numba reads NUMBA_CACHE_DIR when it is imported (and again when its configuration reloads), so
# the folder is put in the environment first; worker processes inherit it.
os.environ.setdefault("NUMBA_CACHE_DIR", str(numba_cache_dir()))

try:  # numba is a dependency, but the numpy reference path works without it
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None
    AVAILABLE = False

_cache_ok: bool | None = None


def _cache_writable() -> bool:
    """Create the cache folder once per process; False where that is impossible."""
    global _cache_ok
    if _cache_ok is None:
        try:
            os.makedirs(numba.config.CACHE_DIR, exist_ok=True)
            _cache_ok = os.access(numba.config.CACHE_DIR, os.W_OK)
        except OSError:
            _cache_ok = False
        if not _cache_ok:
            log.debug("numba: cache folder %s not writable; kernels compile once per process",
                      numba.config.CACHE_DIR)
    return _cache_ok


def jit(func):
    """Compile ``func`` in nopython mode (cached when the cache folder is writable)."""
    if not AVAILABLE:  # pragma: no cover
        return func
    if numba.config.CACHE_DIR != os.environ["NUMBA_CACHE_DIR"]:  # numba was imported before us
        numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    cache = _cache_writable()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return numba.njit(cache=cache, nogil=True, fastmath=False)(func)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        log.debug("numba: no cache locator for %s; compiled once per process", func.__name__)
        return numba.njit(cache=False, nogil=True, fastmath=False)(func)
