"""Exact interpenetration volumes between watertight meshes (manifold3d booleans).

Volumes are exact up to floating point: manifold3d computes the boolean intersection of the two
closed triangle meshes exactly on their float64 vertices (``Mesh64``) and the volume of the
resulting closed mesh by the divergence theorem. No voxels, no sampling. Results are in m³ for
inputs in metres; the report edge converts to cm³ (× 1e6).

Inputs must be watertight, consistently oriented triangle meshes (``trimesh.Trimesh``); anything
manifold3d rejects raises :class:`~ddgc_bench.errors.MeshError` naming the argument.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Sequence

import manifold3d
import numpy as np
import trimesh

from ddgc_bench.errors import MeshError

log = logging.getLogger(__name__)


_MANIFOLD_ERRORS = tuple(e for e in (getattr(manifold3d, "ManifoldError", None),) if e is not None) or ()


def to_manifold(mesh: trimesh.Trimesh, name: str = "mesh") -> manifold3d.Manifold:
    """Convert a watertight trimesh to a manifold3d solid (float64 vertices)."""
    if isinstance(mesh, manifold3d.Manifold):
        return mesh
    v = np.ascontiguousarray(np.asarray(mesh.vertices, dtype=np.float64))
    f = np.ascontiguousarray(np.asarray(mesh.faces, dtype=np.uint64))
    if len(f) == 0:
        return manifold3d.Manifold()
    if not np.isfinite(v).all():
        raise MeshError(f"{name}: vertices contain NaN or inf")
    try:
        solid = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=v, tri_verts=f))
        status = solid.status().name if solid.status() != manifold3d.Error.NoError else None
    except _MANIFOLD_ERRORS as exc:  # manifold3d >= 4 raises where older versions set a status
        status = str(exc) or type(exc).__name__
    if status is not None:
        raise MeshError(f"{name}: not a watertight, oriented triangle mesh ({status}); "
                        "repair it (e.g. trimesh.repair / manifold) first")
    return solid


def _volume(solid: manifold3d.Manifold) -> float:
    return 0.0 if solid.is_empty() else max(float(solid.volume()), 0.0)


def intersection_volume(mesh_a, mesh_b) -> float:
    """Volume (m³) of the intersection of two watertight meshes; 0.0 when they do not overlap."""
    a = to_manifold(mesh_a, "mesh_a")
    b = to_manifold(mesh_b, "mesh_b")
    return _volume(a ^ b)


def volume_below_plane(mesh, height: float = 0.0) -> float:
    """Volume (m³) of the part of a watertight mesh below the plane z = height (half-space clip)."""
    solid = to_manifold(mesh, "mesh")
    return _volume(solid.trim_by_plane((0.0, 0.0, -1.0), -float(height)))


@dataclass(frozen=True)
class Interpenetration:
    """Hand interpenetration volumes in m³: ``objects (n_obj,) float64`` and ``table`` (float,
    0.0 when no table was given)."""

    objects: np.ndarray
    table: float


def _bounds(mesh) -> np.ndarray:
    """``(2, 3)`` axis-aligned bounds of a trimesh or manifold3d solid."""
    if isinstance(mesh, manifold3d.Manifold):
        b = np.asarray(mesh.bounding_box(), dtype=np.float64)
        return b.reshape(2, 3)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    return np.stack([v.min(axis=0), v.max(axis=0)]) if len(v) else np.array([[np.inf] * 3, [-np.inf] * 3])


def hand_interpenetration(link_meshes_posed: Sequence[trimesh.Trimesh],
                          object_meshes: Sequence,
                          table_height: float | None = 0.0) -> Interpenetration:
    """Intersection volume between the posed hand and each object, and below the table.

    link_meshes_posed: watertight link meshes already in the world frame. They are united first,
    so regions where links overlap each other are counted once.
    object_meshes: watertight object meshes in the world frame (trimesh, or solids already made
    by :func:`to_manifold`, which a caller scoring many hands against the same objects makes
    once).
    table_height: the table is the half-space z <= table_height; None for no table.

    Only the links whose bounding boxes reach an object (or below the table) are united for it:
    a link whose box misses the object's adds nothing to the intersection. The united hand of the
    same links is reused between objects.
    """
    lb = np.array([_bounds(m) for m in link_meshes_posed]).reshape(-1, 2, 3)
    solids: dict[int, manifold3d.Manifold] = {}
    unions: dict[tuple, manifold3d.Manifold] = {}

    def hand_of(links: tuple) -> manifold3d.Manifold:
        if links not in unions:
            for i in links:
                if i not in solids:
                    solids[i] = to_manifold(link_meshes_posed[i], f"link_meshes_posed[{i}]")
            parts = [solids[i] for i in links]
            unions[links] = (parts[0] if len(parts) == 1
                             else manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add))
        return unions[links]

    vols = np.zeros(len(object_meshes))
    for i, m in enumerate(object_meshes):
        ob = _bounds(m)
        links = tuple(int(j) for j in np.flatnonzero(((lb[:, 0] <= ob[1]) & (lb[:, 1] >= ob[0])).all(axis=1)))
        if links:
            vols[i] = _volume(hand_of(links) ^ to_manifold(m, f"object_meshes[{i}]"))
    table = 0.0
    if table_height is not None:
        links = tuple(int(j) for j in np.flatnonzero(lb[:, 0, 2] <= float(table_height)))
        if links:
            table = _volume(hand_of(links).trim_by_plane((0.0, 0.0, -1.0), -float(table_height)))
    return Interpenetration(objects=vols, table=table)
