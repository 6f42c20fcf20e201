"""A signed-distance grid of a watertight mesh, with a vectorised trilinear query.

Built without trimesh's slow per-point queries:

* sign: ray parity along the +x, +y and +z grid lines (every triangle rasterised onto the grid
  columns it covers), majority of the three votes, so one grazing ray cannot flip a voxel;
* distance: the exact distance to the nearest face, found by branch and bound over a box
  hierarchy of the faces (:class:`~ddgc_bench.geometry.bvh.TriangleBVH`; no face can be missed).

The node values are exact (to float64 rounding), which
:class:`~ddgc_bench.geometry.fields.RefinedGridField` relies on: the true signed distance is
1-Lipschitz, so the node values bound it everywhere in the grid.

Negative inside, positive outside, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

DEFAULT_RESOLUTION = 40
#: Version of how the node values are computed (part of the grids' cache key): 2 = exact
#: nearest-face distances (1 was the nearest of the faces of 8 nearest surface samples)
SDF_METHOD = 2


@dataclass(frozen=True)
class SdfGrid:
    """Signed distances on a regular grid.

    origin: ``(3,) float64`` position of grid node (0, 0, 0), object frame, metres.
    spacing: ``(3,) float64`` node spacing per axis, metres.
    values: ``(nx, ny, nz) float64`` signed distance at the nodes (negative inside).
    """

    origin: np.ndarray
    spacing: np.ndarray
    values: np.ndarray

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.values.shape)  # type: ignore[return-value]

    @property
    def bounds(self) -> np.ndarray:
        """``(2, 3) float64`` lowest and highest grid node."""
        return np.stack([self.origin, self.origin + self.spacing * (np.array(self.shape) - 1)])

    def query(self, points: np.ndarray) -> np.ndarray:
        """Signed distance at ``points (n, 3)`` → ``(n,) float64``, trilinear between nodes.

        Outside the grid the value at the nearest grid point plus the distance to it is returned
        (positive, an upper bound that grows correctly with distance).
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        lo, hi = self.bounds
        clamped = np.clip(points, lo, hi)
        outside = np.linalg.norm(points - clamped, axis=1)
        f = (clamped - self.origin) / self.spacing
        n = np.array(self.shape)
        i0 = np.clip(np.floor(f).astype(np.int64), 0, n - 2)
        t = f - i0
        v = self.values
        out = np.zeros(len(points))
        for dx in (0, 1):
            wx = t[:, 0] if dx else 1.0 - t[:, 0]
            for dy in (0, 1):
                wy = t[:, 1] if dy else 1.0 - t[:, 1]
                for dz in (0, 1):
                    wz = t[:, 2] if dz else 1.0 - t[:, 2]
                    out += wx * wy * wz * v[i0[:, 0] + dx, i0[:, 1] + dy, i0[:, 2] + dz]
        return out + outside

    def gradient(self, points: np.ndarray, eps: float | None = None) -> np.ndarray:
        """Central-difference gradient of :meth:`query` at ``points (n, 3)`` → ``(n, 3)``."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        h = float(eps if eps is not None else 0.5 * self.spacing.min())
        grads = np.empty_like(points)
        for a in range(3):
            d = np.zeros(3)
            d[a] = h
            grads[:, a] = (self.query(points + d) - self.query(points - d)) / (2 * h)
        return grads

    def contains(self, points: np.ndarray) -> np.ndarray:
        """``(n,) bool``: inside according to the grid (query < 0)."""
        return self.query(points) < 0.0


def grid_axes(bounds: np.ndarray, resolution: int, pad: float) -> list[np.ndarray]:
    """Node coordinates per axis: ``resolution`` nodes over ``bounds (2, 3)`` padded by ``pad``."""
    lo = bounds[0] - pad
    hi = bounds[1] + pad
    return [np.linspace(lo[a], hi[a], resolution) for a in range(3)]


def _parity_inside(triangles: np.ndarray, axes: list[np.ndarray], ray_axis: int) -> np.ndarray:
    """Inside test by ray parity along +``ray_axis`` for every grid node → ``(nx, ny, nz) bool``.

    triangles: ``(m, 3, 3) float64``.
    """
    u_ax, v_ax = [a for a in range(3) if a != ray_axis]
    cu, cv, cw = axes[u_ax], axes[v_ax], axes[ray_axis]
    # Nudge the grid lines off vertices and edges by an irrational fraction of the spacing.
    du = (cu[1] - cu[0]) * 1.234567e-5 * np.sqrt(2)
    dv = (cv[1] - cv[0]) * 2.345678e-5 * np.sqrt(3)
    cu_n, cv_n = cu + du, cv + dv
    tu, tv, tw = triangles[:, :, u_ax], triangles[:, :, v_ax], triangles[:, :, ray_axis]
    iu0 = np.searchsorted(cu_n, tu.min(axis=1))
    iu1 = np.searchsorted(cu_n, tu.max(axis=1), side="right")
    iv0 = np.searchsorted(cv_n, tv.min(axis=1))
    iv1 = np.searchsorted(cv_n, tv.max(axis=1), side="right")
    nu = np.maximum(iu1 - iu0, 0)
    nv = np.maximum(iv1 - iv0, 0)
    counts = nu * nv
    total = int(counts.sum())
    inside = np.zeros((len(cu), len(cv), len(cw) + 1), dtype=np.int64)
    if total:
        tri = np.repeat(np.arange(len(triangles)), counts)
        local = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        ju = iu0[tri] + local // nv[tri]
        jv = iv0[tri] + local % nv[tri]
        pu, pv = cu_n[ju], cv_n[jv]
        a_u, a_v = tu[tri, 0], tv[tri, 0]
        e1u, e1v = tu[tri, 1] - a_u, tv[tri, 1] - a_v
        e2u, e2v = tu[tri, 2] - a_u, tv[tri, 2] - a_v
        det = e1u * e2v - e2u * e1v
        ok = np.abs(det) > 1e-30
        safe = np.where(ok, det, 1.0)
        qu, qv = pu - a_u, pv - a_v
        b1 = (qu * e2v - e2u * qv) / safe
        b2 = (e1u * qv - qu * e1v) / safe
        hit = ok & (b1 > 0) & (b2 > 0) & (b1 + b2 < 1)
        w = tw[tri, 0] + b1 * (tw[tri, 1] - tw[tri, 0]) + b2 * (tw[tri, 2] - tw[tri, 0])
        k = np.searchsorted(cw, w[hit])  # nodes with index < k lie below the hit
        np.add.at(inside, (ju[hit], jv[hit], k), 1)
    # hits above node m = sum over k > m
    above = np.cumsum(inside[:, :, ::-1], axis=2)[:, :, ::-1][:, :, 1:]
    odd = (above % 2).astype(bool)
    return np.moveaxis(odd, [0, 1, 2], [u_ax, v_ax, ray_axis])


def unsigned_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Exact distance from ``points (n, 3)`` to the surface of ``mesh`` → ``(n,) float64``."""
    from ddgc_bench.geometry.bvh import TriangleBVH

    return TriangleBVH.from_mesh(mesh).nearest(points)[0]


def compute_sdf_grid(mesh: trimesh.Trimesh, resolution: int = DEFAULT_RESOLUTION,
                     pad_fraction: float = 0.15) -> SdfGrid:
    """Signed distances of watertight ``mesh`` on a ``resolution``³ grid over its padded box.

    The padding is ``pad_fraction`` × the largest extent (at least 5 mm) on every side.
    """
    bounds = np.asarray(mesh.bounds, dtype=np.float64)
    pad = max(pad_fraction * float(np.ptp(bounds, axis=0).max()), 0.005)
    axes = grid_axes(bounds, resolution, pad)
    tris = np.asarray(mesh.triangles, dtype=np.float64)
    votes = sum(_parity_inside(tris, axes, a).astype(np.int64) for a in range(3))
    inside = votes >= 2
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    dist = unsigned_distance(mesh, nodes).reshape(inside.shape)
    values = np.where(inside, -dist, dist)
    origin = np.array([ax[0] for ax in axes])
    spacing = np.array([ax[1] - ax[0] for ax in axes])
    return SdfGrid(origin=origin, spacing=spacing, values=values)
