"""ddgc-bench: cluttered-scene grasp datasets and a benchmark harness for multi-finger grasping.

Conventions (stated once, kept everywhere):

* Units are metres, radians and seconds. Volumes are reported in cm³ only at the report edge.
* Poses are 4×4 homogeneous matrices named ``a_T_b`` (the pose of frame b in frame a), e.g.
  ``world_T_object``, ``object_T_hand``, ``world_T_camera``. Batched poses are ``(n, 4, 4)``.
* Quaternions appear only at the PyBullet boundary, in PyBullet's ``(x, y, z, w)`` order;
  :mod:`ddgc_bench.geometry.se3` converts them.
* A hand configuration is the 4 DOFs ``(spread, f1, f2, f3)``; the 8 joint values are derived
  from it by the coupling in :mod:`ddgc_bench.hand.model`.
* Batch dimension first; array shapes are written in docstrings, e.g. ``(n, 4, 4) float64``.
* Every random draw comes from a ``numpy.random.Generator`` passed in.
"""

from ddgc_bench.lazy import lazy_getattr
from ddgc_bench.version import __version__

#: the small public API, ``name -> submodule``, loaded lazily so that
#: ``import ddgc_bench`` stays light
_API = {
    "open_dataset": "data.reader",
    "get_object_set": "objects.sets",
    "load_hand": "hand.model",
    "get_method": "methods.registry",
    "epsilon_quality": "metrics.quality",
    "generate_scene": "scenes.generate",
}

__all__ = ["__version__", *_API]

__getattr__ = lazy_getattr(__name__, _API)
