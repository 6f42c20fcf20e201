"""Grasp methods: the contract (:mod:`.contract`), the one registry of built-in and plug-in
methods, trainable ones included (:mod:`.registry`), and the conformance check every registered
method must pass (:mod:`.conformance`).

The names below load on first use, so the CLI's name checks (which import
:mod:`.registry` alone) do not pay for numpy and the hand model.
"""

from ddgc_bench.lazy import lazy_getattr

_API = {
    "GraspMethod": "contract", "MethodError": "contract", "MethodOutput": "contract",
    "SceneInput": "contract", "check_output": "contract",
    "ENTRY_POINT_GROUP": "registry", "available_methods": "registry", "get_method": "registry",
    "load_method_class": "registry", "model_config": "registry", "register": "registry",
    "unregister": "registry",
}

__all__ = sorted(_API)

__getattr__ = lazy_getattr(__name__, _API)
