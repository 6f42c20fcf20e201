"""Signed-distance fields of objects (and the table) for contacts, autograsp and planners.

A :class:`DistanceField` answers ``signed_distance(points (n, 3)) -> (n,)`` (metres, negative
inside) and ``normals(points) -> (n, 3)`` (outward unit normals, from the gradient). It also states
``lipschitz``, a bound on how fast its value can change per metre of motion, which the autograsp
uses to skip steps safely. Implementations:

* :class:`GridDistanceField`: trilinear interpolation of a precomputed SDF grid (fast; wraps the
  objects' :class:`~ddgc_bench.geometry.sdf.SdfGrid`). Exact on the flat parts of an object whose
  grid cell corners all see the same face; elsewhere (edges, corners, thin parts) the interpolant
  rounds the surface off by up to about a third of a grid spacing.
* :class:`RefinedGridField`: the grid of exact node values with certified (Lipschitz) bounds
  everywhere, exact (nearest face of a box hierarchy) wherever ``|d| < 10 mm`` is not ruled out;
  the default object field of the autograsp. :func:`field_lower_bound` gives its certified lower
  bound (used to cull hand points safely).
* :class:`MeshDistanceField`: exact, through trimesh's closest-point and containment queries
  (slow; for tests and validation).
* :class:`PlaneField` (the table, ``z = height``, normal +z), :class:`TransformedField` (a field
  posed in the world by ``world_T_field``) and :class:`UnionField` (the minimum of several).

With numba, grids and unions of grids and planes are evaluated by compiled kernels
(:mod:`~ddgc_bench.geometry.packed_fields`, :mod:`~ddgc_bench.geometry.bvh`) that give the numpy
code's values.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np
import trimesh

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.packed_fields import (GRID, PackedFields, coarse_values, leaf_bounds, trilinear_arrays,
                                              union_value)
from ddgc_bench.geometry.se3 import check_rigid, invert_pose
from ddgc_bench.jit import AVAILABLE as JIT

__all__ = [
    "DistanceField",
    "GridDistanceField",
    "MeshDistanceField",
    "RefinedGridField",
    "PlaneField",
    "TransformedField",
    "UnionField",
    "field_lower_bound",
    "check_points",
    "trilinear_blend",
    "pack_fields",
    "pack_of",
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
    """Trilinear interpolation in grid cells (:func:`~ddgc_bench.geometry.packed_fields.trilinear`
    on arrays).

    corners: the 8 corner values ``(c000, c001, c010, c011, c100, c101, c110, c111)``, each
    ``(n,)`` (index order x, y, z); t: ``(n, 3)`` position in the cell, each in [0, 1].
    Returns ``value (n,)`` and the partial blends ``(c00, c01, c10, c11, c0, c1)`` (z first, then
    y), from which the gradient follows.
    """
    value, *partial = trilinear_arrays(*corners, t[:, 0], t[:, 1], t[:, 2])
    return value, tuple(partial)


class GridDistanceField:
    """Trilinear interpolation of a signed-distance grid (object frame, metres).

    origin ``(3,)``: position of node (0, 0, 0); spacing ``(3,)``; values ``(nx, ny, nz)``.
    Outside the grid box the value is the value at the nearest box point plus the distance to
    it (as :class:`~ddgc_bench.geometry.sdf.SdfGrid`), so it keeps growing with distance.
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
        self._pack = None
        self._boundary_min = None

    @classmethod
    def from_sdf_grid(cls, grid) -> "GridDistanceField":
        """Wrap an :class:`~ddgc_bench.geometry.sdf.SdfGrid` (or anything with origin/spacing/values)."""
        return cls(grid.origin, grid.spacing, grid.values)

    @classmethod
    def from_mesh(cls, mesh: trimesh.Trimesh, resolution: int = 96) -> "GridDistanceField":
        """Build the grid from a watertight mesh (``resolution`` nodes per axis, not cached)."""
        from ddgc_bench.geometry.sdf import compute_sdf_grid

        return cls.from_sdf_grid(compute_sdf_grid(mesh, resolution=resolution))

    @property
    def boundary_min(self) -> float:
        """Smallest node value on the grid box's faces (outside the box, every value is at
        least this plus the distance to the box)."""
        if self._boundary_min is None:
            v = self.values
            self._boundary_min = float(min(v[0].min(), v[-1].min(), v[:, 0].min(), v[:, -1].min(),
                                           v[:, :, 0].min(), v[:, :, -1].min()))
        return self._boundary_min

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
        """Trilinear value at ``points (n, 3)`` -> ``(n,) float64`` (compiled when numba is
        available: :func:`~ddgc_bench.geometry.packed_fields.coarse_values`, the same numbers)."""
        if JIT:
            if self._pack is None:
                self._pack = pack_fields([self])
            return coarse_values(self._pack, points)[:, 0]
        return self.trilinear(points)

    def trilinear(self, points) -> np.ndarray:
        """The numpy reference of :meth:`signed_distance`, ``(n,)``."""
        p, q, t, base = self._locate(points)
        out, _ = trilinear_blend(self._corners(base), t)
        d = p - q
        if d.any():  # summed in a fixed order, as the compiled kernel does
            out = out + np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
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



class RefinedGridField(GridDistanceField):
    """A grid field with certified bounds, exact near the surface.

    The grid's node values must be exact signed distances of ``mesh``
    (:func:`~ddgc_bench.geometry.sdf.compute_sdf_grid` computes them so). The true signed distance
    d is 1-Lipschitz, so at a point q of a grid cell every corner k bounds it:
    ``d(node_k) − |q − node_k| <= d(q) <= d(node_k) + |q − node_k|``; the largest of the eight
    lower and the smallest of the eight upper bounds are :meth:`bounds`. Outside the grid box,
    d(x) lies between ``lo(q) − |x − q|`` (and ``|x − q| + gap``, the mesh being ``gap`` inside the
    box) and ``up(q) + |x − q|``, q the nearest box point. These bounds hold everywhere, also
    across thin walls and at sharp edges where the trilinear value is far off.

    :meth:`signed_distance` is exact (the nearest face, :class:`~ddgc_bench.geometry.bvh.TriangleBVH`,
    searched within the certified upper bound, so no face is missed) wherever the bounds do not
    rule out ``|d| < exact_within`` (``Tolerances.field_exact_within``, 10 mm), and the trilinear
    value clamped into the bounds elsewhere. The sign of an exact value is the certified one where
    the bounds exclude zero, else that of the closest feature's angle-weighted pseudo-normal.
    :meth:`lower_bound` is the certified lower bound (what the point-tree culling uses).
    """

    def __init__(self, origin, spacing, values, mesh: trimesh.Trimesh, exact_within: float | None = None):
        super().__init__(origin, spacing, values)
        from ddgc_bench.config import DEFAULT_TOLERANCES
        from ddgc_bench.geometry.bvh import TriangleBVH

        self.mesh = mesh
        self._fn = np.asarray(mesh.face_normals, dtype=np.float64)
        self._bvh = TriangleBVH.from_mesh(mesh)
        self.exact_within = float(DEFAULT_TOLERANCES.field_exact_within if exact_within is None else exact_within)
        lo, hi = np.asarray(mesh.bounds, dtype=np.float64)
        #: how far inside the grid box the mesh lies at least (0 if it reaches out of the box)
        self.gap = float(max(min((lo - self.origin).min(), (self._hi - hi).min()), 0.0))

    @classmethod
    def from_grid_and_mesh(cls, grid, mesh: trimesh.Trimesh, **kw) -> "RefinedGridField":
        """From an :class:`~ddgc_bench.geometry.sdf.SdfGrid` and the mesh it was computed from."""
        return cls(grid.origin, grid.spacing, grid.values, mesh, **kw)

    def bounds(self, points):
        """Trilinear value and certified lower and upper bounds of the signed distance at
        ``points (n, 3)``: three ``(n,)`` (compiled when numba is available:
        :func:`~ddgc_bench.geometry.packed_fields.leaf_bounds`, the numbers of :meth:`bounds_numpy`)."""
        if JIT:
            if self._pack is None:
                self._pack = pack_fields([self])
            c, lo, up = leaf_bounds(self._pack, points)
            return c[:, 0], lo[:, 0], up[:, 0]
        return self.bounds_numpy(points)

    def bounds_numpy(self, points):
        """The numpy reference of :meth:`bounds` (the same operations, the same bits)."""
        p, q, t, base = self._locate(points)
        corners = self._corners(base)
        coarse, _ = trilinear_blend(corners, t)
        i0 = np.minimum(((q - self.origin) / self.spacing).astype(np.int64), self.shape - 2)
        a0 = q - (self.origin + i0 * self.spacing)
        a1 = q - (self.origin + (i0 + 1) * self.spacing)
        s0, s1 = a0 * a0, a1 * a1
        lo = np.full(len(p), -np.inf)
        up = np.full(len(p), np.inf)
        for c, (ix, iy, iz) in zip(corners, np.ndindex(2, 2, 2)):
            r = np.sqrt((s1 if ix else s0)[:, 0] + (s1 if iy else s0)[:, 1] + (s1 if iz else s0)[:, 2])
            lo = np.maximum(lo, c - r)
            up = np.minimum(up, c + r)
        d = p - q
        out = np.flatnonzero(np.any(d != 0, axis=1))
        if len(out):
            dist = np.sqrt(d[out, 0] * d[out, 0] + d[out, 1] * d[out, 1] + d[out, 2] * d[out, 2])
            coarse[out] = coarse[out] + dist
            lo[out] = np.maximum(lo[out] - dist, dist + self.gap)
            up[out] = up[out] + dist
        return coarse, lo, up

    def _exact(self, p: np.ndarray, lo: np.ndarray, up: np.ndarray):
        """Exact signed distance ``(n,)``, closest surface point ``(n, 3)`` and nearest face
        ``(n,)`` of points ``p (n, 3)`` with certified bounds ``lo, up (n,)``."""
        bound = np.maximum(np.abs(lo), np.abs(up)) * (1.0 + 1e-9) + 1e-12
        dist, face, closest, side = self._bvh.nearest(p, bound)
        sign = np.where(lo > 0, 1.0, np.where(up < 0, -1.0, side))
        return sign * dist, closest, face

    def refine(self, points, coarse: np.ndarray, lo: np.ndarray, up: np.ndarray) -> np.ndarray:
        """:meth:`signed_distance` ``(n,)`` of ``points (n, 3)`` whose :meth:`bounds` are
        ``coarse, lo, up``."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        lo, up = np.asarray(lo, np.float64), np.asarray(up, np.float64)
        out = np.minimum(np.maximum(np.asarray(coarse, np.float64), lo), up)
        near = self._near(lo, up)
        if len(near):
            out[near] = self._exact(p[near], lo[near], up[near])[0]
        return out

    def _near(self, lo: np.ndarray, up: np.ndarray) -> np.ndarray:
        """Indices where the bounds do not rule out ``|d| < exact_within``."""
        return np.flatnonzero((lo < self.exact_within) & (up > -self.exact_within))

    def signed_distance(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return self.refine(p, *self.bounds(p))

    def lower_bound(self, points) -> np.ndarray:
        """A certified lower bound of the exact signed distance, ``(n,)`` (see :meth:`bounds`;
        used to cull far points safely)."""
        return self.bounds(points)[1]

    def normals(self, points) -> np.ndarray:
        """Outward unit normals ``(n, 3)``: from the closest surface point where the distance is
        exact (the face normal on the surface), the grid's gradient elsewhere."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = super().normals(p)
        _, lo, up = self.bounds(p)
        near = self._near(lo, up)
        if len(near):
            sd, c, f = self._exact(p[near], lo[near], up[near])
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
    ``lower_bound`` method where it has one (:class:`RefinedGridField`: its certified bound),
    else its signed distance."""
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
    """The union of several fields: the minimum signed distance; normals of the nearest member.

    When every member is a plane or an SDF grid (or a transformed or united one of them), the
    union is evaluated by one compiled call, and a refined grid's exact values only where they
    can be the minimum (:func:`~ddgc_bench.geometry.packed_fields.union_value`); the result
    equals the member-wise minimum.
    """

    def __init__(self, fields: Sequence[DistanceField]):
        self.fields = list(fields)
        if not self.fields:
            raise InputError("fields: a union needs at least one distance field")
        self.lipschitz = max(f.lipschitz for f in self.fields)
        self._pack = pack_fields(self.fields) if JIT else None

    def signed_distance(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self._pack is not None:
            return union_value(self._pack, p)
        out = self.fields[0].signed_distance(p)
        for f in self.fields[1:]:
            out = np.minimum(out, f.signed_distance(p))
        return out

    def lower_bound(self, points) -> np.ndarray:
        """The minimum of the members' :func:`field_lower_bound`."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self._pack is not None:
            return union_value(self._pack, p, lower=True)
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


# ----------------------------------------------------------------------------- packing

#: concatenated grid values per tuple of grids (by identity; the entries hold the grids alive):
#: a scene's union is rebuilt for every closing, its grids are not
_FLAT_CACHE: OrderedDict = OrderedDict()
_FLAT_CACHE_SIZE = 8
_FLAT_LOCK = threading.Lock()


def pack_of(field) -> PackedFields | None:
    """The packed form of a field the compiled kernels can evaluate (a union, a grid or a
    refined grid), or None."""
    if isinstance(field, UnionField):
        return field._pack
    if isinstance(field, GridDistanceField):
        if field._pack is None:
            field._pack = pack_fields([field])
        return field._pack
    return None


def _leaves(field, local_T_frame):
    """``[(leaf field, local_T_frame (4, 4) or None)]`` of a field tree, or None if some member is
    of a kind the kernel does not know."""
    if isinstance(field, UnionField):
        out = []
        for f in field.fields:
            sub = _leaves(f, local_T_frame)
            if sub is None:
                return None
            out += sub
        return out
    if isinstance(field, TransformedField):
        inv = field._inv if local_T_frame is None else field._inv @ local_T_frame
        return _leaves(field.field, inv)
    if isinstance(field, (PlaneField, GridDistanceField)):
        return [(field, local_T_frame)]
    return None


def pack_fields(fields) -> PackedFields | None:
    """Pack a sequence of fields (planes, grids, and transformed or united ones of them) into
    :class:`~ddgc_bench.geometry.packed_fields.PackedFields`; None when a member is of another kind (e.g. MeshDistanceField)."""
    leaves = []
    for f in fields:
        sub = _leaves(f, None)
        if sub is None:
            return None
        leaves += sub
    M = len(leaves)
    posed = np.zeros(M, bool)
    rot = np.tile(np.eye(3), (M, 1, 1))
    tr = np.zeros((M, 3))
    kind = np.zeros(M, np.int64)
    height = np.zeros(M)
    origin, spacing, hi = np.zeros((M, 3)), np.ones((M, 3)), np.zeros((M, 3))
    shape = np.full((M, 3), 2, np.int64)
    strides = np.zeros((M, 3), np.int64)
    offset = np.zeros(M, np.int64)
    band = np.full(M, -np.inf)
    floor = np.full(M, -np.inf)
    grids = []
    for m, (f, T) in enumerate(leaves):
        if T is not None:
            posed[m], rot[m], tr[m] = True, T[:3, :3], T[:3, 3]
        if isinstance(f, PlaneField):
            height[m] = f.height
            continue
        kind[m] = GRID
        origin[m], spacing[m], hi[m] = f.origin, f.spacing, f._hi
        shape[m], strides[m] = f.shape, f._strides
        floor[m] = f.boundary_min
        grids.append((m, f))
        if isinstance(f, RefinedGridField):
            band[m], floor[m] = f.exact_within, f.gap
    flat, offs = _concatenated([f for _, f in grids])
    for (m, _), o in zip(grids, offs):
        offset[m] = o
    return PackedFields(tuple(f for f, _ in leaves), posed, np.ascontiguousarray(rot), tr, kind, height,
                        origin, spacing, hi, shape, strides, offset, flat, band, floor)


def _concatenated(grids: list):
    """The grids' values end to end ``(K,)`` and each grid's offset, cached by grid identity."""
    if not grids:
        return np.zeros(1), []
    if len(grids) == 1:
        return grids[0]._flat, [0]
    key = tuple(id(g) for g in grids)
    with _FLAT_LOCK:
        hit = _FLAT_CACHE.get(key)
        if hit is not None and all(a is b for a, b in zip(hit[0], grids)):
            _FLAT_CACHE.move_to_end(key)
            return hit[1], hit[2]
    sizes = [len(g._flat) for g in grids]
    offs = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64).tolist()
    flat = np.concatenate([g._flat for g in grids])
    with _FLAT_LOCK:
        _FLAT_CACHE[key] = (tuple(grids), flat, offs)
        while len(_FLAT_CACHE) > _FLAT_CACHE_SIZE:
            _FLAT_CACHE.popitem(last=False)
    return flat, offs
