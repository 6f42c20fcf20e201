"""Exact point-triangle distances, pairwise and over precomputed per-face tables (float64)."""

from __future__ import annotations

import numpy as np

from ddgc_bench.jit import jit

__all__ = ["closest_point_on_triangles", "point_triangle_distance", "face_table", "triangle_distances"]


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


def point_triangle_distance(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance from ``points (n, 3)`` to ``triangles (n, 3, 3)`` pairwise -> ``(n,)``
    (to :func:`closest_point_on_triangles`)."""
    return np.linalg.norm(points - closest_point_on_triangles(points, triangles), axis=1)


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
