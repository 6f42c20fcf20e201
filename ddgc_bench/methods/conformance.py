"""The conformance check: every registered method must pass it on a tiny scene.

It checks the contract, not the quality, as named checks (``ddgc-bench check-method`` prints
each one, passed or failed):

* ``interface``: the class loads, has a ``name`` (the name it is registered under) and a
  ``sample(scene, n, rng)``, builds with its defaults (or its ``conformance_options``), reports a
  JSON-able ``config_dict()`` and, where it has one, a ``validate_inputs()`` returning
  ``{role: sha256}``;
* ``output``: for several N, ``sample`` returns a well-formed :class:`MethodOutput` (at most N
  rigid, finite poses ``(m, 4, 4)``, DOFs ``(m, D)`` of the hand, a known closing, JSON-able
  ``info``, at least one grasp on the tiny scene);
* ``limits``: every DOF within the hand model's limits (the float32 slack of the harness aside);
* ``determinism``: the same seed gives the same grasps twice;
* ``rng``: two different seeds give different grasps, i.e. the method draws its randomness from
  the generator it is given (a method that has no randomness says so with the class attribute
  ``deterministic = True``);
* ``inputs``: ``sample`` writes into nothing it is shown (the scene's arrays are read-only, its
  meshes are compared before and after);
* ``timing``: the harness's own accounting, as ``run`` does it: one untimed warm-up call
  (model loading and JIT compilation are not sampling time), then ``sample(n=10)`` timed by the
  harness; the method's results must not depend on that warm-up (the same seed gives the same
  grasps after it), so results do not depend on which worker ran a target.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import json
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddgc_bench.methods.contract import MethodError, SceneInput, check_structure, limit_dofs
from ddgc_bench.methods.registry import _load, load_method_class

#: the checks in the order they run (and are printed)
CHECKS = ("interface", "output", "limits", "determinism", "rng", "inputs", "timing")
#: grasps requested by the timed call (the harness's ``n_timing``)
N_TIMING = 10


@dataclass(frozen=True)
class CheckResult:
    """One named check: ``ok``; ``problems``, each one line (empty when it passed or could not
    run); ``detail``: the problems, what was measured, or why it could not run."""

    name: str
    ok: bool
    detail: str
    problems: tuple[str, ...] = ()


def _result(name: str, problems: list[str], passed: str) -> CheckResult:
    return CheckResult(name, not problems, "; ".join(problems) if problems else passed, tuple(problems))


def _not_checked(name: str, why: str) -> CheckResult:
    return CheckResult(name, False, f"not checked: {why}")


@functools.lru_cache(maxsize=1)
def tiny_scene_input() -> SceneInput:
    """A 2-object household scene at 64×64 pixels, read-only arrays, target = object 0."""
    from ddgc_bench.objects import get_object_set
    from ddgc_bench.scenes.config import SceneConfig
    from ddgc_bench.scenes.generate import generate_scene

    objset = get_object_set("household")
    scene = generate_scene(objset, 2, seed=3, config=SceneConfig(image_size=64))
    meshes = tuple(objset.get(i).mesh() for i in scene.object_ids)
    return scene_input_from(scene, meshes, target=0)


def scene_input_from(scene, meshes, target: int) -> SceneInput:
    """Build a read-only :class:`SceneInput` for ``target`` from a dataset ``Scene``."""
    arrays = {k: np.array(getattr(scene, k)) for k in ("rgb", "depth", "masks", "intrinsics",
                                                         "world_T_camera", "world_T_object")}
    for a in arrays.values():
        a.setflags(write=False)
    return SceneInput(object_ids=tuple(scene.object_ids), meshes=tuple(meshes),
                      table_height=float(scene.table.height), target=int(target),
                      scene_index=int(scene.index), object_set=scene.object_set, **arrays)


def _fingerprint(scene: SceneInput) -> str:
    """sha256 over every array and mesh of ``scene`` (what ``sample`` must leave as it was)."""
    h = hashlib.sha256()
    for k in ("rgb", "depth", "masks", "intrinsics", "world_T_camera", "world_T_object"):
        h.update(np.ascontiguousarray(getattr(scene, k)).tobytes())
    for m in scene.meshes:
        h.update(np.ascontiguousarray(m.vertices).tobytes())
        h.update(np.ascontiguousarray(m.faces).tobytes())
    h.update(repr((scene.object_ids, scene.table_height, scene.target)).encode())
    return h.hexdigest()


def _class_of(target: str) -> tuple[type, str | None]:
    """The class behind a registered name or a ``module:Class`` path, and the registered name
    (None for a path). InputError (did-you-mean, or cannot be loaded) otherwise."""
    if ":" in target:
        return _load(target, f"method class '{target}'"), None
    return load_method_class(target), target


def run_checks(target: str, options: dict | None = None, sizes=(1, 5), hand=None) -> list[CheckResult]:
    """Run the conformance check on the method ``target`` (a registered name or ``module:Class``)
    built with ``options`` (default: its class's ``conformance_options``, else none); ``hand``:
    the hand model its output is checked against (default the BH8-280). Returns one
    :class:`CheckResult` per entry of :data:`CHECKS`; a check that cannot run because an
    earlier one failed is failed with the reason."""
    from ddgc_bench.methods.contract import _hand

    hand = _hand(hand)
    cls, registered = _class_of(target)
    label = registered or getattr(cls, "name", target)
    results: dict[str, CheckResult] = {}

    def done(name: str, problems: list[str], passed: str) -> None:
        # one line per check: the first size that fails it (later sizes mostly repeat it)
        results[name] = _result(name, problems[:1], passed)

    method, problems = _interface(cls, registered, options)
    results["interface"] = _result("interface", problems,
                                   f"{cls.__module__}.{cls.__qualname__} builds; config_dict() is JSON-able")
    if method is None:
        return [results.get(c) or _not_checked(c, "the method could not be built (see interface)")
                for c in CHECKS]

    base = tiny_scene_input()  # the meshes copied: a method that changes them spoils only its own
    scene = dataclasses.replace(base, meshes=tuple(m.copy() for m in base.meshes))
    before = _fingerprint(scene)
    out_problems: list[str] = []
    limit_problems: list[str] = []
    det_problems: list[str] = []
    rng_problems: list[str] = []
    input_problems: list[str] = []
    first: dict[int, Any] = {}   # n -> the grasps of seed 7, where the same seed gave them twice
    ran = False
    for n in sizes:
        try:
            raw = [method.sample(scene, n, np.random.default_rng(seed)) for seed in (7, 7, 8)]
        except (ValueError, TypeError) as exc:
            if "read-only" in str(exc):
                input_problems.append(f"sample(n={n}) tried to write into the scene it is shown ({exc}); "
                                      "copy an array before changing it")
            else:
                out_problems.append(f"sample(n={n}) raised {type(exc).__name__}: {exc}")
            continue
        except Exception as exc:  # noqa: BLE001 - reporting, not handling
            out_problems.append(f"sample(n={n}) raised {type(exc).__name__}: {exc}")
            continue
        try:
            checked = [check_structure(o, n, label, hand) for o in raw]
        except MethodError as exc:
            out_problems.append(f"sample(n={n}): {exc}")
            continue
        (Ta, da, _), (Tb, db, _), (Tc, dc, _) = checked
        ran = True
        if len(Ta) == 0:
            out_problems.append(f"sample(n={n}) returned no grasps on the tiny scene")
        try:
            json.dumps(raw[0].info)
        except (TypeError, ValueError) as exc:
            out_problems.append(f"sample(n={n}).info is not JSON-able: {exc}")
        try:
            limit_dofs(da, label, hand=hand)
        except MethodError as exc:
            limit_problems.append(f"sample(n={n}): {exc}")
        if not (np.array_equal(Ta, Tb) and np.array_equal(da, db)):
            det_problems.append(f"sample(n={n}) differs between two calls with the same seed; draw all "
                                "randomness from the rng argument (no global or time-based seeds)")
        elif len(Ta) and np.array_equal(Ta, Tc) and np.array_equal(da, dc) \
                and not getattr(cls, "deterministic", False):
            rng_problems.append(f"sample(n={n}) returned the same grasps for seeds 7 and 8: it ignores the "
                                "rng argument; draw randomness from it (or declare deterministic = True "
                                "on a method that has none)")
        if np.array_equal(Ta, Tb) and np.array_equal(da, db):
            first[n] = (Ta, da)
    if _fingerprint(scene) != before:
        input_problems.append("sample changed the scene's meshes or arrays; copy what you modify")
    done("output", out_problems, f"well-formed MethodOutput for n = {', '.join(map(str, sizes))} "
                                 f"({hand.n_dofs} DOFs of the {hand.display_name})")
    done("inputs", input_problems, "the scene is unchanged after every call")
    if not ran:  # nothing well-formed came back: the checks on grasps cannot run
        for c in ("limits", "determinism", "rng", "timing"):
            results[c] = _not_checked(c, "no well-formed output (see output)")
        return [results[c] for c in CHECKS]
    done("limits", limit_problems, f"every DOF within the {hand.display_name} limits")
    done("determinism", det_problems, "the same seed gives the same grasps")
    done("rng", rng_problems, "deterministic = True: not required to vary with the seed"
         if getattr(cls, "deterministic", False) else "another seed gives other grasps")
    results["timing"] = _timing(method, scene, first, label, hand)
    return [results[c] for c in CHECKS]


def _interface(cls: type, registered: str | None, options: dict | None) -> tuple[Any, list[str]]:
    """Build the method and check its interface: ``(method or None, problems)``."""
    problems: list[str] = []
    name = getattr(cls, "name", None)
    if registered is not None and name != registered:
        problems.append(f"class attribute name is {name!r}, registered as {registered!r}")
    elif not isinstance(name, str) or not name:
        problems.append(f"class attribute name is {name!r}; give the class a name string")
    sample = getattr(cls, "sample", None)
    if not callable(sample):
        return None, problems + ["the class has no sample(scene, n, rng) method"]
    try:
        params = inspect.signature(sample).parameters.values()
        varargs = any(p.kind is inspect.Parameter.VAR_POSITIONAL for p in params)
        if not varargs and len([p for p in params if p.name != "self"]) < 3:
            problems.append(f"sample{inspect.signature(sample)} does not take (scene, n, rng)")
    except (TypeError, ValueError):
        pass
    opts = dict(getattr(cls, "conformance_options", {}) if options is None else options)
    try:
        method = cls(**opts)
    except Exception as exc:  # noqa: BLE001 - reporting, not handling
        return None, problems + [f"cannot be built with options {opts}: {exc}"]
    config = getattr(method, "config_dict", None)
    try:
        json.dumps(config() if callable(config) else {})
    except Exception as exc:  # noqa: BLE001
        problems.append(f"config_dict() is not JSON-able: {exc}")
    check = getattr(method, "validate_inputs", None)
    if callable(check):
        try:
            inputs = check()
            if not isinstance(inputs, dict) or not all(isinstance(v, str) for v in inputs.values()):
                problems.append(f"validate_inputs() returned {inputs!r}, expected {{role: sha256}}")
        except Exception as exc:  # noqa: BLE001
            problems.append(f"validate_inputs() raised {type(exc).__name__}: {exc}")
    return method, problems


def _timing(method, scene: SceneInput, first: dict, label: str, hand) -> CheckResult:
    """The harness's timing protocol (see the module notes) and the warm-up's effect."""
    try:
        method.sample(scene, 1, np.random.default_rng(0))  # untimed, as run's once per process
        t0 = time.perf_counter()
        out = method.sample(scene, N_TIMING, np.random.default_rng(11))
        seconds = time.perf_counter() - t0
        check_structure(out, N_TIMING, label, hand)
    except Exception as exc:  # noqa: BLE001 - reporting, not handling
        return _result("timing", [f"the timed call sample(n={N_TIMING}) failed: {type(exc).__name__}: {exc}"], "")
    for n, (T, d) in first.items():  # (sizes where the same seed gave the same grasps)
        try:
            again = method.sample(scene, n, np.random.default_rng(7))
        except Exception as exc:  # noqa: BLE001
            return _result("timing", [f"sample(n={n}) failed after the harness's warm-up: "
                                      f"{type(exc).__name__}: {exc}"], "")
        if not (np.array_equal(np.asarray(again.world_T_hand, np.float64), T)
                and np.array_equal(np.asarray(again.dofs, np.float64), d)):
            return _result("timing", [f"sample(n={n}) with seed 7 gives other grasps after the harness's "
                                      "warm-up and timed calls: results must not depend on earlier "
                                      "calls (keep no state between them)"], "")
    return _result("timing", [], f"sample(n={N_TIMING}) took {seconds:.3g} s, timed by the harness after "
                                 "one untimed warm-up; results do not depend on earlier calls")


def check_method(name: str, options: dict | None = None, sizes=(1, 5)) -> list[str]:
    """Run the conformance check on method ``name`` (registered, or ``module:Class``); return
    the problems found (empty = pass)."""
    return [p for c in run_checks(name, options, sizes) for p in c.problems]
