"""Generalised winding numbers of closed triangle meshes (an exact inside test, for validation).

The winding number of a point p with respect to a closed, consistently wound mesh is the sum of
the signed solid angles its triangles subtend at p, over 4π (Van Oosterom & Strackee's formula):
1 inside, 0 outside, and robust where ray parity is not (grazing rays, shared edges). It costs
O(points × faces), so it is for tests and accuracy checks, not for the harness's queries.
"""

from __future__ import annotations

import numpy as np

__all__ = ["winding_numbers", "exact_signed_distance"]

_CHUNK = 4_000_000  #: point–face pairs per chunk


def winding_numbers(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Winding number of each point: ``triangles (F, 3, 3)``, ``points (n, 3)`` -> ``(n,)``."""
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.empty(len(p))
    step = max(1, _CHUNK // max(len(tri), 1))
    for i in range(0, len(p), step):
        q = p[i:i + step, None, None, :]
        a, b, c = (tri[None, :, k, :] - q[:, :, 0, :] for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        num = np.einsum("...i,...i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("...i,...i", a, b) * lc + np.einsum("...i,...i", b, c) * la
               + np.einsum("...i,...i", c, a) * lb)
        out[i:i + step] = np.arctan2(num, den).sum(axis=1) / (2.0 * np.pi)
    return out


def exact_signed_distance(mesh, points: np.ndarray) -> np.ndarray:
    """Exact signed distance to a watertight trimesh (negative inside), by brute force: the
    smallest point–triangle distance over every face (:func:`closest_point_on_triangles`) and
    the winding number's sign (> 0.5: inside). ``points (n, 3)`` -> ``(n,)``. (trimesh's
    ``proximity.closest_point`` is not used: it misses the nearest face by up to 0.04 mm on
    GraspIt!'s flask.)"""
    from ddgc_bench.geometry.triangles import closest_point_on_triangles

    tri = np.asarray(mesh.triangles, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    dist = np.empty(len(p))
    step = max(1, _CHUNK // 4 // max(len(tri), 1))
    for i in range(0, len(p), step):
        q = np.repeat(p[i:i + step], len(tri), axis=0)
        c = closest_point_on_triangles(q, np.tile(tri, (len(q) // len(tri), 1, 1)))
        dist[i:i + step] = np.linalg.norm(q - c, axis=1).reshape(-1, len(tri)).min(axis=1)
    inside = winding_numbers(tri, p) > 0.5
    return np.where(inside, -dist, dist)
