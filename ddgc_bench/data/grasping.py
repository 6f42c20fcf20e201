"""Grasps for dataset scenes: each object's canonical grasps (cached per object), transferred into
the scene and labelled there exactly as the benchmark harness scores them (closed from open with
the table and the other objects stopping the fingers; see
:func:`ddgc_bench.grasps.transfer.label_in_scene`), and the conversion between stored fields and
a ``GraspSet``.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Any

import numpy as np

from ddgc_bench.scenes.scene import Scene

from .manifest import worker_object_set

log = logging.getLogger(__name__)

_CANONICAL: dict[tuple, Any] = {}  # per process: (object id, params) -> canonical GraspSet


def grasps_available() -> bool:
    """Whether this installation can make grasps (the grasps package is present)."""
    try:
        from ddgc_bench.grasps.canonical import canonical_grasps  # noqa: F401
        from ddgc_bench.grasps.transfer import label_in_scene  # noqa: F401
    except ImportError:
        return False
    return True


def canonical_params(params: dict | None = None) -> dict:
    """Every field of ``CanonicalParams`` with ``params`` applied, JSON-able (for the config)."""
    from ddgc_bench.grasps.canonical import CanonicalParams

    p = CanonicalParams(**{k: (tuple(v) if isinstance(v, list) else v)
                           for k, v in (params or {}).items()})
    p.check()
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(p).items()}


def canonical_for(rec, params: dict | None = None) -> Any:
    """The canonical ``GraspSet`` of object record ``rec`` made with ``params`` (CanonicalParams
    fields; content-keyed disk cache, then memory)."""
    from ddgc_bench.grasps.canonical import CanonicalParams, canonical_grasps

    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in (params or {}).items()}
    key = (rec.id, tuple(sorted((k, repr(v)) for k, v in kw.items())))
    if key not in _CANONICAL:
        _CANONICAL[key] = canonical_grasps(rec, CanonicalParams(**kw))
    return _CANONICAL[key]


def canonical_job(job: tuple[str, str, int, dict]) -> tuple[int, int, float]:
    """Executor job ``(set name, set digest, object index, grasp params)``: make (and cache)
    that object's canonical grasps; returns ``(object index, number of grasps, seconds)``."""

    t0 = time.perf_counter()
    name, digest, i, params = job
    rec = worker_object_set(name, digest)[i]
    n = len(canonical_for(rec, params))
    return i, n, time.perf_counter() - t0


def add_scene_grasps(scene: Scene, object_set, params: dict | None = None) -> Scene:
    """``scene`` with ``grasps[k]`` = object k's canonical grasps in the world frame, labelled as
    the harness scores them (:func:`~ddgc_bench.grasps.transfer.label_in_scene`: in-scene DOFs,
    joints, ε and collision-free; the object-alone values in ``extra``); the canonical poses are
    kept as ``extra["object_T_hand"]``. params: CanonicalParams fields."""
    from ddgc_bench.grasps.canonical import CanonicalParams
    from ddgc_bench.grasps.transfer import label_in_scene
    from ddgc_bench.metrics.scene import object_geometry

    recs = [object_set.get(oid) for oid in scene.object_ids]
    geometry = [object_geometry(r.mesh(), r.content_key) for r in recs]
    same_field = canonical_params(params)["sdf_resolution"] == CanonicalParams().sdf_resolution
    grasps = {}
    for k, rec in enumerate(recs):
        canon = canonical_for(rec, params)
        world = label_in_scene(canon, scene.world_T_object, k, scene.table.height, geometry,
                               start_prune=same_field)
        grasps[k] = dataclasses.replace(world, extra={**world.extra, "object_T_hand": canon.poses})
    return dataclasses.replace(scene, grasps=grasps)


def grasp_set_from_fields(d: dict[str, Any]) -> Any:
    """A world-frame ``GraspSet`` from the stored fields of one object (see
    :func:`ddgc_bench.data.schema.read_grasp_arrays`); ``extra["object_T_hand"]`` holds the
    object-frame poses."""
    from ddgc_bench.grasps import GraspSet

    extra = {"object_T_hand": d["object_T_hand"], **d.get("extra", {})}
    return GraspSet(poses=d["world_T_hand"], dofs=d["dofs"], joints=d["joints"],
                    epsilon=d["epsilon"], volume=d["volume"],
                    collision_free=np.asarray(d["collision_free"], bool), approach=d["approach"],
                    roll=d["roll"], standoff=d["standoff"], spread=d["spread"], frame="world",
                    extra=extra, meta={"object_id": d.get("object_id", "")})
