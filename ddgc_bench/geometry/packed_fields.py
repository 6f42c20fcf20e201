"""Packed distance fields: the coarse values of many posed grids and planes in one compiled call.

A finger closing in a scene is stopped by several fields at once (the target, the other objects
posed in the target's frame, the table): a :class:`~ddgc_bench.geometry.fields.UnionField`.
Evaluated member by member, each query costs a handful of numpy calls per member, and at the small
batches of a planner's closings that overhead is most of the time. :class:`PackedFields` holds
such a union flattened into *leaves* (a plane or an SDF grid, each with its ``local_T_frame``
pose; :func:`~ddgc_bench.geometry.fields.pack_fields` builds it) and evaluates every leaf's coarse
value (the plane's exact value, the grid's trilinear value) at every point in one numba kernel,
:func:`coarse_values`; for :class:`~ddgc_bench.geometry.fields.RefinedGridField` leaves also
their certified (Lipschitz) bounds, :func:`leaf_bounds`. The exact nearest-face distances of
refined leaves are computed only for the points and leaves that can hold the minimum
(:func:`union_value`). :func:`walk_nodes` runs the node levels of a hand sphere-tree query
(:meth:`~ddgc_bench.sim.hand_points.PointTree.query`) on packed fields in one call.

The kernel repeats :class:`~ddgc_bench.geometry.fields.GridDistanceField`'s arithmetic operation
for operation, so an unposed grid gives bitwise the same values as the numpy path; posed leaves
differ from ``TransformedField`` only by the rounding of the 3×3 rotation (a few 1e-18 m).
Without numba the callers keep to their numpy paths. This module knows no field classes (a
refined leaf's exact values come from its own ``refine`` method), so the fields import it and not
the other way round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ddgc_bench.jit import jit

__all__ = ["PackedFields", "PLANE", "GRID", "trilinear", "box_clamp", "cell_corners", "corner_bounds",
           "coarse_values", "leaf_bounds", "union_value", "walk_nodes"]

PLANE, GRID = 0, 1  #: leaf kinds


@jit
def trilinear(c000, c001, c010, c011, c100, c101, c110, c111, tx, ty, tz):
    """Trilinear interpolation in a grid cell, the one written in the package.

    c000 … c111: the cell's 8 corner values (index order x, y, z); tx, ty, tz: the position in
    the cell, each in [0, 1]. Blends along z first, then y, then x, and returns the value and the
    partial blends ``(value, c00, c01, c10, c11, c0, c1)``, from which the gradient follows.
    The compiled kernels call it on scalars; the numpy paths call the same Python function
    uncompiled on ``(n,)`` arrays (:data:`trilinear_arrays`), so every path rounds alike.
    """
    c00 = c000 + (c001 - c000) * tz
    c01 = c010 + (c011 - c010) * tz
    c10 = c100 + (c101 - c100) * tz
    c11 = c110 + (c111 - c110) * tz
    c0 = c00 + (c01 - c00) * ty
    c1 = c10 + (c11 - c10) * ty
    return c0 + (c1 - c0) * tx, c00, c01, c10, c11, c0, c1


#: :func:`trilinear` as plain Python, for numpy arrays (numba's dispatcher keeps it as ``py_func``)
trilinear_arrays = getattr(trilinear, "py_func", trilinear)


@jit
def box_clamp(x, y, z, ox, oy, oz, hx, hy, hz):
    """A point clamped into a grid's box ``[o, h]``: ``(qx, qy, qz, distance to the box,
    outside)`` (the distance is 0 inside)."""
    qx = min(max(x, ox), hx)
    qy = min(max(y, oy), hy)
    qz = min(max(z, oz), hz)
    dx, dy, dz = x - qx, y - qy, z - qz
    outside = dx != 0.0 or dy != 0.0 or dz != 0.0
    dist = math.sqrt(dx * dx + dy * dy + dz * dz) if outside else 0.0
    return qx, qy, qz, dist, outside


@jit
def cell_corners(qx, qy, qz, ox, oy, oz, sx_, sy_, sz_, nx, ny, nz, sx, sy, base, flat):
    """The grid cell of a point ``q`` inside the box (origin o, spacing s, shape n, strides sx,
    sy (z: 1), values ``flat[base:]``): ``(ix, iy, iz, tx, ty, tz, corners)`` with the cell's
    8 corner values in :func:`trilinear`'s order."""
    fx = (qx - ox) / sx_
    fy = (qy - oy) / sy_
    fz = (qz - oz) / sz_
    ix = min(np.int64(fx), nx - 2)
    iy = min(np.int64(fy), ny - 2)
    iz = min(np.int64(fz), nz - 2)
    b = base + ix * sx + iy * sy + iz
    c = (flat[b], flat[b + 1], flat[b + sy], flat[b + sy + 1],
         flat[b + sx], flat[b + sx + 1], flat[b + sx + sy], flat[b + sx + sy + 1])
    return ix, iy, iz, fx - ix, fy - iy, fz - iz, c


@jit
def corner_bounds(c, qx, qy, qz, ix, iy, iz, ox, oy, oz, sx_, sy_, sz_):
    """Certified bounds ``(lo, up)`` of an exact signed distance at ``q`` from the exact values
    ``c`` (8, :func:`cell_corners`' order) at the corners of its cell ``(ix, iy, iz)``: the
    distance is 1-Lipschitz, so each corner k bounds it by ``c_k ∓ |q − node_k|``."""
    ax0 = qx - (ox + ix * sx_)
    ax1 = qx - (ox + (ix + 1) * sx_)
    ay0 = qy - (oy + iy * sy_)
    ay1 = qy - (oy + (iy + 1) * sy_)
    az0 = qz - (oz + iz * sz_)
    az1 = qz - (oz + (iz + 1) * sz_)
    xx0, xx1, yy0, yy1 = ax0 * ax0, ax1 * ax1, ay0 * ay0, ay1 * ay1
    zz0, zz1 = az0 * az0, az1 * az1
    r000 = math.sqrt(xx0 + yy0 + zz0)
    r001 = math.sqrt(xx0 + yy0 + zz1)
    r010 = math.sqrt(xx0 + yy1 + zz0)
    r011 = math.sqrt(xx0 + yy1 + zz1)
    r100 = math.sqrt(xx1 + yy0 + zz0)
    r101 = math.sqrt(xx1 + yy0 + zz1)
    r110 = math.sqrt(xx1 + yy1 + zz0)
    r111 = math.sqrt(xx1 + yy1 + zz1)
    # max() and min() of the eight, as selects (the first of equal ones, as max() keeps), which
    # a loop over points can vectorise
    lo = _first_max(_first_max(_first_max(_first_max(_first_max(_first_max(_first_max(
        c[0] - r000, c[1] - r001), c[2] - r010), c[3] - r011), c[4] - r100), c[5] - r101),
        c[6] - r110), c[7] - r111)
    up = _first_min(_first_min(_first_min(_first_min(_first_min(_first_min(_first_min(
        c[0] + r000, c[1] + r001), c[2] + r010), c[3] + r011), c[4] + r100), c[5] + r101),
        c[6] + r110), c[7] + r111)
    return lo, up


@jit
def _first_max(a, b):
    """``max(a, b)``: a unless b is greater."""
    return b if b > a else a  # noqa: FURB136 - a select, which loops vectorise


@jit
def _first_min(a, b):
    """``min(a, b)``: a unless b is smaller."""
    return b if b < a else a  # noqa: FURB136 - a select, which loops vectorise

COARSE, VALUE, LOWER, BOUNDS = 0, 1, 2, 3


@jit
def _kernel(P, mode, posed, rot, tr, kind, height, origin, spacing, hi, shape, strides, offset, flat,
            band, floor, coarse, lo, up, val, need):
    """Every leaf's coarse value ``coarse (n, M)`` and certified bounds ``lo, up (n, M)`` (a
    refined grid's Lipschitz bounds; the coarse value itself for planes and plain grids).

    mode COARSE / BOUNDS: every leaf evaluated, nothing else. VALUE: val (n,) = the union's value
    over the leaves that need no exact value (a refined leaf's coarse value clamped into its
    bounds where they rule out |d| < band), need (n, M) = the refined leaves whose exact value
    can be the minimum (lo not above the smallest upper bound). LOWER: val = the union of the
    lower bounds. A grid leaf is not evaluated (its entries are inf) where the point is outside
    its box and its box bound (``floor`` plus the distance to the box: no value of the leaf there
    is below it) is above the running minimum of what is minimised. Returns the number of needs.
    (One function on purpose: a call between numba functions that passes this many arrays costs
    more than a leaf's arithmetic.)
    """
    M = kind.shape[0]
    every = mode == COARSE or mode == BOUNDS
    count = 0
    for i in range(P.shape[0]):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        umin = np.inf
        for m in range(M):
            x, y, z = px, py, pz
            if posed[m]:
                x = rot[m, 0, 0] * px + rot[m, 0, 1] * py + rot[m, 0, 2] * pz + tr[m, 0]
                y = rot[m, 1, 0] * px + rot[m, 1, 1] * py + rot[m, 1, 2] * pz + tr[m, 1]
                z = rot[m, 2, 0] * px + rot[m, 2, 1] * py + rot[m, 2, 2] * pz + tr[m, 2]
            if kind[m] == PLANE:
                v = z - height[m]
                lo_v, up_v = v, v
            else:
                qx, qy, qz, dist, outside = box_clamp(x, y, z, origin[m, 0], origin[m, 1], origin[m, 2],
                                                      hi[m, 0], hi[m, 1], hi[m, 2])
                # shrunk by a relative 1e-9 so that rounding cannot lift the bound above the value
                if (not every and outside and umin < np.inf
                        and dist * (1.0 - 1e-9) + floor[m] - 1e-12 > umin):
                    coarse[i, m] = np.inf
                    lo[i, m] = np.inf
                    up[i, m] = np.inf
                    continue
                ix, iy, iz, tx, ty, tz, c = cell_corners(
                    qx, qy, qz, origin[m, 0], origin[m, 1], origin[m, 2], spacing[m, 0], spacing[m, 1],
                    spacing[m, 2], shape[m, 0], shape[m, 1], shape[m, 2], strides[m, 0], strides[m, 1],
                    offset[m], flat)
                v = trilinear(c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], tx, ty, tz)[0]
                if outside:
                    v = v + dist
                lo_v, up_v = v, v
                if band[m] > -np.inf:  # refined: |d(q) − d(node)| <= |q − node| at each corner
                    lo_v, up_v = corner_bounds(c, qx, qy, qz, ix, iy, iz, origin[m, 0], origin[m, 1],
                                               origin[m, 2], spacing[m, 0], spacing[m, 1], spacing[m, 2])
                    if outside:  # 1-Lipschitz from q, and the mesh lies floor inside the box
                        lo_v = max(lo_v - dist, dist + floor[m])
                        up_v = up_v + dist
            coarse[i, m] = v
            lo[i, m] = lo_v
            up[i, m] = up_v
            umin = min(umin, up_v if mode == VALUE else lo_v)
        if every:
            continue
        best = np.inf
        for m in range(M):
            c = lo[i, m]
            need[i, m] = False
            if mode == VALUE:
                c = coarse[i, m]
                if band[m] > -np.inf and c < np.inf:
                    l, u = lo[i, m], up[i, m]
                    if l < band[m] and u > -band[m]:  # |d| < band not ruled out: exact
                        if l <= umin:
                            need[i, m] = True
                            count += 1
                        continue
                    c = min(max(c, l), u)
            best = min(best, c)
        val[i] = best
    return count


@dataclass(frozen=True)
class PackedFields:
    """M leaves (planes and SDF grids) packed for :func:`coarse_values`.

    fields: the leaf field objects ``(M,)`` (PlaneField, GridDistanceField or RefinedGridField);
    posed ``(M,) bool``; rot ``(M, 3, 3)`` and tr ``(M, 3)``: ``local = rot @ p + tr`` (identity
    where not posed); kind ``(M,)`` (0 plane, 1 grid); height ``(M,)`` plane heights; origin,
    spacing, hi ``(M, 3)`` and shape, strides ``(M, 3) int64`` of the grids; offset ``(M,) int64``
    into flat ``(K,)``, the concatenated grid values; band ``(M,)``: a refined leaf is exact
    where its certified bounds do not rule out ``|d| < band`` (−inf for leaves that are never
    refined); floor ``(M,)``: outside a grid's box, no value (or lower bound) of the grid is below
    floor plus the distance to the box (a plain grid: its smallest value on the box boundary; a
    refined grid: the gap between its box and the mesh's bounding box; −inf for planes).
    """

    fields: tuple
    posed: np.ndarray
    rot: np.ndarray
    tr: np.ndarray
    kind: np.ndarray
    height: np.ndarray
    origin: np.ndarray
    spacing: np.ndarray
    hi: np.ndarray
    shape: np.ndarray
    strides: np.ndarray
    offset: np.ndarray
    flat: np.ndarray
    band: np.ndarray
    floor: np.ndarray

    def __len__(self) -> int:
        return len(self.fields)

    def local(self, m: int, points: np.ndarray) -> np.ndarray:
        """``points (n, 3)`` in leaf ``m``'s own frame, summed as :func:`_kernel` (and the
        compiled closing) sum it, so every path refines a posed leaf at the same coordinates."""
        if not self.posed[m]:
            return points
        R, t = self.rot[m], self.tr[m]
        p = np.asarray(points, dtype=np.float64)
        return np.stack([R[a, 0] * p[:, 0] + R[a, 1] * p[:, 1] + R[a, 2] * p[:, 2] + t[a] for a in range(3)], axis=1)

    def arrays(self) -> tuple:
        """The leaf arrays in :func:`_kernel`'s order: ``(posed, rot, tr, kind, height, origin,
        spacing, hi, shape, strides, offset, flat, band, floor)``."""
        return (self.posed, self.rot, self.tr, self.kind, self.height, self.origin, self.spacing,
                self.hi, self.shape, self.strides, self.offset, self.flat, self.band, self.floor)


def _run(pack: PackedFields, P: np.ndarray, mode: int):
    n, M = len(P), len(pack)
    coarse, lo, up = np.empty((n, M)), np.empty((n, M)), np.empty((n, M))
    every = mode in (COARSE, BOUNDS)
    val = np.empty(0 if every else n)
    need = np.empty((0, M) if every else (n, M), bool)
    count = 0
    if n:
        count = _kernel(P, mode, *pack.arrays(), coarse, lo, up, val, need)
    return coarse, lo, up, val, need, count


def coarse_values(pack: PackedFields, points: np.ndarray) -> np.ndarray:
    """Every leaf's coarse value at every point: ``points (n, 3)`` -> ``(n, M) float64``."""
    P = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    return _run(pack, P, COARSE)[0]


def leaf_bounds(pack: PackedFields, points: np.ndarray):
    """Every leaf's coarse value and certified lower and upper bounds at every point:
    ``points (n, 3)`` -> three ``(n, M) float64`` (the bounds of a plane or plain grid are its
    value)."""
    P = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    return _run(pack, P, BOUNDS)[:3]


def union_value(pack: PackedFields, points: np.ndarray, lower: bool = False) -> np.ndarray:
    """The union of the leaves at ``points (n, 3)`` -> ``(n,)``: the minimum of each leaf's signed
    distance (a refined grid exact where its bounds do not rule out ``|d| < band``, its coarse
    value clamped into its bounds elsewhere), or with ``lower`` the minimum of each leaf's
    certified lower bound. A refined leaf's exact value is computed only where it can be the
    minimum (its lower bound not above every leaf's upper bound). The result equals the
    member-wise minimum."""
    P = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    coarse, lo, up, val, need, count = _run(pack, P, LOWER if lower else VALUE)
    if count:
        for m in np.flatnonzero(need.any(axis=0)):
            rows = np.flatnonzero(need[:, m])
            exact = pack.fields[m].refine(pack.local(m, P[rows]), coarse[rows, m], lo[rows, m], up[rows, m])
            val[rows] = np.minimum(val[rows], exact)
    return val


@jit
def _walk_kernel(rot, tr, centres, offsets, radii, fan, n_levels, L, band, posed, lrot, ltr, kind,
                 height, origin, spacing, hi, shape, strides, offset, flat, band_m, floor,
                 lower, cur_r, cur_n, nxt_r, nxt_n):
    """The node levels of :meth:`~ddgc_bench.sim.hand_points.PointTree.query` for packed
    fields: returns the number of (pose, node) pairs left at the leaf level, held in
    (cur_r, cur_n) when the number of levels is even and (nxt_r, nxt_n) otherwise."""
    n = rot.shape[0]
    M = kind.shape[0]
    for i in range(n):
        cur_r[i] = i
        cur_n[i] = 0
    for li in range(n_levels):
        P = np.empty((n, 3))
        for i in range(n):
            r, c = cur_r[i], offsets[li] + cur_n[i]
            for a in range(3):
                P[i, a] = ((rot[r, a, 0] * centres[c, 0] + rot[r, a, 2] * centres[c, 2])
                           + rot[r, a, 1] * centres[c, 1]) + tr[r, a]  # as hand_points._rotate
        coarse, lo, up = np.empty((n, M)), np.empty((n, M)), np.empty((n, M))
        val = np.empty(n)
        need = np.empty((n, M), np.bool_)
        _kernel(P, LOWER, posed, lrot, ltr, kind, height, origin, spacing, hi, shape, strides, offset,
                flat, band_m, floor, coarse, lo, up, val, need)
        k = 0
        for i in range(n):
            r = cur_r[i]
            lb = val[i] - L * radii[offsets[li] + cur_n[i]]
            if lb >= band:
                lower[r] = min(lower[r], lb)
            else:
                for j in range(fan[li]):
                    nxt_r[k] = r
                    nxt_n[k] = cur_n[i] * fan[li] + j
                    k += 1
        cur_r, nxt_r = nxt_r, cur_r
        cur_n, nxt_n = nxt_n, cur_n
        n = k
    return n


def walk_nodes(pack: PackedFields, rot: np.ndarray, tr: np.ndarray, tree, L: float, band: float):
    """Run the node levels of a point-tree query on packed fields (see ``PointTree.query``):
    ``(lower (R,), pose index (N,), node (N,))`` of the pairs left at the leaf level."""
    R = len(rot)
    lower = np.full(R, np.inf)
    n_max = R * 2 ** tree.depth
    bufs = [np.empty(n_max, np.int64) for _ in range(4)]
    lv = tree.node_levels
    nl = len(lv.fan)
    n = 0
    if R:
        n = _walk_kernel(np.ascontiguousarray(rot), np.ascontiguousarray(tr), lv.centres,
                         lv.offsets, lv.radii, lv.fan, nl, float(L), float(band), *pack.arrays(),
                         lower, *bufs)
    r_idx, nodes = (bufs[0], bufs[1]) if nl % 2 == 0 else (bufs[2], bufs[3])
    return lower, r_idx[:n].copy(), nodes[:n].copy()
