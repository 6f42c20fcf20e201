"""Canonical grasps of one object, generated in the object's own frame and cached by content.

The paper (§ data generation): grasps "uniformly sampled around the object with two different
distances to the object (2 and 8 cm) and three different finger spreads (0°, 45°, 90°)", made in
the object's canonical pose and later transferred into scenes. Here, per object:

* **directions**: ``n_directions`` unit vectors ``u`` on a Fibonacci sphere around the centre of
  mass; the palm approach axis (palm +z) is ``−u``, pointing at the centre;
* **rolls**: ``n_rolls`` angles ``2πj / n_rolls`` about the approach axis, measured from the palm x
  axis ``normalise(ref × z)`` with ``ref = +z`` of the object (``+x`` when the approach is within
  ~25° of it);
* **standoffs** (2 cm and 8 cm): the palm origin (the palm face is at palm z ≈ 0) is placed on the
  ray from outside towards the centre, at ``standoff`` from the ray's first surface hit
  (where a ray misses, from the ray point nearest the surface). The hand is **not** moved to
  contact before closing: the standoff is part of the grasp, as in the paper (moving to contact
  first would make the two standoffs give nearly the same grasps);
* **spreads** 0, π/4, π/2;
* then :func:`~ddgc_bench.metrics.evaluator.evaluate_grasps` on the object alone (autograsp,
  contacts, ε with μ = 1, 8-edge cones, torques ÷ max radius) and the GWS volume.

Default size: 64 directions × 8 rolls × 2 standoffs × 3 spreads = **3072** candidates per object.
Grasps whose hand penetrates the object at the start pose are kept, flagged
``collision_free = False`` and ``extra["start_collision"]``, with epsilon −1 and volume 0.

Cache: ``<cache_dir>/grasps/<key[:2]>/<key>.npz`` with key = sha256 of the mesh content key, the
sampling parameters, the hand asset hash (link OBJ bytes), the tolerances, the quality settings and
:data:`CANONICAL_SCHEMA`; written atomically.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import trimesh

from ddgc_bench.config import DEFAULT_QUALITY, DEFAULT_TOLERANCES, QualityConfig, Tolerances
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.se3 import approach_frames
from ddgc_bench.grasps.grasp_set import GraspSet
from ddgc_bench.io import atomic_path
from ddgc_bench.metrics.evaluator import ObjectGeometry, evaluate_grasps
from ddgc_bench.metrics.scene import FIELD_RESOLUTION, object_field
from ddgc_bench.paths import cache_dir
from ddgc_bench.sim.hand_points import hand_asset_hash

__all__ = ["CanonicalParams", "CANONICAL_SCHEMA", "fibonacci_sphere", "approach_poses",
           "canonical_grasps", "load_or_generate", "canonical_cache_path", "canonical_key"]

log = logging.getLogger(__name__)

#: Bump when the meaning of cached canonical grasps changes.
CANONICAL_SCHEMA = 3



@dataclass(frozen=True)
class CanonicalParams:
    """Sampling parameters of the canonical grasps (defaults give 3072 candidates)."""

    n_directions: int = 64
    n_rolls: int = 8
    standoffs: tuple[float, ...] = (0.02, 0.08)
    spreads: tuple[float, ...] = (0.0, math.pi / 4, math.pi / 2)
    sdf_resolution: int = FIELD_RESOLUTION
    batch: int = 512

    @property
    def n_candidates(self) -> int:
        return self.n_directions * self.n_rolls * len(self.standoffs) * len(self.spreads)

    def check(self) -> None:
        if self.n_directions < 1 or self.n_rolls < 1 or not self.standoffs or not self.spreads:
            raise InputError("CanonicalParams: n_directions, n_rolls >= 1 and non-empty standoffs/spreads needed")
        if any(not (math.isfinite(s) and s >= 0) for s in self.standoffs):
            raise InputError(f"CanonicalParams.standoffs: must be finite and >= 0 m, got {self.standoffs}")
        if any(not (0 <= s <= math.pi) for s in self.spreads):
            raise InputError(f"CanonicalParams.spreads: must lie in [0, pi] rad, got {self.spreads}")


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` near-uniform unit vectors ``(n, 3) float64`` (golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _surface_hits(mesh: trimesh.Trimesh, centre: np.ndarray, dirs: np.ndarray, field) -> np.ndarray:
    """First surface point along each ray from outside towards ``centre`` -> ``(n, 3)``."""
    far = float(np.linalg.norm(mesh.bounds - centre, axis=1).max()) * 2.0 + 0.05
    origins = centre + dirs * far
    hits = np.full((len(dirs), 3), np.nan)
    try:
        loc, ray, _ = mesh.ray.intersects_location(origins, -dirs, multiple_hits=True)
        if len(ray):
            d = np.linalg.norm(loc - origins[ray], axis=1)
            order = np.lexsort((d, ray))
            first = np.ones(len(order), bool)
            first[1:] = ray[order][1:] != ray[order][:-1]
            sel = order[first]
            hits[ray[sel]] = loc[sel]
    except Exception as exc:  # noqa: BLE001 - fall back to the field below
        log.debug("ray casting failed (%s); using the distance field", exc)
    miss = np.flatnonzero(np.isnan(hits[:, 0]))
    if len(miss):  # nearest approach of the ray to the surface, sampled every 1 mm
        t = np.arange(0.0, far, 1e-3)
        p = origins[miss, None] - dirs[miss, None] * t[None, :, None]
        sd = np.abs(field.signed_distance(p.reshape(-1, 3))).reshape(len(miss), len(t))
        hits[miss] = p[np.arange(len(miss)), np.argmin(sd, axis=1)]
    return hits


def approach_poses(mesh: trimesh.Trimesh, params: CanonicalParams, field=None,
                   centre: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The candidate start poses of :mod:`this module <ddgc_bench.grasps.canonical>`.

    Returns ``poses (n, 4, 4)`` object_T_hand, ``approach (n, 3)``, ``roll (n,)``,
    ``standoff (n,)``, ``spread (n,)`` (order: direction, roll, standoff, spread; last fastest).
    """
    params.check()
    centre = np.asarray(mesh.center_mass if centre is None else centre, dtype=np.float64)
    dirs = fibonacci_sphere(params.n_directions)
    if field is None:
        field = object_field(mesh, params.sdf_resolution)
    hits = _surface_hits(mesh, centre, dirs, field)
    rolls = 2 * math.pi * np.arange(params.n_rolls) / params.n_rolls
    D, Rl, S, Sp = np.meshgrid(np.arange(params.n_directions), np.arange(params.n_rolls),
                               np.arange(len(params.standoffs)), np.arange(len(params.spreads)),
                               indexing="ij")
    D, Rl, S, Sp = D.ravel(), Rl.ravel(), S.ravel(), Sp.ravel()
    standoff = np.asarray(params.standoffs, dtype=np.float64)[S]
    approach = -dirs[D]
    roll = rolls[Rl]
    poses = np.tile(np.eye(4), (len(D), 1, 1))
    poses[:, :3, :3] = approach_frames(approach, roll)
    poses[:, :3, 3] = hits[D] + dirs[D] * standoff[:, None]
    return {"poses": poses, "approach": approach, "roll": roll, "standoff": standoff,
            "spread": np.asarray(params.spreads, dtype=np.float64)[Sp]}


def _mesh_and_key(obj) -> tuple[trimesh.Trimesh, str, str | None, float]:
    from ddgc_bench.objects import cache as obj_cache

    if isinstance(obj, trimesh.Trimesh):
        mesh = obj
        key = obj_cache.mesh_content_key(mesh)
        return mesh, key, None, float(np.linalg.norm(mesh.vertices - mesh.center_mass, axis=1).max())
    if hasattr(obj, "mesh") and hasattr(obj, "content_key"):
        mesh = obj.mesh()
        return mesh, obj.content_key, getattr(obj, "id", None), float(
            np.linalg.norm(mesh.vertices - mesh.center_mass, axis=1).max())
    raise InputError(f"obj: expected an ObjectRecord or a trimesh.Trimesh, got {type(obj).__name__}")


def _cache_key(content_key: str, params: CanonicalParams, tol: Tolerances, quality: QualityConfig) -> str:
    text = json.dumps({"kind": "canonical-grasps", "mesh": content_key, "params": asdict(params),
                       "hand": hand_asset_hash(), "tolerances": asdict(tol),
                       "quality": asdict(quality), "schema": CANONICAL_SCHEMA}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def canonical_key(obj, params: CanonicalParams = CanonicalParams(),
                  tolerances: Tolerances = DEFAULT_TOLERANCES,
                  quality: QualityConfig = DEFAULT_QUALITY) -> str:
    """The content key of the canonical grasps of ``obj``: sha256 of the mesh content key, the
    sampling parameters, the hand asset hash, the tolerances, the quality settings and
    :data:`CANONICAL_SCHEMA` (equal keys, equal grasps; the cache and datasets name files by it)."""
    key = obj.content_key if hasattr(obj, "content_key") else _mesh_and_key(obj)[1]
    return _cache_key(key, params, tolerances, quality)


def canonical_cache_path(obj, params: CanonicalParams = CanonicalParams(),
                         tolerances: Tolerances = DEFAULT_TOLERANCES,
                         quality: QualityConfig = DEFAULT_QUALITY) -> Path:
    """Where the canonical grasps of ``obj`` are (or will be) cached."""
    _, key, _, _ = _mesh_and_key(obj)
    k = _cache_key(key, params, tolerances, quality)
    return cache_dir() / "grasps" / k[:2] / f"{k}.npz"


def _generate(mesh, content_key, object_id, max_radius, params, tol, quality) -> GraspSet:
    field = object_field(mesh, params.sdf_resolution, content_key)
    com = np.asarray(mesh.center_mass, dtype=np.float64)
    cand = approach_poses(mesh, params, field, com)
    ev = evaluate_grasps(cand["poses"], cand["spread"], ObjectGeometry(mesh, field, max_radius, com),
                         tolerances=tol, quality=quality, volume=True, batch=params.batch)
    start = ev.start_collision
    meta = {"object_id": object_id, "content_key": content_key, "params": asdict(params),
            "hand_asset_hash": hand_asset_hash(), "schema": CANONICAL_SCHEMA,
            "com": com.tolist(), "max_radius": max_radius,
            "quality": asdict(quality), "tolerances": asdict(tol)}
    return GraspSet.create(cand["poses"], ev.dofs, ev.joints, ev.epsilon, ev.volume, ~start,
                           cand["approach"], cand["roll"], cand["standoff"], cand["spread"],
                           frame="object",
                           extra={"start_collision": start, "n_contacts": ev.contacts.counts(len(ev)),
                                  "link_contact": ev.link_contact, "cycles": ev.cycles,
                                  "reason": np.array([str(x) for x in ev.reasons])},
                           meta=meta)


def load_or_generate(obj, params: CanonicalParams = CanonicalParams(), *,
                     tolerances: Tolerances = DEFAULT_TOLERANCES,
                     quality: QualityConfig = DEFAULT_QUALITY,
                     use_cache: bool = True) -> tuple[GraspSet, bool]:
    """Canonical grasps of ``obj`` (ObjectRecord or watertight trimesh, object frame) and whether
    they came from the cache."""
    params.check()
    mesh, content_key, object_id, max_radius = _mesh_and_key(obj)
    key = _cache_key(content_key, params, tolerances, quality)
    path = cache_dir() / "grasps" / key[:2] / f"{key}.npz"
    if use_cache and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as data:
                gs = GraspSet.from_dict({k: data[k] for k in data.files})
            if object_id is not None and gs.meta.get("object_id") != object_id:
                gs = replace(gs, meta={**gs.meta, "object_id": object_id})
            return gs, True
        except Exception as exc:  # noqa: BLE001 - a broken cache entry is rebuilt
            log.warning("canonical grasp cache %s unreadable (%s); regenerating", path, exc)
    gs = _generate(mesh, content_key, object_id, max_radius, params, tolerances, quality)
    if use_cache:
        buf = io.BytesIO()
        np.savez(buf, **gs.to_dict())
        with atomic_path(path) as tmp:
            tmp.write_bytes(buf.getvalue())
    return gs, False


def canonical_grasps(obj, params: CanonicalParams = CanonicalParams(), *,
                     tolerances: Tolerances = DEFAULT_TOLERANCES,
                     quality: QualityConfig = DEFAULT_QUALITY, use_cache: bool = True) -> GraspSet:
    """The canonical :class:`GraspSet` of ``obj`` (object frame; see the module notes)."""
    return load_or_generate(obj, params, tolerances=tolerances, quality=quality, use_cache=use_cache)[0]
