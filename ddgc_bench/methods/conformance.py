"""The conformance check: every registered method must pass it on a tiny scene.

It checks the contract, not the quality: the class builds with its defaults (or its
``conformance_options``), reports a JSON-able config, returns well-formed grasps for several N,
draws all randomness from the generator it is given (same seed → same grasps) and does not write
into the scene it is shown.
"""

from __future__ import annotations

import functools
import json

import numpy as np

from ddgc_bench.methods.contract import MethodError, SceneInput, check_output
from ddgc_bench.methods.registry import load_method_class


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


def check_method(name: str, options: dict | None = None, sizes=(1, 5)) -> list[str]:
    """Run the conformance check on method ``name``; return the problems found (empty = pass)."""
    problems: list[str] = []
    cls = load_method_class(name)
    if getattr(cls, "name", None) != name:
        problems.append(f"class attribute name is {getattr(cls, 'name', None)!r}, registered as {name!r}")
    opts = dict(getattr(cls, "conformance_options", {}) if options is None else options)
    try:
        method = cls(**opts)
    except Exception as exc:  # noqa: BLE001 - reporting, not handling
        return problems + [f"cannot be built with options {opts}: {exc}"]
    try:
        json.dumps(method.config_dict())
    except Exception as exc:  # noqa: BLE001
        problems.append(f"config_dict() is not JSON-able: {exc}")
    scene = tiny_scene_input()
    for n in sizes:
        try:
            a = check_output(method.sample(scene, n, np.random.default_rng(7)), n, name)
            b = check_output(method.sample(scene, n, np.random.default_rng(7)), n, name)
        except MethodError as exc:
            problems.append(str(exc))
            continue
        except Exception as exc:  # noqa: BLE001
            problems.append(f"sample(n={n}) raised {type(exc).__name__}: {exc}")
            continue
        if len(a.world_T_hand) == 0:
            problems.append(f"sample(n={n}) returned no grasps on the tiny scene")
        if not (np.array_equal(a.world_T_hand, b.world_T_hand) and np.array_equal(a.dofs, b.dofs)):
            problems.append(f"sample(n={n}) differs between two calls with the same seed")
        try:
            json.dumps(a.info)
        except Exception as exc:  # noqa: BLE001
            problems.append(f"sample(n={n}).info is not JSON-able: {exc}")
    return problems
