"""The numba decorator of the compiled kernels (GraspIt! planner, packed distance fields), with fallbacks.

``jit(f)`` is ``numba.njit(cache=True, nogil=True, fastmath=False)``. Compiled code is cached on
disk next to the sources (``__pycache__``) or where ``NUMBA_CACHE_DIR`` points; when neither
is writable numba refuses to cache at decoration time and the kernel is compiled per process
instead (one debug log line, no warnings). Without numba ``AVAILABLE`` is False and the callers
use their numpy reference paths.
"""

from __future__ import annotations

import logging
import warnings

log = logging.getLogger(__name__)

try:  # numba is a dependency, but the numpy reference path works without it
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None
    AVAILABLE = False

_no_cache_logged = False


def jit(func):
    """Compile ``func`` in nopython mode (cached when a cache directory is writable)."""
    global _no_cache_logged
    if not AVAILABLE:  # pragma: no cover
        return func
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return numba.njit(cache=True, nogil=True, fastmath=False)(func)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        if not _no_cache_logged:
            log.debug("numba: no writable cache directory; kernels compile once per process")
            _no_cache_logged = True
        return numba.njit(cache=False, nogil=True, fastmath=False)(func)
