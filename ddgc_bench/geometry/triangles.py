"""Exact point-triangle distances, pairwise and over precomputed per-face tables (float64)."""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.geometry.nearest import knn_point
from ddgc_bench.jit import AVAILABLE as JIT, jit

__all__ = ["closest_point_on_triangles", "face_table", "triangle_distances", "nearest_faces",
           "nearest_faces_of_samples"]


def closest_point_on_triangles(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Closest point of each triangle to each point, pairwise: ``points (n, 3)``, ``triangles
    (n, 3, 3)`` -> ``(n, 3)`` (Voronoi regions of the vertices, edges and face)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    ab, ac = b - a, c - a
    dot = lambda u, v: np.einsum("ij,ij->i", u, v)  # noqa: E731
    ap, bp, cp = points - a, points - b, points - c
    d1, d2 = dot(ab, ap), dot(ac, ap)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        den = va + vb + vc
        v = np.where(den != 0, vb / den, 0.0)
        w = np.where(den != 0, vc / den, 0.0)
        out = a + ab * v[:, None] + ac * w[:, None]
        t_ab = np.where(d1 - d3 != 0, d1 / (d1 - d3), 0.0)
        t_ac = np.where(d2 - d6 != 0, d2 / (d2 - d6), 0.0)
        t_bc = np.where((d4 - d3) + (d5 - d6) != 0, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 0.0)
    cases = [  # later cases override earlier ones only where not yet decided
        ((d1 <= 0) & (d2 <= 0), a),
        ((d3 >= 0) & (d4 <= d3), b),
        ((d6 >= 0) & (d5 <= d6), c),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[:, None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[:, None]),
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + (c - b) * t_bc[:, None]),
    ]
    decided = np.zeros(len(points), bool)
    for m, q in cases:
        m = m & ~decided
        out[m] = q[m]
        decided |= m
    return out


#: Rows of a :func:`face_table`.
_FT_ROWS = 20
#: Pairs per chunk in :func:`triangle_distances` (temporaries stay in the CPU cache).
_PAIR_CHUNK = 8192


def face_table(triangles: np.ndarray) -> np.ndarray:
    """Per-face constants of :func:`triangle_distances`: ``triangles (F, 3, 3)`` ->
    ``(20, F) float64`` rows: vertex a (3), e0 = b − a (3), e1 = c − a (3), unit normal (3),
    e0·e0, e0·e1, e1·e1, det = |e0|²|e1|² − (e0·e1)² (−1 for a degenerate face), 1/|e0|², 1/|e1|²,
    1/|e2|² (e2 = c − b; 0 for a zero-length edge), |e2|²."""
    t = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    a, e0, e1 = t[:, 0], t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    n = np.cross(e0, e1)
    ln = np.linalg.norm(n, axis=1)
    n = n / np.where(ln > 0, ln, 1.0)[:, None]
    g00, g01, g11 = (e0 * e0).sum(1), (e0 * e1).sum(1), (e1 * e1).sum(1)
    g22 = g11 - 2.0 * g01 + g00
    det = g00 * g11 - g01 * g01
    det = np.where(det > 1e-30 * np.maximum(g00 * g11, 1e-300), det, -1.0)
    inv = lambda g: np.divide(1.0, g, out=np.zeros_like(g), where=g > 0)  # noqa: E731
    return np.ascontiguousarray(np.column_stack(
        [a, e0, e1, n, g00, g01, g11, det, inv(g00), inv(g11), inv(g22), g22]).T)


def _pair_distances(p: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared distance and plane offset for pairs: ``p (3, m)``, ``T (20, m)`` face-table columns."""
    wx, wy, wz = p[0] - T[0], p[1] - T[1], p[2] - T[2]
    d1 = wx * T[3] + wy * T[4] + wz * T[5]
    d2 = wx * T[6] + wy * T[7] + wz * T[8]
    s = wx * T[9] + wy * T[10] + wz * T[11]
    ww = wx * wx + wy * wy + wz * wz
    g00, g01, g11, det = T[12], T[13], T[14], T[15]
    u = g11 * d1 - g01 * d2
    v = g00 * d2 - g01 * d1
    inside = (u >= 0) & (v >= 0) & (u + v <= det)
    # outside the triangle's prism the closest point is on one of the three edge segments
    t0 = np.clip(d1 * T[16], 0.0, 1.0)
    t1 = np.clip(d2 * T[17], 0.0, 1.0)
    d3 = d2 - d1 - g01 + g00  # (p − b)·(c − b)
    t2 = np.clip(d3 * T[18], 0.0, 1.0)
    dd = np.minimum(ww - t0 * (2.0 * d1 - t0 * g00), ww - t1 * (2.0 * d2 - t1 * g11))
    dd = np.minimum(dd, ww - 2.0 * d1 + g00 - t2 * (2.0 * d3 - t2 * T[19]))
    dd = np.where(inside, s * s, dd)
    return np.maximum(dd, 0.0), s


def triangle_distances(points: np.ndarray, table: np.ndarray, faces: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Exact point–triangle distances for pairs, vectorised (float64 throughout).

    points ``(m, 3)``; table: :func:`face_table` ``(20, F)``; faces ``(m,) int``: the face of
    each pair. Returns ``squared distance (m,)`` and ``plane offset (m,)`` = (p − a)·n, the
    signed distance to the face's plane (its sign is the side of the face the point is on).
    The squared distance is the squared distance to the face plane inside the triangle's prism
    and the smallest squared distance to the three edge segments outside it.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1)
    m = len(p)
    dd, s = np.empty(m), np.empty(m)
    for i in range(0, m, _PAIR_CHUNK):
        j = min(i + _PAIR_CHUNK, m)
        dd[i:j], s[i:j] = _pair_distances(np.ascontiguousarray(p[i:j].T), table[:, f[i:j]])
    return dd, s


@jit
def _nearest_kernel(P, F, T, sd, face):
    k = F.shape[1]
    dist = np.empty(k)
    off = np.empty(k)
    for i in range(F.shape[0]):
        face[i], sd[i] = _nearest_one(P[i, 0], P[i, 1], P[i, 2], F[i], T, dist, off)


@jit
def _nearest_one(px, py, pz, cand, T, dist, off):
    """(face, signed distance) of one point among its candidate faces ``cand (K,)``;
    dist, off: ``(K,)`` scratch."""
    best = np.inf
    for j in range(len(cand)):  # pass 1: the smallest distance
        dd, off[j] = _pair(px, py, pz, T, cand[j])
        dist[j] = math.sqrt(dd)
        best = min(best, dist[j])
    lim = best * (1 + 1e-6) + 1e-12
    pick, score = -1, -np.inf
    for j in range(len(cand)):  # pass 2: among the ties, the face that faces the point most squarely
        sc = abs(off[j]) if dist[j] <= lim else -1.0
        if sc > score:
            pick, score = j, sc
    return cand[pick], (-dist[pick] if off[pick] < 0 else dist[pick])


@jit
def _sampled_kernel(P, k, origin, h, dims, start, order, pts, sample_face, neighbours, T, sd, face):
    nb = neighbours.shape[1]
    idx, d2 = np.empty(k, np.int64), np.empty(k)
    cand = np.empty(k * (1 + nb), np.int64)
    dist, off = np.empty(len(cand)), np.empty(len(cand))
    for i in range(P.shape[0]):
        knn_point(P[i, 0], P[i, 1], P[i, 2], k, origin, h, dims, start, order, pts, idx, d2)
        for j in range(k):
            cand[j] = sample_face[idx[j]]
        for j in range(k):
            for m in range(nb):
                cand[k + j * nb + m] = neighbours[cand[j], m]
        face[i], sd[i] = _nearest_one(P[i, 0], P[i, 1], P[i, 2], cand, T, dist, off)


def nearest_faces_of_samples(points: np.ndarray, table: np.ndarray, grid, k: int,
                             sample_face: np.ndarray, neighbours: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`nearest_faces` with the candidates of each point = the faces of its ``k`` nearest
    surface samples (``grid``: a :class:`~ddgc_bench.geometry.nearest.BucketGrid` of them;
    ``sample_face (S,) int``) followed by those faces' ``neighbours (F, m) int``, in one compiled
    pass (the same candidates, order and numbers as building them with ``grid.query``).
    Returns ``signed distance (n,)`` and ``face (n,) int64``."""
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(p)
    if not JIT or n == 0:
        _, nn = grid.query(p, k=k)
        base = sample_face[nn.reshape(n, k)]
        return nearest_faces(p, table, np.concatenate([base, neighbours[base].reshape(n, -1)], axis=1))
    sd, face = np.empty(n), np.empty(n, np.int64)
    _sampled_kernel(p, int(k), *grid.arrays, sample_face, neighbours, table, sd, face)
    return sd, face


@jit
def _pair(px, py, pz, T, f):
    """:func:`_pair_distances` of one pair, operation for operation (same rounding)."""
    wx, wy, wz = px - T[0, f], py - T[1, f], pz - T[2, f]
    d1 = wx * T[3, f] + wy * T[4, f] + wz * T[5, f]
    d2 = wx * T[6, f] + wy * T[7, f] + wz * T[8, f]
    s = wx * T[9, f] + wy * T[10, f] + wz * T[11, f]
    ww = wx * wx + wy * wy + wz * wz
    g00, g01, g11, det = T[12, f], T[13, f], T[14, f], T[15, f]
    u = g11 * d1 - g01 * d2
    v = g00 * d2 - g01 * d1
    if u >= 0 and v >= 0 and u + v <= det:
        return max(s * s, 0.0), s
    t0 = min(max(d1 * T[16, f], 0.0), 1.0)
    t1 = min(max(d2 * T[17, f], 0.0), 1.0)
    d3 = d2 - d1 - g01 + g00
    t2 = min(max(d3 * T[18, f], 0.0), 1.0)
    dd = min(ww - t0 * (2.0 * d1 - t0 * g00), ww - t1 * (2.0 * d2 - t1 * g11))
    dd = min(dd, ww - 2.0 * d1 + g00 - t2 * (2.0 * d3 - t2 * T[19, f]))
    return max(dd, 0.0), s


def nearest_faces(points: np.ndarray, table: np.ndarray, candidates: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The nearest of each point's candidate faces, with the signed distance to it.

    points ``(n, 3)``; table: :func:`face_table` ``(20, F)``; candidates ``(n, K) int``. Among
    faces whose distance is within a relative 1e-6 (+1e-12 m) of the smallest (a closest point on
    a shared edge or vertex), the one whose plane offset is largest in magnitude wins: it faces
    the point most squarely, so its side is the point's side (a cheap stand-in for the
    angle-weighted pseudo-normal). Returns ``signed distance (n,)`` (negative on the back side
    of that face) and ``face (n,) int64``. Compiled when numba is available; the numpy path
    gives the same numbers.
    """
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    fi = np.ascontiguousarray(candidates, dtype=np.int64).reshape(len(p), -1)
    n, k = fi.shape
    if JIT and n:
        sd, face = np.empty(n), np.empty(n, np.int64)
        _nearest_kernel(p, fi, np.ascontiguousarray(table, dtype=np.float64), sd, face)
        return sd, face
    dd, s = triangle_distances(np.repeat(p, k, axis=0), table, fi.reshape(-1))
    d = np.sqrt(dd).reshape(n, k)
    s = s.reshape(n, k)  # = (p − closest)·face normal, as the closest point is on the face
    best = d.min(axis=1, keepdims=True) if k else np.zeros((n, 1))
    tie = d <= best * (1 + 1e-6) + 1e-12
    j = np.argmax(np.where(tie, np.abs(s), -1.0), axis=1)
    rows = np.arange(n)
    sign = np.where(s[rows, j] < 0, -1.0, 1.0)
    return sign * d[rows, j], fi[rows, j]
