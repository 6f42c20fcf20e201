"""Named grasp methods, every one declared the same way: an entry point of the group
``ddgc_bench.methods`` whose value is a lazy ``"module:Class"`` target.

ddgc-bench's own methods (ddgc, multifingan, graspit, random) are its entry points in its
``pyproject.toml``; a third-party package adds its own in its ``pyproject.toml``::

    [project.entry-points."ddgc_bench.methods"]
    my-planner = "my_package.planner:MyPlanner"

The names are read from the installed distributions' metadata and a method's module is imported
only when the method is used, so listing and checking names stays cheap. A name that ddgc-bench
declares stays its own; :func:`register` adds or replaces a method at run time (tests,
programmatic use). A method is trainable when its class names its model configuration function
in ``train_config`` (:func:`model_config`); ``ddgc-bench train`` reads it through this registry.

The learned methods (ddgc, multifingan) are listed whether or not torch is installed; using one
without it (:func:`require_method`, :func:`load_method_class`) is the one-line error naming the
extra to install (:mod:`ddgc_bench.extras`), as is loading any method whose import stops on a
module of an extra.
"""

from __future__ import annotations

import importlib
import logging
from importlib import metadata
from typing import Any

from ddgc_bench.errors import DdgcBenchError, InputError, did_you_mean, unknown_name_error

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "ddgc_bench.methods"

#: the distribution whose entry points declare the built-in methods
DISTRIBUTION = "ddgc-bench"

_extra: dict[str, str] = {}


def register(name: str, target: str) -> None:
    """Register (or replace) a method ``name`` implemented by ``"module:Class"``."""
    if ":" not in target:
        raise InputError(f"method target '{target}': expected 'module:Class'")
    _extra[name] = target


def unregister(name: str) -> None:
    """Remove a method registered with :func:`register`."""
    _extra.pop(name, None)


def _declared() -> dict[str, str]:
    """``{name: "module:Class"}`` of the group's entry points: ddgc-bench's own, then the other
    distributions' (a name taken already keeps its first target)."""
    try:
        own = metadata.distribution(DISTRIBUTION).entry_points.select(group=ENTRY_POINT_GROUP)
    except metadata.PackageNotFoundError:
        raise DdgcBenchError(f"{DISTRIBUTION} is not installed, so the methods it declares (entry points "
                             f"'{ENTRY_POINT_GROUP}' in its pyproject.toml) cannot be read; run "
                             "`pip install -e .` in the repository") from None
    if not own:
        raise DdgcBenchError(f"the installed {DISTRIBUTION} metadata declares no methods (entry points "
                             f"'{ENTRY_POINT_GROUP}'; installed from an older pyproject.toml); run "
                             "`pip install -e .` in the repository again")
    out = {ep.name: ep.value for ep in own}
    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except Exception as exc:  # a broken installed distribution must not hide ddgc-bench's own
        log.warning("could not read entry points %s: %s", ENTRY_POINT_GROUP, exc)
        eps = ()
    for ep in eps:
        out.setdefault(ep.name, ep.value)
    return out


def available_methods() -> dict[str, str]:
    """All methods ``{name: "module:Class"}``: the entry points (ddgc-bench's own first), then
    :func:`register`'s. A DdgcBenchError saying to ``pip install -e .`` where ddgc-bench's
    metadata is missing (a source tree that was never installed) or declares no methods."""
    out = _declared()
    out.update(_extra)
    return out


def method_target(name: str) -> str:
    """The ``"module:Class"`` of method ``name`` (nothing imported); InputError with a
    did-you-mean when there is no such method."""
    methods = available_methods()
    if name not in methods:
        raise unknown_name_error("method", name, methods)
    return methods[name]


def require_method(name: str) -> str:
    """:func:`method_target`, and an InputError naming the extra to install (``pip install
    "ddgc-bench[learned]"``) when the method is one of ddgc-bench's packages that needs an extra
    absent here. Nothing is imported: the name check of the commands that use a method."""
    from ddgc_bench.extras import extra_of_package, require

    target = method_target(name)
    extra = extra_of_package(target)
    if extra is not None:
        require(extra, f"method '{name}'")
    return target


def _load(target: str, what: str) -> Any:
    """The object behind ``"module:attribute"`` (imported now); InputError naming ``what`` (and
    the extra to install where the import stopped on a module of one)."""
    from ddgc_bench.extras import missing_extra_error

    module_name, _, attr = target.partition(":")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except ImportError as exc:
        raise (missing_extra_error(exc, what)
               or InputError(f"{what} ({target}) cannot be loaded: {exc}")) from None
    except AttributeError as exc:
        raise InputError(f"{what} ({target}) cannot be loaded: {exc}") from None


def load_method_class(name: str) -> type:
    """Import and return the class behind method ``name``."""
    return _load(require_method(name), f"method '{name}'")


def get_method(name: str, **options: Any):
    """An instance of method ``name`` built with ``options`` (unknown options are an error)."""
    cls = load_method_class(name)
    try:
        return cls(**options)
    except TypeError as exc:
        raise InputError(f"method '{name}': bad options {sorted(options)}: {exc}") from None


def check_trainable_name(name: str) -> None:
    """The name check of ``ddgc-bench train --method`` (nothing imported): InputError with a
    did-you-mean when no method is registered as ``name``. Whether it trains, its class says
    (:func:`model_config`)."""
    methods = available_methods()
    if name not in methods:
        raise InputError(f"unknown trainable method '{name}'{did_you_mean(name, methods)}; registered "
                         f"methods: {', '.join(sorted(methods))} (trainable: those whose class declares "
                         "train_config)")


def model_config(name: str, preset: str = "cpu-small", **overrides: Any) -> Any:
    """The model configuration that ``ddgc-bench train --method name`` trains at ``preset``:
    the function named by the method class's ``train_config`` (``"module:function"``, imported
    now) called as ``function(preset, **overrides)``. InputError for an unknown name
    (did-you-mean) or a method that is not trainable."""
    check_trainable_name(name)
    cls = load_method_class(name)
    target = getattr(cls, "train_config", None)
    if not target:
        raise InputError(f"method '{name}' is not trainable: its class {cls.__module__}.{cls.__qualname__} "
                         "declares no train_config (the 'module:function' of its model configuration)")
    return _load(target, f"method '{name}' train_config")(preset, **overrides)
