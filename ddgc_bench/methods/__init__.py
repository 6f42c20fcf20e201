"""Grasp methods: the contract (:mod:`.contract`), the one registry of built-in and plug-in
methods, trainable ones included (:mod:`.registry`), and the conformance check every registered
method must pass (:mod:`.conformance`)."""

from ddgc_bench.methods.contract import GraspMethod, MethodError, MethodOutput, SceneInput, check_output
from ddgc_bench.methods.registry import (ENTRY_POINT_GROUP, available_methods, get_method,
                                         load_method_class, model_config, register, unregister)

__all__ = ["ENTRY_POINT_GROUP", "GraspMethod", "MethodError", "MethodOutput", "SceneInput",
           "available_methods", "check_output", "get_method", "load_method_class", "model_config",
           "register", "unregister"]
