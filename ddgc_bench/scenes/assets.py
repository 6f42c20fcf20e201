"""Per-object data that scene generation reuses: convex hull (placement and physics) and the
render mesh (split at sharp edges for flat shading, with normals and, when the object has its own
textured visual mesh, its UVs).

Everything is derived deterministically from the sanitised mesh and memoised per process by the
object's content key (a few MB for a set of a few hundred objects).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import fcl
import numpy as np
import trimesh

from ddgc_bench.errors import MeshError
from ddgc_bench.objects import ObjectRecord

log = logging.getLogger(__name__)

#: Faces meeting at more than this angle get separate vertices (crisp edges in the render).
SHARP_EDGE_RAD = np.deg2rad(30.0)


@dataclass(frozen=True)
class ObjectAssets:
    """Derived geometry of one object (object frame = sanitised mesh frame, COM at the origin).

    hull_vertices: ``(H, 3) float64`` convex hull vertices; hull_faces ``(G, 3) int64``.
    hull_geom: ``fcl.Convex`` of the hull (placement clearance checks by GJK: a solid, so an
        object inside another's hull counts as a collision).
    volume: m³ of the mesh (masses are density × volume).
    vis_vertices ``(V, 3)``, vis_faces ``(F, 3)``, vis_normals ``(V, 3)``: the render mesh.
    vis_uvs: ``(V, 2)`` in [0, 1] when the object has its own textured visual mesh, else None.
    texture: the object's own texture image, or None.
    """

    content_key: str
    hull_vertices: np.ndarray
    hull_faces: np.ndarray
    hull_faces_fcl: np.ndarray
    hull_geom: fcl.Convex
    volume: float
    vis_vertices: np.ndarray
    vis_faces: np.ndarray
    vis_normals: np.ndarray
    vis_uvs: np.ndarray | None
    texture: Path | None


_MEMO: dict[tuple[str, str | None, str | None], ObjectAssets] = {}
_MEMO_MAX = 2048


def _render_mesh(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    shaded = trimesh.graph.smooth_shade(mesh, angle=SHARP_EDGE_RAD)
    v = np.asarray(shaded.vertices, np.float64)
    f = np.asarray(shaded.faces, np.int64)
    n = np.asarray(shaded.vertex_normals, np.float64)
    return v, f, n


def _visual_mesh(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The textured visual mesh at ``path`` (same frame as the object), or None when unusable."""
    try:
        vis = trimesh.load(str(path), force="mesh", process=False)
        uv = getattr(vis.visual, "uv", None)
        if uv is None or len(uv) != len(vis.vertices):
            raise ValueError("no per-vertex UVs")
        uv = np.asarray(uv, np.float64)
        # image-space v grows downwards in TinyRenderer; keep UVs in [0, 1] (no wrap there)
        uv = np.stack([np.mod(uv[:, 0], 1.0), 1.0 - np.mod(uv[:, 1], 1.0)], axis=1)
        return (np.asarray(vis.vertices, np.float64), np.asarray(vis.faces, np.int64),
                np.asarray(vis.vertex_normals, np.float64), uv)
    except Exception as exc:  # noqa: BLE001 - the textured visual is optional; fall back
        log.warning("%s: textured visual mesh unusable (%s); using the collision mesh", path, exc)
        return None


def object_assets(record: ObjectRecord) -> ObjectAssets:
    """The :class:`ObjectAssets` of ``record`` (memoised per process by content key)."""
    key = (record.content_key, str(record.visual_path) if record.visual_path else None,
           str(record.texture) if record.texture else None)
    hit = _MEMO.get(key)
    if hit is not None:
        return hit
    mesh = record.mesh()
    if len(mesh.faces) == 0:
        raise MeshError(f"object {record.id}: empty mesh; cannot place it in a scene")
    hull = mesh.convex_hull
    hv = np.asarray(hull.vertices, np.float64)
    hf = np.asarray(hull.faces, np.int64)
    hf_fcl = np.ascontiguousarray(np.hstack([np.full((len(hf), 1), 3), hf]).ravel(), np.int32)
    geom = fcl.Convex(hv, len(hf), hf_fcl)
    vis = None
    if record.visual_path is not None and record.texture is not None:
        vis = _visual_mesh(Path(record.visual_path))
    if vis is None:
        v, f, n = _render_mesh(mesh)
        uvs = None
    else:
        v, f, n, uvs = vis
    assets = ObjectAssets(record.content_key, hv, hf, hf_fcl, geom, float(abs(mesh.volume)), v, f, n, uvs,
                          Path(record.texture) if record.texture else None)
    if len(_MEMO) >= _MEMO_MAX:
        _MEMO.pop(next(iter(_MEMO)))
    _MEMO[key] = assets
    return assets
