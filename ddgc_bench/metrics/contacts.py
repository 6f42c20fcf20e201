"""Contacts between the posed hand and an object, through a signed-distance field of the object.

Distance fields
---------------
A :class:`DistanceField` answers ``signed_distance(points (n, 3)) -> (n,)`` (metres, negative
inside) and ``normals(points) -> (n, 3)`` (outward unit normals, from the gradient). It also states
``lipschitz``, a bound on how fast its value can change per metre of motion, which the autograsp
uses to skip steps safely. Implementations:

* :class:`GridDistanceField`: trilinear interpolation of a precomputed SDF grid (fast; wraps the
  objects' :class:`~ddgc_bench.objects.sdf.SdfGrid`). Exact on the flat parts of an object whose
  grid cell corners all see the same face; elsewhere (edges, corners, thin parts) the interpolant
  rounds the surface off by up to about a third of a grid spacing.
* :class:`RefinedGridField`: the grid, made exact within half a cell (+0.5 mm) of the surface (exact
  point-triangle distances, :func:`triangle_distances`, to candidate faces); the default object
  field of the autograsp. Outside that band its values are trilinear and may over-estimate the
  distance by up to :attr:`RefinedGridField.coarse_error`; :func:`field_lower_bound` gives a
  guaranteed lower bound (used to cull hand points safely).
* :class:`MeshDistanceField`: exact, through trimesh's closest-point and containment queries
  (slow; for tests and validation).
* :class:`PlaneField` (the table, ``z = height``, normal +z), :class:`TransformedField` (a field
  posed in the world by ``world_T_field``) and :class:`UnionField` (the minimum of several).

The contact threshold
---------------------
A hand surface point is **in contact** when its signed distance is below
``Tolerances.contact_distance`` = 0.2 mm (GraspIt!'s ``Contact::THRESHOLD``); points inside the
object (negative distance) count as well. The hand surfaces are stood in for by a lattice of points
(:mod:`ddgc_bench.metrics.hand_points`) with spacing at most ``Tolerances.hand_point_spacing``
(1.5 mm) that contains every link-mesh vertex and samples every mesh edge. Because the link meshes
are polyhedral, the point of a link nearest to a flat part of an object is a mesh vertex (or lies
on a face or edge through one), so against flat or convex object regions the nearest lattice point
is the nearest surface point up to the sag between lattice points, ``(s/2)² / (2R)`` for an
object radius of curvature ``R`` (≤ 0.03 mm for ``R`` ≥ 10 mm): well inside the 0.1 mm band the
autograsp stops links in. The threshold is therefore kept at GraspIt!'s 0.2 mm; no larger effective
threshold is needed. What point sampling cannot see is a sharp object edge or corner pressed into
the middle of a link face between lattice points (at most about ``s/2`` deep); such contacts are
found when the corner reaches a lattice point.

Contact points and merging
--------------------------
For every hand point in contact, the contact is the point projected onto the object surface,
``p − d·n``, with the field's outward normal ``n``. Points of one link that fall in the same cubic
cell of size ``Tolerances.contact_merge_distance`` are merged into the one nearest the surface,
and at most ``Tolerances.max_contacts_per_link`` are kept per link by farthest-point selection
(:func:`merge_contacts`), so a flat pad pressed onto a face gives a few contacts at the extremes
of the patch rather than hundreds of nearly equal ones. This bounds the wrench count, and so the
cost of the 6-D hull of the epsilon quality.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np
import trimesh

from ddgc_bench.config import DEFAULT_TOLERANCES
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.se3 import check_rigid, invert_pose

__all__ = [
    "DistanceField",
    "GridDistanceField",
    "MeshDistanceField",
    "RefinedGridField",
    "closest_point_on_triangles",
    "face_table",
    "triangle_distances",
    "PlaneField",
    "TransformedField",
    "UnionField",
    "field_lower_bound",
    "Contacts",
    "find_contacts",
    "merge_contacts",
    "check_points",
]



def check_points(points, name: str = "points") -> np.ndarray:
    """Validate ``(..., 3)`` finite points; return them as float64 ``(n, 3)``."""
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a numeric array of shape (n, 3)") from None
    if p.size == 0:
        return p.reshape(0, 3)
    if p.shape[-1] != 3:
        raise InputError(f"{name}: expected shape (n, 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise InputError(f"{name}: contains NaN or inf; pass finite points in metres")
    return p.reshape(-1, 3)


@runtime_checkable
class DistanceField(Protocol):
    """A signed-distance field (metres, negative inside) with outward normals."""

    #: Bound on |f(p) − f(q)| / |p − q| (1 for an exact distance).
    lipschitz: float

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """``points (n, 3)`` -> ``(n,) float64``, negative inside."""
        ...

    def normals(self, points: np.ndarray) -> np.ndarray:
        """``points (n, 3)`` -> outward unit normals ``(n, 3) float64`` (gradient direction)."""
        ...


def _unit(v: np.ndarray, fallback=(0.0, 0.0, 1.0)) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1.0), np.asarray(fallback, float))


def trilinear_blend(corners, t: np.ndarray):
    """Trilinear interpolation in a grid cell.

    corners: the 8 corner values ``(c000, c001, c010, c011, c100, c101, c110, c111)``, each
    ``(n,)`` (index order x, y, z); t: ``(n, 3)`` position in the cell, each in [0, 1].
    Returns ``value (n,)`` and the partial blends ``(c00, c01, c10, c11, c0, c1)`` (z first, then
    y), from which the gradient follows.
    """
    c000, c001, c010, c011, c100, c101, c110, c111 = corners
    tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
    c00 = c000 + (c001 - c000) * tz
    c01 = c010 + (c011 - c010) * tz
    c10 = c100 + (c101 - c100) * tz
    c11 = c110 + (c111 - c110) * tz
    c0 = c00 + (c01 - c00) * ty
    c1 = c10 + (c11 - c10) * ty
    return c0 + (c1 - c0) * tx, (c00, c01, c10, c11, c0, c1)


class GridDistanceField:
    """Trilinear interpolation of a signed-distance grid (object frame, metres).

    origin ``(3,)``: position of node (0, 0, 0); spacing ``(3,)``; values ``(nx, ny, nz)``.
    Outside the grid box the value is the value at the nearest box point plus the distance to
    it (as :class:`~ddgc_bench.objects.sdf.SdfGrid`), so it keeps growing with distance.
    """

    #: The true signed distance is 1-Lipschitz and the interpolant follows it up to its
    #: interpolation error (a worst-case bound for trilinear interpolation of node values would be
    #: √3). The autograsp uses this only to cull points and skip steps; a step skipped wrongly
    #: ends in a collision that is then bisected, so 1.0 is used.
    lipschitz = 1.0

    def __init__(self, origin, spacing, values):
        self.origin = np.asarray(origin, dtype=np.float64).reshape(3)
        self.spacing = np.asarray(spacing, dtype=np.float64).reshape(3)
        v = np.ascontiguousarray(values, dtype=np.float64)
        if v.ndim != 3 or min(v.shape) < 2:
            raise InputError(f"values: expected an SDF grid of shape (nx, ny, nz), each >= 2, got {v.shape}")
        if not np.isfinite(v).all() or not (self.spacing > 0).all():
            raise InputError("values/spacing: the SDF grid must be finite with positive spacing")
        self.values = v
        self.shape = np.array(v.shape)
        self._flat = v.ravel()
        self._strides = np.array([v.shape[1] * v.shape[2], v.shape[2], 1], dtype=np.int64)
        self._hi = self.origin + self.spacing * (self.shape - 1)

    @classmethod
    def from_sdf_grid(cls, grid) -> "GridDistanceField":
        """Wrap an :class:`~ddgc_bench.objects.sdf.SdfGrid` (or anything with origin/spacing/values)."""
        return cls(grid.origin, grid.spacing, grid.values)

    @classmethod
    def from_mesh(cls, mesh: trimesh.Trimesh, resolution: int = 96) -> "GridDistanceField":
        """Build the grid from a watertight mesh (``resolution`` nodes per axis, not cached)."""
        from ddgc_bench.objects.sdf import compute_sdf_grid

        return cls.from_sdf_grid(compute_sdf_grid(mesh, resolution=resolution))

    @property
    def cell_size(self) -> float:
        """Largest grid spacing, metres."""
        return float(self.spacing.max())

    def _locate(self, points):
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        q = np.minimum(np.maximum(p, self.origin), self._hi)
        f = (q - self.origin) / self.spacing
        i0 = np.minimum(f.astype(np.int64), self.shape - 2)
        t = f - i0
        base = i0 @ self._strides
        return p, q, t, base

    def _corners(self, base):
        v, (sx, sy, sz) = self._flat, self._strides
        return (v[base], v[base + sz], v[base + sy], v[base + sy + sz],
                v[base + sx], v[base + sx + sz], v[base + sx + sy], v[base + sx + sy + sz])

    def signed_distance(self, points) -> np.ndarray:
        """Trilinear value at ``points (n, 3)`` -> ``(n,) float64``."""
        p, q, t, base = self._locate(points)
        out, _ = trilinear_blend(self._corners(base), t)
        d = p - q
        if d.any():
            out = out + np.sqrt(np.einsum("ij,ij->i", d, d))
        return out

    def gradient(self, points) -> np.ndarray:
        """Gradient of the interpolant at ``points (n, 3)`` -> ``(n, 3)`` (not normalised)."""
        p, q, t, base = self._locate(points)
        c000, c001, c010, c011, c100, c101, c110, c111 = self._corners(base)
        tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
        g = np.empty((len(p), 3))
        # d/dx: difference of the x=1 and x=0 faces, bilinear in (y, z)
        f0 = (c000 * (1 - ty) + c010 * ty) * (1 - tz) + (c001 * (1 - ty) + c011 * ty) * tz
        f1 = (c100 * (1 - ty) + c110 * ty) * (1 - tz) + (c101 * (1 - ty) + c111 * ty) * tz
        g[:, 0] = (f1 - f0) / self.spacing[0]
        f0 = (c000 * (1 - tx) + c100 * tx) * (1 - tz) + (c001 * (1 - tx) + c101 * tx) * tz
        f1 = (c010 * (1 - tx) + c110 * tx) * (1 - tz) + (c011 * (1 - tx) + c111 * tx) * tz
        g[:, 1] = (f1 - f0) / self.spacing[1]
        f0 = (c000 * (1 - tx) + c100 * tx) * (1 - ty) + (c010 * (1 - tx) + c110 * tx) * ty
        f1 = (c001 * (1 - tx) + c101 * tx) * (1 - ty) + (c011 * (1 - tx) + c111 * tx) * ty
        g[:, 2] = (f1 - f0) / self.spacing[2]
        d = p - q
        out = np.any(d != 0, axis=1)
        if out.any():  # outside the box: the distance term dominates along the outside axes
            g[out] = np.where(d[out] != 0, 0.0, g[out]) + _unit(d[out])
        return g

    def normals(self, points) -> np.ndarray:
        """Outward unit normals ``(n, 3)``: the normalised gradient."""
        return _unit(self.gradient(points))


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


class RefinedGridField(GridDistanceField):
    """A grid field made exact near the surface: where the grid value is within ``band`` of zero
    (default half a cell plus 0.5 mm), the distance is recomputed exactly against the mesh
    triangles and the sign taken from the nearest face's
    normal; normals there point from the closest surface point. Candidate faces: those of the
    ``k`` nearest of ``n_samples`` surface samples and their edge neighbours. Far values stay trilinear.

    This removes the grid's rounding of convex edges and corners (trilinear interpolation
    over-estimates the distance there by up to about a third of a cell), which matters for the
    0.1 mm autograsp band.
    """

    def __init__(self, origin, spacing, values, mesh: trimesh.Trimesh, band: float | None = None,
                 n_samples: int = 40000, k: int = 2, seed: int = 0):
        super().__init__(origin, spacing, values)
        from scipy.spatial import cKDTree

        self.mesh = mesh
        self._tri = np.asarray(mesh.triangles, dtype=np.float64)
        self._fn = np.asarray(mesh.face_normals, dtype=np.float64)
        self._table = face_table(self._tri)
        samples, face = trimesh.sample.sample_surface(mesh, n_samples, seed=seed)
        self._sface = np.concatenate([face, np.arange(len(mesh.faces))])
        self._kd = cKDTree(np.vstack([samples, mesh.triangles_center]))
        self._k = int(min(k, len(self._sface)))
        # edge neighbours of every face: the true closest face near an edge is one of them
        nb = np.repeat(np.arange(len(mesh.faces))[:, None], 3, axis=1)
        adj = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
        fill = np.zeros(len(mesh.faces), np.int64)
        for a, b in ((0, 1), (1, 0)):
            for f_, g_ in zip(adj[:, a], adj[:, b]):
                if fill[f_] < 3:
                    nb[f_, fill[f_]] = g_
                    fill[f_] += 1
        self._nb = nb
        self.band = float(0.5 * self.cell_size + 5e-4 if band is None else band)

    @classmethod
    def from_grid_and_mesh(cls, grid, mesh: trimesh.Trimesh, **kw) -> "RefinedGridField":
        """From an :class:`~ddgc_bench.objects.sdf.SdfGrid` and the mesh it was computed from."""
        return cls(grid.origin, grid.spacing, grid.values, mesh, **kw)

    def _candidates(self, p: np.ndarray) -> np.ndarray:
        """Candidate faces ``(n, K)`` of points ``p (n, 3)``."""
        _, nn = self._kd.query(p, k=self._k)
        base = self._sface[nn.reshape(len(p), self._k)]  # faces of the nearest samples
        return np.concatenate([base, self._nb[base].reshape(len(p), -1)], axis=1)

    def _exact(self, p: np.ndarray, need_point: bool = True):
        """Exact signed distance ``(n,)``, closest surface point ``(n, 3)`` (None unless
        ``need_point``) and nearest face ``(n,)`` of points ``p (n, 3)``."""
        fi = self._candidates(p)
        n, k = fi.shape
        dd, s = triangle_distances(np.repeat(p, k, axis=0), self._table, fi.reshape(-1))
        d = np.sqrt(dd).reshape(n, k)
        s = s.reshape(n, k)  # = (p − closest)·face normal, as the closest point is on the face
        best = d.min(axis=1, keepdims=True)
        # ties (closest point on a shared edge or vertex): the sign of the face that faces the
        # point most squarely is right (a cheap stand-in for the angle-weighted pseudo-normal)
        tie = d <= best * (1 + 1e-6) + 1e-12
        j = np.argmax(np.where(tie, np.abs(s), -1.0), axis=1)
        rows = np.arange(n)
        face = fi[rows, j]
        sign = np.where(s[rows, j] < 0, -1.0, 1.0)
        c = closest_point_on_triangles(p, self._tri[face]) if need_point else None
        return sign * d[rows, j], c, face

    @property
    def coarse_error(self) -> float:
        """Assumed bound on |grid value − exact value| (half a cell; trilinear interpolation of
        an exact SDF errs by about a third of a cell at convex edges)."""
        return 0.5 * self.cell_size

    def coarse_distance(self, points) -> np.ndarray:
        """The plain trilinear value (no refinement), ``(n,)``."""
        return GridDistanceField.signed_distance(self, points)

    def refine(self, points, coarse: np.ndarray) -> np.ndarray:
        """Exact values where ``|coarse| < band``, ``coarse`` elsewhere (``points (n, 3)``)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        g = np.array(coarse, dtype=np.float64)
        near = np.flatnonzero(np.abs(g) < self.band)
        if len(near):
            g[near] = self._exact(p[near], need_point=False)[0]
        return g

    def signed_distance(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return self.refine(p, GridDistanceField.signed_distance(self, p))

    def lower_bound(self, points) -> np.ndarray:
        """A guaranteed lower bound of the exact signed distance, ``(n,)``: exact within the
        band, the trilinear value minus :attr:`coarse_error` outside it (where
        :meth:`signed_distance` may over-estimate; used to cull far points safely)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        g = GridDistanceField.signed_distance(self, p)
        near = np.abs(g) < self.band
        out = g - self.coarse_error
        if near.any():
            out[near] = self._exact(p[near], need_point=False)[0]
        return out

    def normals(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = super().normals(p)
        g = super().signed_distance(p)
        near = np.flatnonzero(np.abs(g) < self.band)
        if len(near):
            sd, c, f = self._exact(p[near])
            away = (p[near] - c) * np.where(sd < 0, -1.0, 1.0)[:, None]
            n[near] = np.where((np.abs(sd) > 1e-7)[:, None], _unit(away), self._fn[f])
        return n


class MeshDistanceField:
    """Exact signed distance to a watertight trimesh (closest point + containment; slow)."""

    lipschitz = 1.0

    def __init__(self, mesh: trimesh.Trimesh):
        if not mesh.is_watertight:
            raise InputError("mesh: the exact distance field needs a watertight mesh (sign by containment)")
        self.mesh = mesh

    def evaluate(self, points) -> tuple[np.ndarray, np.ndarray]:
        """``points (n, 3)`` -> signed distances ``(n,)`` and outward normals ``(n, 3)``."""
        p = check_points(points)
        if len(p) == 0:
            return np.zeros(0), np.zeros((0, 3))
        closest, dist, tri = trimesh.proximity.closest_point(self.mesh, p)
        inside = self.mesh.contains(p)
        sd = np.where(inside, -dist, dist)
        away = p - closest
        face_n = self.mesh.face_normals[tri]
        n = np.where((dist > 1e-9)[:, None], _unit(away) * np.where(inside, -1.0, 1.0)[:, None], face_n)
        return sd, n

    def signed_distance(self, points) -> np.ndarray:
        return self.evaluate(points)[0]

    def normals(self, points) -> np.ndarray:
        return self.evaluate(points)[1]


def field_lower_bound(field: DistanceField, points) -> np.ndarray:
    """A lower bound of ``field``'s exact signed distance at ``points (n, 3)`` -> ``(n,)``: its
    ``lower_bound`` method where it has one (fields whose values far from the surface are
    approximate, :class:`RefinedGridField`), else its signed distance."""
    lb = getattr(field, "lower_bound", None)
    return lb(points) if lb is not None else field.signed_distance(points)


@dataclass(frozen=True)
class PlaneField:
    """The half-space below ``z = height`` (a table top): signed distance ``z − height``."""

    height: float = 0.0
    lipschitz: float = 1.0

    def signed_distance(self, points) -> np.ndarray:
        return np.asarray(points, dtype=np.float64).reshape(-1, 3)[:, 2] - self.height

    def normals(self, points) -> np.ndarray:
        n = len(np.asarray(points).reshape(-1, 3))
        return np.tile([0.0, 0.0, 1.0], (n, 1))


class TransformedField:
    """A field given in its own frame, placed in the world by ``world_T_field (4, 4)``."""

    def __init__(self, field: DistanceField, world_T_field):
        self.field = field
        T = check_rigid(world_T_field, "world_T_field")
        if T.ndim != 2:
            raise InputError("world_T_field: expected one (4, 4) pose")
        self.world_T_field = T
        self._inv = invert_pose(T)
        self.lipschitz = field.lipschitz

    def _local(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return p @ self._inv[:3, :3].T + self._inv[:3, 3]

    def signed_distance(self, points) -> np.ndarray:
        return self.field.signed_distance(self._local(points))

    def lower_bound(self, points) -> np.ndarray:
        """The member field's :func:`field_lower_bound` at the points."""
        return field_lower_bound(self.field, self._local(points))

    def normals(self, points) -> np.ndarray:
        return self.field.normals(self._local(points)) @ self.world_T_field[:3, :3].T


class UnionField:
    """The union of several fields: the minimum signed distance; normals of the nearest member."""

    def __init__(self, fields: Sequence[DistanceField]):
        self.fields = list(fields)
        if not self.fields:
            raise InputError("fields: a union needs at least one distance field")
        self.lipschitz = max(f.lipschitz for f in self.fields)

    def signed_distance(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = self.fields[0].signed_distance(p)
        for f in self.fields[1:]:
            out = np.minimum(out, f.signed_distance(p))
        return out

    def lower_bound(self, points) -> np.ndarray:
        """The minimum of the members' :func:`field_lower_bound`."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = field_lower_bound(self.fields[0], p)
        for f in self.fields[1:]:
            out = np.minimum(out, field_lower_bound(f, p))
        return out

    def normals(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        d = np.stack([f.signed_distance(p) for f in self.fields])
        best = np.argmin(d, axis=0)
        out = np.empty((len(p), 3))
        for i, f in enumerate(self.fields):
            m = best == i
            if m.any():
                out[m] = f.normals(p[m])
        return out


@dataclass(frozen=True)
class Contacts:
    """Contacts of a batch of grasps, as a struct of arrays (N contacts in all).

    grasp ``(N,) int64``: grasp index in the batch; link ``(N,) int64``: hand link index
    (order of :data:`ddgc_bench.hand.BARRETT`); point ``(N, 3)``: contact on the object surface;
    normal ``(N, 3)``: the object's outward unit normal there (the force on the object is along
    ``−normal``); distance ``(N,)``: signed distance of the hand point; hand_point ``(N, 3)``.
    All in the frame of the points given (world, or object for canonical grasps).
    """

    grasp: np.ndarray
    link: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    distance: np.ndarray
    hand_point: np.ndarray

    def __len__(self) -> int:
        return len(self.grasp)

    @classmethod
    def empty(cls) -> "Contacts":
        z = np.zeros((0, 3))
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), z, z.copy(), np.zeros(0), z.copy())

    def select(self, mask) -> "Contacts":
        """The contacts where ``mask (N,) bool`` (or an index array) holds."""
        return Contacts(*(a[mask] for a in (self.grasp, self.link, self.point, self.normal,
                                            self.distance, self.hand_point)))

    def counts(self, n_grasps: int) -> np.ndarray:
        """Contacts per grasp ``(n_grasps,) int64``."""
        return np.bincount(self.grasp, minlength=n_grasps)[:n_grasps]

    def link_flags(self, n_grasps: int, n_links: int = 9) -> np.ndarray:
        """``(n_grasps, n_links) bool``: which links have a contact."""
        out = np.zeros((n_grasps, n_links), bool)
        out[self.grasp, self.link] = True
        return out

    def padded(self, n_grasps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-grasp padded arrays for :func:`ddgc_bench.metrics.quality.epsilon_batch`.

        Returns points ``(n_grasps, n_max, 3)``, **inward** normals ``(n_grasps, n_max, 3)``
        (``−normal``: the direction of the force on the object, epsilon's convention) and
        ``mask (n_grasps, n_max) bool``.
        """
        counts = self.counts(n_grasps)
        n_max = max(int(counts.max(initial=0)), 1)
        order = np.argsort(self.grasp, kind="stable")
        g = self.grasp[order]
        starts = np.cumsum(counts) - counts
        slot = np.arange(len(g)) - starts[g]
        pts = np.zeros((n_grasps, n_max, 3))
        nrm = np.zeros((n_grasps, n_max, 3))
        nrm[..., 2] = 1.0
        mask = np.zeros((n_grasps, n_max), bool)
        pts[g, slot] = self.point[order]
        nrm[g, slot] = -self.normal[order]
        mask[g, slot] = True
        return pts, nrm, mask

    def to_dict(self) -> dict[str, np.ndarray]:
        return {"grasp": self.grasp, "link": self.link, "point": self.point, "normal": self.normal,
                "distance": self.distance, "hand_point": self.hand_point}

    @staticmethod
    def concat(parts: Sequence["Contacts"], offsets: Sequence[int] | None = None) -> "Contacts":
        """Concatenate; ``offsets`` are added to each part's grasp indices."""
        if not parts:
            return Contacts.empty()
        offsets = [0] * len(parts) if offsets is None else list(offsets)
        return Contacts(
            np.concatenate([p.grasp + o for p, o in zip(parts, offsets)]),
            *(np.concatenate([getattr(p, k) for p in parts])
              for k in ("link", "point", "normal", "distance", "hand_point")))


def make_contacts(grasp, link, hand_points, distance, field: DistanceField) -> Contacts:
    """Contacts from hand points ``(N, 3)`` with their signed distances ``(N,)``: project onto the
    field's zero level along its normal."""
    hand_points = np.asarray(hand_points, dtype=np.float64).reshape(-1, 3)
    if len(hand_points) == 0:
        return Contacts.empty()
    n = field.normals(hand_points)
    pts = hand_points - np.asarray(distance)[:, None] * n
    return Contacts(np.asarray(grasp, np.int64), np.asarray(link, np.int64), pts, n,
                    np.asarray(distance, np.float64), hand_points)


def _group_argmax(groups: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Index of the largest ``score`` within each run of equal (sorted) ``groups``."""
    order = np.lexsort((-score, groups))
    g = groups[order]
    first = np.ones(len(g), bool)
    first[1:] = g[1:] != g[:-1]
    return order[first]


def merge_contacts(contacts: Contacts, cell: float = DEFAULT_TOLERANCES.contact_merge_distance,
                   max_per_link: int = DEFAULT_TOLERANCES.max_contacts_per_link) -> Contacts:
    """Thin out contacts per (grasp, link).

    First, of the contacts in one cubic cell of size ``cell`` (m; cells of a grid through the
    origin, contact points snapped to 1 nm before binning) the one nearest the surface
    (smallest |distance|) is kept; then at most ``max_per_link`` are kept per link by farthest
    point selection, starting from the one nearest the surface (so a patch keeps its extremes).
    ``cell <= 0`` skips the first stage, ``max_per_link <= 0`` the second.
    """
    if len(contacts) == 0:
        return contacts
    c = contacts
    if cell > 0:
        # integer nanometres: a contact exactly on a cell boundary (a box face at a round
        # coordinate) is binned the same way whatever its last-bit rounding
        key = np.floor_divide(np.round(c.point * 1e9).astype(np.int64), max(int(round(cell * 1e9)), 1))
        order = np.lexsort((np.abs(c.distance), key[:, 2], key[:, 1], key[:, 0], c.link, c.grasp))
        k = np.column_stack([c.grasp, c.link, key])[order]
        first = np.ones(len(order), bool)
        first[1:] = np.any(k[1:] != k[:-1], axis=1)
        c = c.select(np.sort(order[first]))
    if max_per_link > 0:
        gid = c.grasp * 64 + c.link
        order = np.argsort(gid, kind="stable")
        c = c.select(order)
        gid = gid[order]
        sizes = np.bincount(np.unique(gid, return_inverse=True)[1])
        if sizes.max(initial=0) > max_per_link:
            chosen = np.zeros(len(c), bool)
            chosen[_group_argmax(gid, -np.abs(c.distance))] = True
            dmin = np.full(len(c), np.inf)
            for _ in range(max_per_link - 1):
                last = np.flatnonzero(chosen)
                # distance of every contact to the chosen ones of its group (groups are small)
                g_of_last = gid[last]
                pos = np.searchsorted(g_of_last, gid)  # chosen sets are sorted by gid
                for off in range(max_per_link):
                    j = np.clip(pos + off, 0, len(last) - 1)
                    same = g_of_last[j] == gid
                    d = np.linalg.norm(c.point - c.point[last[j]], axis=1)
                    dmin = np.where(same, np.minimum(dmin, d), dmin)
                score = np.where(chosen, -1.0, dmin)
                pick = _group_argmax(gid, score)
                pick = pick[score[pick] > 0]
                chosen[pick] = True
            c = c.select(chosen)
    return c


def find_contacts(
    link_points_world,
    link_index,
    field: DistanceField,
    threshold: float = DEFAULT_TOLERANCES.contact_distance,
    merge_cell: float = 0.0,
    max_per_link: int = 0,
) -> Contacts:
    """Hand points in contact with an object, vectorised over grasps.

    link_points_world: ``(B, P, 3)`` hand surface points per grasp (same frame as ``field``);
    link_index: ``(P,) int`` the link of each point; field: the object's :class:`DistanceField`;
    threshold: contact distance (m; default 0.2 mm, GraspIt!'s, see the module notes); points with
    signed distance ``< threshold`` (inside included) are contacts. ``merge_cell`` and
    ``max_per_link`` thin them out per link with :func:`merge_contacts` (default: all kept).
    Returns :class:`Contacts`.
    """
    pts = np.asarray(link_points_world, dtype=np.float64)
    if pts.ndim == 2:
        pts = pts[None]
    if pts.ndim != 3 or pts.shape[-1] != 3:
        raise InputError(f"link_points_world: expected shape (B, P, 3), got {pts.shape}")
    if not np.isfinite(pts).all():
        raise InputError("link_points_world: contains NaN or inf; pass finite points in metres")
    idx = np.asarray(link_index, dtype=np.int64).reshape(-1)
    if len(idx) != pts.shape[1]:
        raise InputError(f"link_index: expected {pts.shape[1]} entries (one per point), got {len(idx)}")
    if not (np.isfinite(threshold) and threshold >= 0):
        raise InputError(f"threshold: contact distance must be finite and >= 0 m, got {threshold}")
    B, P, _ = pts.shape
    flat = pts.reshape(-1, 3)
    sd = field.signed_distance(flat)
    hit = np.flatnonzero(sd < threshold)
    c = make_contacts(hit // P, idx[hit % P], flat[hit], sd[hit], field)
    return merge_contacts(c, merge_cell, max_per_link)
