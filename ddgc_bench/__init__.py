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

from ddgc_bench.version import __version__


#: the small public API, ``name -> (module, attribute)``, loaded lazily so that
#: ``import ddgc_bench`` stays light
_API = {
    "open_dataset": ("ddgc_bench.data.reader", "open_dataset"),
    "get_object_set": ("ddgc_bench.objects.sets", "get_object_set"),
    "load_hand": ("ddgc_bench.hand.model", "load_hand"),
    "get_method": ("ddgc_bench.methods.registry", "get_method"),
    "epsilon_quality": ("ddgc_bench.metrics.quality", "epsilon_quality"),
    "generate_scene": ("ddgc_bench.scenes.generate", "generate_scene"),
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        import importlib

        module, attr = _API[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'ddgc_bench' has no attribute {name!r}")
