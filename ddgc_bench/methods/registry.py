"""Named grasp methods: built-ins plus third-party plug-ins found through an entry-point group.

A method is registered as ``name -> "module:Class"`` and imported only when used, so listing
methods stays cheap. A third-party package adds its own in its ``pyproject.toml``::

    [project.entry-points."ddgc_bench.methods"]
    my-planner = "my_package.planner:MyPlanner"
"""

from __future__ import annotations

import importlib
import logging
from importlib import metadata
from typing import Any

from ddgc_bench.errors import InputError, unknown_name_error

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "ddgc_bench.methods"

#: Built-in methods, ``name -> "module:Class"``.
BUILTIN: dict[str, str] = {
    "ddgc": "ddgc_model.method:DDGCMethod",
    "graspit": "baselines.graspit.method:GraspItMethod",
    "multifingan": "ddgc_model.multifingan:MultiFinGANMethod",
    "random": "ddgc_bench.methods.random_approach:RandomApproach",
}

_extra: dict[str, str] = {}


def register(name: str, target: str) -> None:
    """Register (or replace) a method ``name`` implemented by ``"module:Class"``."""
    if ":" not in target:
        raise InputError(f"method target '{target}': expected 'module:Class'")
    _extra[name] = target


def unregister(name: str) -> None:
    """Remove a method registered with :func:`register`."""
    _extra.pop(name, None)


def available_methods() -> dict[str, str]:
    """All methods ``{name: "module:Class"}``: built-ins, entry points, then :func:`register`."""
    out = dict(BUILTIN)
    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except Exception as exc:  # a broken installed distribution must not hide the built-ins
        log.warning("could not read entry points %s: %s", ENTRY_POINT_GROUP, exc)
        eps = ()
    for ep in eps:
        out.setdefault(ep.name, ep.value)
    out.update(_extra)
    return out


def method_target(name: str) -> str:
    """The ``"module:Class"`` of method ``name`` (nothing imported); InputError with a
    did-you-mean when there is no such method."""
    methods = available_methods()
    if name not in methods:
        raise unknown_name_error("method", name, methods)
    return methods[name]


def load_method_class(name: str) -> type:
    """Import and return the class behind method ``name``."""
    target = method_target(name)
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
        cls = getattr(module, attr)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"method '{name}' ({target}) cannot be loaded: {exc}") from None
    return cls


def get_method(name: str, **options: Any):
    """An instance of method ``name`` built with ``options`` (unknown options are an error)."""
    cls = load_method_class(name)
    try:
        return cls(**options)
    except TypeError as exc:
        raise InputError(f"method '{name}': bad options {sorted(options)}: {exc}") from None
