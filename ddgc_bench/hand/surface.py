"""Link surface data derived from the packaged link meshes: area-weighted surface samples,
contact candidates on the grasping side (chosen by geometry), and python-fcl collision geometry.

All quantities are in the link body frame (the GraspIt! link frame of :mod:`ddgc_bench.hand.meshgen`),
in metres. Arrays per link: points ``(P, 3) float64``, outward unit normals ``(P, 3) float64``,
area weights ``(P,) float64`` (m²; they sum to the link's surface area).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import fcl
import numpy as np
import trimesh

from ddgc_bench.errors import InputError, unknown_name_error
from ddgc_bench.hand.meshgen import LINK_NAMES, load_link_mesh

__all__ = [
    "Samples",
    "ContactRegion",
    "CONTACT_REGIONS",
    "sample_mesh_surface",
    "link_surface_samples",
    "select_contact_candidates",
    "contact_candidates",
    "fcl_link_geometry",
    "fcl_collision_object",
]

#: ``(points (P, 3), normals (P, 3), area_weights (P,))`` for one link.
Samples = tuple[np.ndarray, np.ndarray, np.ndarray]

_MM = 1.0e-3


@dataclass(frozen=True)
class ContactRegion:
    """The grasping side of one link, as a geometric rule (link frame).

    A surface sample is a contact candidate when its outward normal lies within ``max_angle``
    (rad) of ``direction`` (unit, link frame) and its position lies inside the box ``lo..hi`` (m).
    """

    direction: tuple[float, float, float]
    max_angle: float
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


_INF = math.inf
#: Grasping-side rules per link (``None``: the link has no candidates).
#:
#: * ``proximal``: the inner face, normal within 30° of link +y (GraspIt!'s proximal virtual-contact
#:   normal is (0.0459, 0.9989, 0)), between the two joint drums (-56 mm ≤ x ≤ -10 mm), y ≥ 8 mm.
#: * ``distal``: the inner pad and the pad side of the fingertip, normal within 45° of link +y,
#:   beyond the fork (x ≥ 10 mm), y ≥ 4 mm.
#: * ``palm``: the palm face, normal within 20° of palm +z and |z| ≤ 1.5 mm (the face is at z = 0;
#:   this leaves out the thumb clevis, whose top rises to +12 mm).
#: * ``knuckle``: none (GraspIt!'s 16 virtual contacts use no knuckle contact either).
CONTACT_REGIONS: dict[str, ContactRegion | None] = {
    "palm": ContactRegion(
        (0.0, 0.0, 1.0), math.radians(20.0), (-_INF, -_INF, -1.5 * _MM), (_INF, _INF, 1.5 * _MM)
    ),
    "knuckle": None,
    "proximal": ContactRegion(
        (0.0, 1.0, 0.0), math.radians(30.0), (-56 * _MM, 8 * _MM, -_INF), (-10 * _MM, _INF, _INF)
    ),
    "distal": ContactRegion(
        (0.0, 1.0, 0.0), math.radians(45.0), (10 * _MM, 4 * _MM, -_INF), (_INF, _INF, _INF)
    ),
}


def _check_link(name: str) -> None:
    if name not in LINK_NAMES:
        raise unknown_name_error("hand link", name, LINK_NAMES)


def sample_mesh_surface(mesh: trimesh.Trimesh, n: int, seed: int) -> Samples:
    """Draw ``n`` area-uniform points on ``mesh`` with their face normals and area weights.

    Returns points ``(n, 3)``, normals ``(n, 3)``, weights ``(n,)`` (each = area / n, so they sum
    to the surface area). Deterministic for a given ``(mesh, n, seed)``.
    """
    if n < 1:
        raise InputError(f"number of surface samples must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    tri = mesh.triangles  # (F, 3, 3)
    areas = mesh.area_faces
    cdf = np.cumsum(areas)
    face = np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right"), len(areas) - 1)
    u, v = rng.random(n), rng.random(n)
    su = np.sqrt(u)
    b0, b1, b2 = 1.0 - su, su * (1.0 - v), su * v
    t = tri[face]
    points = b0[:, None] * t[:, 0] + b1[:, None] * t[:, 1] + b2[:, None] * t[:, 2]
    normals = np.array(mesh.face_normals[face], dtype=np.float64)
    weights = np.full(n, float(areas.sum()) / n)
    return points, normals, weights


@lru_cache(maxsize=32)
def _link_samples_cached(name: str, n: int, seed: int) -> Samples:
    out = sample_mesh_surface(load_link_mesh(name), n, seed + 1000 * LINK_NAMES.index(name))
    for a in out:
        a.setflags(write=False)
    return out


def link_surface_samples(
    n_per_link: int | None = 2000, density: float | None = None, seed: int = 0
) -> dict[str, Samples]:
    """Area-weighted surface samples of the packaged link meshes, link frame.

    Give either ``n_per_link`` (samples per link) or ``density`` (samples per m²; e.g. ``1e6`` is
    one per mm², the count per link is ``ceil(area · density)``); ``density`` wins when given.
    Returns ``{name: (points (P, 3), normals (P, 3), area_weights (P,))}`` for every link, seeded
    by ``seed`` (each link gets its own stream). Arrays are fresh copies.
    """
    out = {}
    for name in LINK_NAMES:
        if density is not None:
            if not density > 0:
                raise InputError(f"surface sample density must be > 0 samples/m², got {density}")
            n = max(1, math.ceil(load_link_mesh(name).area * density))
        elif n_per_link is not None:
            n = int(n_per_link)
            if n < 1:
                raise InputError(f"n_per_link must be >= 1, got {n_per_link}")
        else:
            raise InputError("link_surface_samples needs n_per_link or density")
        out[name] = tuple(a.copy() for a in _link_samples_cached(name, n, int(seed)))
    return out


def select_contact_candidates(samples: Samples, region: ContactRegion | None) -> np.ndarray:
    """Boolean mask ``(P,)`` of the samples that satisfy ``region`` (all False for ``None``)."""
    points, normals, _ = samples
    if region is None:
        return np.zeros(len(points), dtype=bool)
    cos_ok = normals @ np.asarray(region.direction, float) >= math.cos(region.max_angle)
    in_box = np.all((points >= np.asarray(region.lo)) & (points <= np.asarray(region.hi)), axis=1)
    return cos_ok & in_box


def contact_candidates(
    n_per_link: int | None = 4000,
    density: float | None = None,
    seed: int = 0,
    regions: dict[str, ContactRegion | None] | None = None,
) -> dict[str, Samples]:
    """Contact-candidate points on the grasping side of each link, chosen by geometry.

    Rule: draw the area-weighted surface samples of :func:`link_surface_samples` (same
    arguments), then keep those whose outward normal lies within the region's angle of its
    direction and whose position lies in its box, per :data:`CONTACT_REGIONS` (proximal inner face
    and distal pad: normal near link +y; palm face: normal near +z at z ≈ 0; knuckle: none).
    Selection never depends on vertex indices. The kept weights are the samples' area weights,
    so they sum to (an estimate of) the candidate area.
    Returns ``{name: (points (C, 3), normals (C, 3), area_weights (C,))}``; ``C`` may be 0.
    """
    regions = CONTACT_REGIONS if regions is None else regions
    out = {}
    for name, s in link_surface_samples(n_per_link, density, seed).items():
        mask = select_contact_candidates(s, regions.get(name))
        out[name] = tuple(a[mask] for a in s)
    return out


@lru_cache(maxsize=None)
def fcl_link_geometry(name: str) -> fcl.BVHModel:
    """python-fcl BVH of one packaged link mesh (link frame, m); built once and cached."""
    _check_link(name)
    mesh = load_link_mesh(name)
    bvh = fcl.BVHModel()
    bvh.beginModel(len(mesh.faces), len(mesh.vertices))
    bvh.addSubModel(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32))
    bvh.endModel()
    return bvh


def fcl_collision_object(name: str, pose: np.ndarray | None = None) -> fcl.CollisionObject:
    """An ``fcl.CollisionObject`` of link ``name`` at ``pose`` (``(4, 4)`` frame_T_link; identity
    when ``None``). The BVH is shared between objects of the same link."""
    geom = fcl_link_geometry(name)
    if pose is None:
        return fcl.CollisionObject(geom, fcl.Transform())
    T = np.asarray(pose, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"pose for hand link '{name}' must be a finite (4, 4) matrix, got shape {T.shape}")
    return fcl.CollisionObject(geom, fcl.Transform(T[:3, :3], T[:3, 3]))
