"""Exact k-nearest-neighbour search over a fixed point set, on a uniform bucket grid (numba).

:class:`BucketGrid` answers the same queries as ``scipy.spatial.cKDTree.query(p, k)`` (the k
nearest points, nearest first, exact), for small k and for query points near the indexed
points, which is how :class:`~ddgc_bench.metrics.fields.RefinedGridField` uses it: the nearest
surface samples of points within a few millimetres of an object's surface. A kd-tree query costs
about 1 µs a point there; the bucket search a few tenths, and, compiled, no per-call overhead.

Search: the query point is clamped into the grid box and the cells are visited in Chebyshev
shells around its cell, r = 0, 1, 2, …; after shell r every unvisited point is at least ``r·h``
away (h: cell size; for a point outside the box, by the projection property of the box), so
the search stops once the k-th best distance is at most that. Equal distances keep the point
found first (shell order, then index order in the cell).
Without numba the class falls back to a cKDTree.
"""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.jit import AVAILABLE as JIT, jit

__all__ = ["BucketGrid", "knn_point"]


@jit
def _knn_kernel(P, k, origin, h, dims, start, order, pts, out_idx, out_d2):
    # pts: the points in cell order (order[s] is the index of pts[s])
    for i in range(P.shape[0]):
        knn_point(P[i, 0], P[i, 1], P[i, 2], k, origin, h, dims, start, order, pts, out_idx[i], out_d2[i])


@jit
def knn_point(px, py, pz, k, origin, h, dims, start, order, pts, out_idx, out_d2):
    """The k nearest of one point (px, py, pz) into ``out_idx (k,)``, ``out_d2 (k,)`` (squared
    distances), nearest first; the arrays are a :class:`BucketGrid`'s (``grid.arrays``)."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    rmax = max(nx, ny, nz)
    cx = min(max(int(math.floor((px - origin[0]) / h)), 0), nx - 1)
    cy = min(max(int(math.floor((py - origin[1]) / h)), 0), ny - 1)
    cz = min(max(int(math.floor((pz - origin[2]) / h)), 0), nz - 1)
    for j in range(k):
        out_idx[j] = -1
        out_d2[j] = np.inf
    for r in range(rmax + 1):
        for ix in range(max(cx - r, 0), min(cx + r, nx - 1) + 1):
            ex = ix == cx - r or ix == cx + r
            for iy in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
                ey = ex or iy == cy - r or iy == cy + r
                for iz in range(max(cz - r, 0), min(cz + r, nz - 1) + 1):
                    if not (ey or iz == cz - r or iz == cz + r):
                        continue  # inside the shell: visited at a smaller r
                    c = (ix * ny + iy) * nz + iz
                    for s in range(start[c], start[c + 1]):
                        dx, dy, dz = px - pts[s, 0], py - pts[s, 1], pz - pts[s, 2]
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 < out_d2[k - 1]:
                            j = k - 1
                            while j > 0 and out_d2[j - 1] > d2:
                                out_d2[j] = out_d2[j - 1]
                                out_idx[j] = out_idx[j - 1]
                                j -= 1
                            out_d2[j] = d2
                            out_idx[j] = order[s]
        # every unvisited point lies beyond a face of the visited block of cells (no face
        # where the block reaches the grid's edge); shrunk for the rounding of the cells
        qx = min(max(px, origin[0]), origin[0] + nx * h)
        qy = min(max(py, origin[1]), origin[1] + ny * h)
        qz = min(max(pz, origin[2]), origin[2] + nz * h)
        bound = np.inf
        if cx - r > 0:
            bound = min(bound, qx - (origin[0] + (cx - r) * h))
        if cx + r < nx - 1:
            bound = min(bound, origin[0] + (cx + r + 1) * h - qx)
        if cy - r > 0:
            bound = min(bound, qy - (origin[1] + (cy - r) * h))
        if cy + r < ny - 1:
            bound = min(bound, origin[1] + (cy + r + 1) * h - qy)
        if cz - r > 0:
            bound = min(bound, qz - (origin[2] + (cz - r) * h))
        if cz + r < nz - 1:
            bound = min(bound, origin[2] + (cz + r + 1) * h - qz)
        bound = max(bound - 1e-9 * h, 0.0)
        if out_d2[k - 1] <= bound * bound:
            break


class BucketGrid:
    """The points ``(S, 3)`` bucketed in cubic cells of size ``cell`` (default: twice the mean
    spacing of ``area`` m² sampled by S points, or 1/32 of the largest extent without it)."""

    def __init__(self, points: np.ndarray, cell: float | None = None, area: float | None = None):
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        if len(pts) == 0:
            raise ValueError("points: a bucket grid needs at least one point")
        self.points = pts
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        extent = float(np.ptp(pts, axis=0).max())
        if cell is None:
            cell = 2.0 * math.sqrt(area / len(pts)) if area else extent / 32.0
        self.cell = float(max(cell, extent / 256.0, 1e-9))
        self.origin = lo
        self.dims = np.maximum(np.floor((hi - lo) / self.cell).astype(np.int64) + 1, 1)
        ijk = np.minimum(np.floor((pts - lo) / self.cell).astype(np.int64), self.dims - 1)
        flat = (ijk[:, 0] * self.dims[1] + ijk[:, 1]) * self.dims[2] + ijk[:, 2]
        self.order = np.argsort(flat, kind="stable").astype(np.int64)
        counts = np.bincount(flat, minlength=int(np.prod(self.dims)))
        self.start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._sorted = np.ascontiguousarray(pts[self.order])  # cell by cell, for locality
        self._kd = None

    def query(self, points: np.ndarray, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest indexed points of each of ``points (n, 3)``, nearest first:
        ``distance (n, k)`` and ``index (n, k) int64`` (as cKDTree.query; k ≤ number of points)."""
        P = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        k = int(k)
        if not 1 <= k <= len(self.points):
            raise ValueError(f"k: must be in [1, {len(self.points)}], got {k}")
        if not JIT:  # pragma: no cover - exercised only without numba
            from scipy.spatial import cKDTree

            self._kd = self._kd or cKDTree(self.points)
            d, i = self._kd.query(P, k=k)
            return d.reshape(len(P), k), i.reshape(len(P), k).astype(np.int64)
        idx = np.empty((len(P), k), np.int64)
        d2 = np.empty((len(P), k))
        if len(P):
            _knn_kernel(P, k, *self.arrays, idx, d2)
        return np.sqrt(d2), idx

    @property
    def arrays(self) -> tuple:
        """``(origin, cell, dims, start, order, sorted points)``: the arguments of
        :func:`knn_point` after k."""
        return self.origin, self.cell, self.dims, self.start, self.order, self._sorted
