"""Exact nearest triangle of a point: a bounding-volume hierarchy over a mesh's faces (numba).

:class:`TriangleBVH` answers, for each query point, the nearest face of the mesh, the distance
to it and the closest point on it, exactly (float64; branch and bound over axis-aligned boxes:
a box is opened only while its distance is not above the best distance found, so no face is
missed). An optional per-point upper bound on the distance (a certified one, e.g. from a
Lipschitz bound of a distance grid) prunes the search from the start.

It also gives the side of the surface a point is on, from the angle-weighted pseudo-normal of
the closest feature (Bærentzen & Aanæs 2005): the face normal when the closest point is inside a
face, the sum of the two face normals at an edge, the angle-weighted sum of the face normals
around a vertex. For a watertight, consistently wound mesh, (p − closest) · pseudo-normal is
positive outside and negative inside, also where the nearest face's own normal says otherwise
(sharp edges and vertices).

Without numba the same kernels run as plain Python (slow; the same numbers).
"""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.geometry.triangles import _pair, face_table
from ddgc_bench.jit import jit

__all__ = ["TriangleBVH", "pseudo_normals"]

_LEAF = 4
_STACK = 128


def pseudo_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angle-weighted pseudo-normals of a mesh's features, per face: ``vertices (V, 3)``,
    ``faces (F, 3) int`` -> ``vertex (F, 3, 3)`` (the pseudo-normal of each face's corners a, b,
    c) and ``edge (F, 3, 3)`` (of its edges ab, ac, bc: the sum of the normals of the faces
    sharing it). Not normalised (only their direction is used)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    t = v[f]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    ln = np.linalg.norm(n, axis=1)
    n = n / np.where(ln > 0, ln, 1.0)[:, None]
    vn = np.zeros((len(v), 3))
    for k in range(3):
        u = t[:, (k + 1) % 3] - t[:, k]
        w = t[:, (k + 2) % 3] - t[:, k]
        cos = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1),
                                                         1e-300)
        np.add.at(vn, f[:, k], np.arccos(np.clip(cos, -1.0, 1.0))[:, None] * n)
    pairs = [(0, 1), (0, 2), (1, 2)]
    e = np.stack([np.sort(f[:, list(p)], axis=1) for p in pairs], axis=1).reshape(-1, 2)
    _, inv = np.unique(e, axis=0, return_inverse=True)
    en = np.zeros((inv.max() + 1, 3))
    np.add.at(en, inv.reshape(-1), np.repeat(n, 3, axis=0))
    return np.ascontiguousarray(vn[f]), np.ascontiguousarray(en[inv.reshape(-1, 3)])


@jit
def _build(lo, hi, cen, leaf):
    """Nodes of a median-split tree over boxes ``lo, hi (F, 3)`` with centres ``cen (F, 3)``:
    returns node lo, hi ``(N, 3)``, child ``(N,)`` (first child; −1 for a leaf; the second child
    is child + 1), start, count ``(N,)`` (leaves: their faces in ``order``) and ``order (F,)``."""
    F = lo.shape[0]
    cap = 2 * F + 1
    nlo, nhi = np.empty((cap, 3)), np.empty((cap, 3))
    child = np.full(cap, -1, np.int64)
    start, count = np.zeros(cap, np.int64), np.zeros(cap, np.int64)
    order = np.arange(F)
    stack = np.empty((cap, 2), np.int64)
    stack[0, 0], stack[0, 1] = 0, F
    node_of = np.empty(cap, np.int64)
    node_of[0] = 0
    n_nodes, top = 1, 1
    while top > 0:
        top -= 1
        s, e, nd = stack[top, 0], stack[top, 1], node_of[top]
        for a in range(3):
            nlo[nd, a], nhi[nd, a] = np.inf, -np.inf
        clo, chi = np.full(3, np.inf), np.full(3, -np.inf)
        for j in range(s, e):
            f = order[j]
            for a in range(3):
                nlo[nd, a] = min(nlo[nd, a], lo[f, a])
                nhi[nd, a] = max(nhi[nd, a], hi[f, a])
                clo[a] = min(clo[a], cen[f, a])
                chi[a] = max(chi[a], cen[f, a])
        if e - s <= leaf:
            start[nd], count[nd] = s, e - s
            continue
        ax = 0
        for a in range(1, 3):
            if chi[a] - clo[a] > chi[ax] - clo[ax]:
                ax = a
        seg = order[s:e].copy()
        srt = np.argsort(cen[seg, ax], kind="mergesort")
        order[s:e] = seg[srt]
        mid = s + (e - s) // 2
        child[nd] = n_nodes
        for c, (cs, ce) in enumerate(((s, mid), (mid, e))):
            stack[top, 0], stack[top, 1] = cs, ce
            node_of[top] = n_nodes + c
            top += 1
        n_nodes += 2
    return nlo[:n_nodes].copy(), nhi[:n_nodes].copy(), child[:n_nodes].copy(), start[:n_nodes].copy(), \
        count[:n_nodes].copy(), order


@jit
def _box_d2(px, py, pz, nlo, nhi, k):
    dx = max(nlo[k, 0] - px, 0.0, px - nhi[k, 0])
    dy = max(nlo[k, 1] - py, 0.0, py - nhi[k, 1])
    dz = max(nlo[k, 2] - pz, 0.0, pz - nhi[k, 2])
    return dx * dx + dy * dy + dz * dz


@jit
def bvh_nearest_one(px, py, pz, bound2, nlo, nhi, child, start, count, order, T, stack):
    """Nearest face of one point: ``(face, squared distance)``; faces farther than
    ``sqrt(bound2)`` are not searched (face −1 when none is within it). ``stack (S,)`` scratch."""
    best, bf = bound2, -1
    top = 0
    if _box_d2(px, py, pz, nlo, nhi, 0) <= best:
        stack[0] = 0
        top = 1
    while top > 0:
        top -= 1
        k = stack[top]
        if _box_d2(px, py, pz, nlo, nhi, k) > best:
            continue
        c = child[k]
        if c < 0:
            for j in range(start[k], start[k] + count[k]):
                f = order[j]
                dd, _ = _pair(px, py, pz, T, f)
                if dd < best or (bf < 0 and dd <= best):
                    best, bf = dd, f
            continue
        d0 = _box_d2(px, py, pz, nlo, nhi, c)
        d1 = _box_d2(px, py, pz, nlo, nhi, c + 1)
        near, far, dn, df = (c, c + 1, d0, d1) if d0 <= d1 else (c + 1, c, d1, d0)
        if df <= best:
            stack[top] = far
            top += 1
        if dn <= best:
            stack[top] = near
            top += 1
    return bf, best


@jit
def _edge_dots(wx, wy, wz, e0x, e0y, e0z, e1x, e1y, e1z):
    """``(e0 · w, e1 · w)``."""
    return e0x * wx + e0y * wy + e0z * wz, e1x * wx + e1y * wy + e1z * wz


@jit
def _vertex_or_edge(da, da_o, dv, dv_o, vertex, edge):
    """Ericson's tests at the vertex v = a + e of a triangle and on its edge a→v (e one edge from
    a, o the other): da, da_o are ``e · (p − a)``, ``o · (p − a)`` and dv, dv_o the same of
    ``p − v``. Returns ``(feature, t, numerator)``: ``vertex`` with t = 1 in the vertex's region,
    ``edge`` with the edge parameter t in the edge's, else 0; numerator is the barycentric one
    the face test needs (vc for v = b, vb for v = c)."""
    if dv >= 0.0 and dv_o <= dv:
        return vertex, 1.0, 0.0
    numerator = da * dv_o - dv * da_o
    if numerator <= 0.0 and da >= 0.0 and dv <= 0.0:
        return edge, da / (da - dv), numerator
    return 0, 0.0, numerator


@jit
def closest_feature(px, py, pz, T, f):
    """Closest point ``(x, y, z)`` of face ``f`` (a :func:`face_table` column) to a point and its
    feature: 0 the face's interior, 1–3 vertex a, b, c, 4–6 edge ab, ac, bc (Ericson's regions)."""
    ax, ay, az = T[0, f], T[1, f], T[2, f]
    e0x, e0y, e0z = T[3, f], T[4, f], T[5, f]
    e1x, e1y, e1z = T[6, f], T[7, f], T[8, f]
    apx, apy, apz = px - ax, py - ay, pz - az
    d1, d2 = _edge_dots(apx, apy, apz, e0x, e0y, e0z, e1x, e1y, e1z)
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 1
    d3, d4 = _edge_dots(apx - e0x, apy - e0y, apz - e0z, e0x, e0y, e0z, e1x, e1y, e1z)  # p − b
    feature, t, vc = _vertex_or_edge(d1, d2, d3, d4, 2, 4)  # vertex b, edge ab
    if feature:
        return ax + t * e0x, ay + t * e0y, az + t * e0z, feature
    d5, d6 = _edge_dots(apx - e1x, apy - e1y, apz - e1z, e0x, e0y, e0z, e1x, e1y, e1z)  # p − c
    feature, t, vb = _vertex_or_edge(d2, d1, d6, d5, 3, 5)  # vertex c, edge ac
    if feature:
        return ax + t * e1x, ay + t * e1y, az + t * e1z, feature
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        bx, by, bz = ax + e0x, ay + e0y, az + e0z
        return bx + t * (e1x - e0x), by + t * (e1y - e0y), bz + t * (e1z - e0z), 6
    den = va + vb + vc
    if den == 0.0:  # a degenerate face: its nearest vertex
        return ax, ay, az, 1
    v, w = vb / den, vc / den
    return ax + v * e0x + w * e1x, ay + v * e0y + w * e1y, az + v * e0z + w * e1z, 0


@jit
def closest_side(px, py, pz, T, VN, EN, f):
    """The closest point ``(x, y, z)`` of face f to a point and the side of the surface the point
    is on (+1 outside, −1 inside) by the closest feature's pseudo-normal (the face normal, or
    the vertex or edge pseudo-normal ``VN``, ``EN`` of :func:`pseudo_normals`)."""
    cx, cy, cz, feat = closest_feature(px, py, pz, T, f)
    if feat == 0:
        nx, ny, nz = T[9, f], T[10, f], T[11, f]
    elif feat <= 3:
        nx, ny, nz = VN[f, feat - 1, 0], VN[f, feat - 1, 1], VN[f, feat - 1, 2]
    else:
        nx, ny, nz = EN[f, feat - 4, 0], EN[f, feat - 4, 1], EN[f, feat - 4, 2]
    return cx, cy, cz, 1.0 if (px - cx) * nx + (py - cy) * ny + (pz - cz) * nz >= 0.0 else -1.0


@jit
def _nearest_kernel(P, bound, nlo, nhi, child, start, count, order, T, VN, EN, dist, face, closest, side):
    stack = np.empty(_STACK, np.int64)
    for i in range(P.shape[0]):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        f, dd = bvh_nearest_one(px, py, pz, bound[i], nlo, nhi, child, start, count, order, T, stack)
        if f < 0:  # nothing within the bound (it was not one): search everything
            f, dd = bvh_nearest_one(px, py, pz, np.inf, nlo, nhi, child, start, count, order, T, stack)
        cx, cy, cz, side[i] = closest_side(px, py, pz, T, VN, EN, f)
        dist[i] = math.sqrt(dd)
        face[i] = f
        closest[i, 0], closest[i, 1], closest[i, 2] = cx, cy, cz


class TriangleBVH:
    """A box hierarchy over the faces of a mesh (``vertices (V, 3)``, ``faces (F, 3) int``), with
    the faces' :func:`face_table` and :func:`pseudo_normals`."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(f) == 0:
            raise ValueError("faces: a triangle hierarchy needs at least one face")
        tri = v[f]
        self.table = face_table(tri)
        self.vertex_normals, self.edge_normals = pseudo_normals(v, f)
        lo, hi = np.ascontiguousarray(tri.min(axis=1)), np.ascontiguousarray(tri.max(axis=1))
        self.nodes = _build(lo, hi, np.ascontiguousarray(tri.mean(axis=1)), _LEAF)

    @classmethod
    def from_mesh(cls, mesh) -> "TriangleBVH":
        return cls(mesh.vertices, mesh.faces)

    def nearest(self, points: np.ndarray, bound: np.ndarray | None = None):
        """Nearest face of each of ``points (n, 3)``: ``distance (n,)``, ``face (n,) int64``,
        ``closest point (n, 3)`` and ``side (n,)`` (+1 outside, −1 inside, by the closest
        feature's pseudo-normal). ``bound (n,)``: optional upper bounds on the distances (faces
        beyond them are not searched; where no face is within a bound, all are)."""
        P = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        n = len(P)
        b2 = np.full(n, np.inf) if bound is None else np.square(np.asarray(bound, dtype=np.float64).reshape(n))
        dist, face = np.empty(n), np.empty(n, np.int64)
        closest, side = np.empty((n, 3)), np.empty(n)
        if n:
            _nearest_kernel(P, b2, *self.nodes, self.table, self.vertex_normals, self.edge_normals,
                            dist, face, closest, side)
        return dist, face, closest, side
