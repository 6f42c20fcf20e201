"""Grasps for dataset scenes: each object's canonical grasps (the dataset's artifact,
:mod:`ddgc_bench.data.canonical`, or made here), transferred into the scene and labelled there
exactly as the benchmark harness scores them (closed from open with the table and the other
objects stopping the fingers; see :func:`ddgc_bench.grasps.transfer.label_in_scene`), and the
conversion between stored fields and a ``GraspSet``. ``friction``: the μ of every ε here (the
canonical grasps' and the labels'; ``gen --friction``; None: the harness's), part of the
canonical grasps' content key.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ddgc_bench.errors import DataError
from ddgc_bench.io import sha256_bytes
from ddgc_bench.scenes.scene import Scene

from .canonical import grasp_set_bytes, grasp_set_from_bytes
from .manifest import worker_object_set

log = logging.getLogger(__name__)

_CANONICAL: dict[tuple, Any] = {}  # per process: (object id, params, friction) -> canonical GraspSet
_BY_KEY: dict[str, Any] = {}       # per process: canonical content key -> GraspSet of the artifact


@dataclass
class CanonicalSupply:
    """The canonical grasps a shard job is given, and those it had to make.

    entries: ``{object id: (content key, sha256 of the file)}`` of the dataset's artifact;
    data: their file bytes by object id (sent to workers without the dataset's disk), or None
    to read them from ``directory`` (the dataset folder, on a shared disk); made: ``{object id:
    (key, file bytes, number of grasps)}`` of the objects this job computed itself (not in
    ``entries``), returned to the client, which adds them to the artifact.
    """

    entries: dict[str, tuple[str, str]] = field(default_factory=dict)
    data: dict[str, bytes] | None = None
    directory: str | None = None
    made: dict[str, tuple[str, bytes, int]] = field(default_factory=dict)

    def file_bytes(self, object_id: str) -> bytes:
        from .canonical import canonical_file

        key, sha = self.entries[object_id]
        if self.data is not None:
            data = self.data.get(object_id)
            where = f"canonical grasps of {object_id} (sent by the client)"
        else:
            path = Path(self.directory or ".") / canonical_file(key)
            where = str(path)
            try:
                data = path.read_bytes()
            except OSError:
                data = None
        if data is None or sha256_bytes(data) != sha:
            raise DataError(f"{where}: missing or corrupt (sha256 differs from the manifest); "
                            "run the same `ddgc-bench gen` command again to remake it")
        return data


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


def _params(params: dict | None) -> dict:
    return {k: (tuple(v) if isinstance(v, list) else v) for k, v in (params or {}).items()}


def label_quality(friction: float | None = None) -> Any:
    """The :class:`~ddgc_bench.config.QualityConfig` of a dataset's grasps: the harness's default
    ε (``run --quality exact``) at contact friction ``friction``."""
    from ddgc_bench.config import quality_config

    return quality_config("exact", friction=friction)


def canonical_key_for(rec, params: dict | None = None, friction: float | None = None) -> str:
    """The content key of the canonical grasps of ``rec`` with ``params`` at ``friction`` (the
    artifact's file name; :func:`ddgc_bench.grasps.canonical.canonical_key`)."""
    from ddgc_bench.grasps.canonical import CanonicalParams, canonical_key

    return canonical_key(rec, CanonicalParams(**_params(params)), quality=label_quality(friction))


def canonical_for(rec, params: dict | None = None, supply: CanonicalSupply | None = None,
                  friction: float | None = None) -> Any:
    """The canonical ``GraspSet`` of object record ``rec`` made with ``params`` (CanonicalParams
    fields): from ``supply`` (the dataset's artifact) where it has the object, checked against
    the content key this process computes for it; otherwise made here (the user cache and this
    process's memory are accelerators only: the grasps are a function of the key) and, with a
    ``supply``, recorded in its ``made``."""
    from ddgc_bench.grasps.canonical import CanonicalParams, canonical_grasps

    kw = _params(params)
    if supply is not None and rec.id in supply.entries:
        key, _ = supply.entries[rec.id]
        own = canonical_key_for(rec, params, friction)
        if own != key:
            raise DataError(f"object {rec.id}: its canonical grasps in the dataset have content key "
                            f"{key[:12]}, this process computes {own[:12]} (another mesh or "
                            "another ddgc-bench version); install the same ddgc-bench and the "
                            "same imported meshes on every worker")
        if key not in _BY_KEY:
            _BY_KEY[key] = grasp_set_from_bytes(supply.file_bytes(rec.id),
                                                f"canonical grasps of {rec.id}", key)
        return _BY_KEY[key]
    memo = (rec.id, tuple(sorted((k, repr(v)) for k, v in kw.items())), friction)
    if memo not in _CANONICAL:
        _CANONICAL[memo] = canonical_grasps(rec, CanonicalParams(**kw), quality=label_quality(friction))
    if supply is not None and rec.id not in supply.made:
        key = canonical_key_for(rec, params, friction)
        supply.made[rec.id] = (key, grasp_set_bytes(_CANONICAL[memo], rec.id, key), len(_CANONICAL[memo]))
    return _CANONICAL[memo]


@dataclass(frozen=True)
class CanonicalResult:
    """A made canonical grasp set: the object, its content key, the file image, its size, and
    the object's mesh file ``(entry, bytes)`` (:func:`ddgc_bench.data.meshes.mesh_artifact`)."""

    index: int
    object_id: str
    key: str
    data: bytes
    n: int
    seconds: float
    mesh: tuple[dict, bytes] | None = None


def canonical_job(job: tuple[str, str, int, dict, float | None]) -> CanonicalResult:
    """Executor job ``(set name, set digest, object index, grasp params, friction)``: make that
    object's canonical grasps and return their file image (:mod:`ddgc_bench.data.canonical`) with
    the object's mesh file."""
    from .meshes import mesh_artifact

    t0 = time.perf_counter()
    name, digest, i, params, friction = job
    rec = worker_object_set(name, digest)[i]
    gs = canonical_for(rec, params, friction=friction)
    key = canonical_key_for(rec, params, friction)
    return CanonicalResult(i, rec.id, key, grasp_set_bytes(gs, rec.id, key), len(gs),
                           time.perf_counter() - t0, mesh_artifact(rec))


def add_scene_grasps(scene: Scene, object_set, params: dict | None = None,
                     supply: CanonicalSupply | None = None, friction: float | None = None) -> Scene:
    """``scene`` with ``grasps[k]`` = object k's canonical grasps in the world frame, labelled as
    the harness scores them (:func:`~ddgc_bench.grasps.transfer.label_in_scene`: in-scene DOFs,
    joints, ε and collision-free; the object-alone values in ``extra``); the canonical poses are
    kept as ``extra["object_T_hand"]``. params: CanonicalParams fields; supply: the dataset's
    canonical grasps (:func:`canonical_for`); friction: the μ of their ε (None: the harness's)."""
    from ddgc_bench.grasps.canonical import CanonicalParams
    from ddgc_bench.grasps.transfer import label_in_scene
    from ddgc_bench.metrics.scene import object_geometry

    recs = [object_set.get(oid) for oid in scene.object_ids]
    geometry = [object_geometry(r.mesh(), r.content_key) for r in recs]
    same_field = canonical_params(params)["sdf_resolution"] == CanonicalParams().sdf_resolution
    grasps = {}
    for k, rec in enumerate(recs):
        canon = canonical_for(rec, params, supply, friction)
        world = label_in_scene(canon, scene.world_T_object, k, scene.table.height, geometry,
                               quality=label_quality(friction), start_prune=same_field)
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
