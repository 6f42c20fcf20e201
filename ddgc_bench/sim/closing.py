"""The autograsp's closing loop and its point-tree queries compiled, on one object or in a scene.

:func:`~ddgc_bench.sim.autograsp.autograsp` closes many grasps at once with numpy: every cycle
poses the moving links of every finger still moving (forward kinematics of all links), walks
each link's sphere tree, bounds the surviving points and refines the candidates with the exact
nearest-face distance. Where the scene is one object's
:class:`~ddgc_bench.geometry.fields.RefinedGridField` (the canonical grasps: the target alone),
or a union that :mod:`~ddgc_bench.geometry.packed_fields` packs (the harness's scenes: the
target, the other objects posed in its frame, the table), and numba is there, the same loop runs
here, finger by finger (the fingers of one hand do not interact: each finger's links depend only
on its own joints and the fixed spread), with the same decisions in the same order:

* :func:`tree_min` is :meth:`~ddgc_bench.sim.hand_points.PointTree.query` for one pose on a
  refined field: the node walk of :func:`~ddgc_bench.geometry.packed_fields.walk_nodes`, the
  certified bounds of every point of the surviving leaves (the arithmetic of
  :func:`~ddgc_bench.geometry.packed_fields.leaf_bounds`), and the refinement
  (:meth:`~ddgc_bench.geometry.fields.RefinedGridField.refine`) of the candidates, which the
  numpy path refines all of, in increasing lower bound until no candidate left can be below the
  minimum: the returned minimum is the numpy path's value (exact below ``band``, the same mix of
  lower bounds above it);
* :func:`union_min` is the same query on a packed union: the node walk, the union's value at
  the leaf points (:func:`~ddgc_bench.geometry.packed_fields.union_value`, whose refined leaves
  are exact where they can be a point's minimum), and of those exact values only the ones that
  can still lower the pose's minimum, in increasing lower bound (the numpy path computes all of
  them; the minimum is the same number);
* :func:`close_fingers` is the cycle loop of ``autograsp`` (conservative advancement, bisection
  of a colliding step, breakaway) for each (grasp, finger);
* :func:`tree_contacts` gives the GraspIt! contact model's contact of each posed link (the point
  with the smallest signed distance below the contact threshold, ties: the first in tree order)
  without refining the link's other points.

Each exact distance is the numpy path's call (the nearest face searched within the point's
certified bound, and everything where none is within it): a search started from a tighter bound
(the last nearest face, or the running minimum) is faster but can end on the other of two faces
whose distances differ in the last bits, as box and face distances round differently.

The link poses are composed here (``hand_T_knuckle`` once per finger, then the two flexion
joints), so they differ from numpy's matrix products by rounding only (about 1e-17 m).
"""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.geometry.bvh import bvh_nearest_one, closest_side
from ddgc_bench.geometry.packed_fields import (
    VALUE,
    _kernel,
    _walk_kernel,
    box_clamp,
    cell_corners,
    corner_bounds,
    trilinear,
)
from ddgc_bench.jit import jit

__all__ = ["field_arrays", "union_arrays", "scene_arrays", "scratch_arrays", "tree_arrays", "tree_min",
           "tree_min_batch", "union_min", "union_min_batch", "close_fingers", "tree_contacts", "UnionScratch"]

#: a candidate whose lower bound is this far (m) above the running minimum cannot be below it,
#: rounding of the exact distance included (rounding is ~1e-17 m at object scale)
_MARGIN = 1.0e-13


def field_arrays(field) -> tuple:
    """The arrays of a :class:`~ddgc_bench.geometry.fields.RefinedGridField` for the kernels:
    ``(origin, spacing, hi, shape, strides, flat, gap, exact_within)`` and the BVH's
    ``(lo, hi, child, start, count, order, table, vertex normals, edge normals)``."""
    grid = (field.origin, field.spacing, field._hi, np.asarray(field.shape, np.int64),
            field._strides, field._flat, float(field.gap), float(field.exact_within))
    bvh = field._bvh
    return grid, (*bvh.nodes, bvh.table, bvh.vertex_normals, bvh.edge_normals)


def union_arrays(pack) -> tuple:
    """The arrays of a :class:`~ddgc_bench.geometry.packed_fields.PackedFields` union for the
    kernels: ``(leaf arrays, BVHs)``, the leaf arrays as :meth:`PackedFields.arrays` gives them
    and the refined leaves' hierarchies end to end, ``(lo, hi, child, start, count, order, table,
    vertex normals, edge normals, node offsets, order offsets, face offsets)``, leaf m's in
    ``[offsets[m], offsets[m + 1])`` (empty for planes and plain grids)."""
    bvhs = [f._bvh if pack.band[m] > -np.inf else None for m, f in enumerate(pack.fields)]
    real = [b for b in bvhs if b is not None]
    rows = real[0].table.shape[0] if real else 1

    def cat(get, empty, axis=0):
        if not real:
            return empty
        return np.ascontiguousarray(np.concatenate([get(b) for b in real], axis=axis))

    def offsets(size):
        return np.concatenate([[0], np.cumsum([size(b) if b is not None else 0 for b in bvhs])]).astype(np.int64)

    i64 = np.zeros(0, np.int64)
    bvh = tuple(cat(lambda b, k=k: b.nodes[k], e) for k, e in
                enumerate((np.zeros((0, 3)), np.zeros((0, 3)), i64, i64, i64, i64)))
    bvh += (cat(lambda b: b.table, np.zeros((rows, 0)), axis=1),
            cat(lambda b: b.vertex_normals, np.zeros((0, 3, 3))),
            cat(lambda b: b.edge_normals, np.zeros((0, 3, 3))),
            offsets(lambda b: len(b.nodes[0])), offsets(lambda b: len(b.nodes[5])),
            offsets(lambda b: b.table.shape[1]))
    return pack.arrays(), bvh


_I64 = np.zeros(0, np.int64)
#: the unused half of :func:`scene_arrays` (the kernels take both kinds of scene, one of them empty)
_NO_GRID = (np.zeros(3), np.ones(3), np.zeros(3), np.full(3, 2, np.int64), np.zeros(3, np.int64), np.zeros(1),
            0.0, 0.0)
_NO_BVH = (np.zeros((0, 3)), np.zeros((0, 3)), _I64, _I64, _I64, _I64, np.zeros((1, 0)), np.zeros((0, 3, 3)),
           np.zeros((0, 3, 3)))
_NO_UNION = ((np.zeros(0, np.bool_), np.zeros((0, 3, 3)), np.zeros((0, 3)), _I64, np.zeros(0), np.zeros((0, 3)),
              np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3), np.int64), _I64,
              np.zeros(1), np.zeros(0), np.zeros(0)),
             (*_NO_BVH, np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(1, np.int64)))


def scene_arrays(refined=None, pack=None) -> tuple:
    """``(grid, bvh, union)`` for the kernels of a scene that is one refined field
    (:func:`field_arrays`, with an empty union) or a packed union (:func:`union_arrays`, with an
    unused grid and bvh)."""
    if refined is not None:
        return (*field_arrays(refined), _NO_UNION)
    return (_NO_GRID, _NO_BVH, union_arrays(pack))


def scratch_arrays(tree: tuple, union: tuple) -> tuple:
    """``(Scratch, UnionScratch)`` arrays of one tree for the kernels of :func:`close_fingers`."""
    return Scratch(tree).arrays, UnionScratch(tree, max(len(union[0][0]), 1)).arrays


def tree_arrays(tree) -> tuple:
    """The arrays of a :class:`~ddgc_bench.sim.hand_points.PointTree` for the kernels:
    ``(points, leaf, centres, offsets, radii, fan, n_levels, real)``."""
    lv = tree.node_levels
    return (np.ascontiguousarray(tree.points), int(tree.leaf), lv.centres, lv.offsets, lv.radii,
            lv.fan, len(lv.fan), np.ascontiguousarray(tree.real))


@jit
def _coarse(x, y, z, grid):
    """The refined grid's trilinear value at one point (plus the distance to the box outside it)."""
    origin, spacing, hi, shape, strides, flat, _, _ = grid
    qx, qy, qz, dist, outside = box_clamp(x, y, z, origin[0], origin[1], origin[2], hi[0], hi[1], hi[2])
    _, _, _, tx, ty, tz, c = cell_corners(qx, qy, qz, origin[0], origin[1], origin[2], spacing[0],
                                          spacing[1], spacing[2], shape[0], shape[1], shape[2],
                                          strides[0], strides[1], 0, flat)
    v = trilinear(c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], tx, ty, tz)[0]
    return v + dist if outside else v


@jit
def _refine(x, y, z, lo, up, grid, bvh, stack):
    """:meth:`~ddgc_bench.geometry.fields.RefinedGridField.refine` of one point with bounds
    ``lo, up``: the exact signed distance where the bounds do not rule out ``|d| <
    exact_within`` (the nearest face searched within the certified bound, as there), else the
    coarse value clamped into the bounds."""
    ew = grid[7]
    if not (lo < ew and up > -ew):
        return min(max(_coarse(x, y, z, grid), lo), up)
    nlo, nhi, child, start, count, order, T, VN, EN = bvh
    bound = max(abs(lo), abs(up)) * (1.0 + 1e-9) + 1e-12
    f, dd = bvh_nearest_one(x, y, z, bound * bound, nlo, nhi, child, start, count, order, T, stack)
    if f < 0:
        f, dd = bvh_nearest_one(x, y, z, np.inf, nlo, nhi, child, start, count, order, T, stack)
    dist = math.sqrt(dd)
    if lo > 0.0:
        return dist
    if up < 0.0:
        return -dist
    return closest_side(x, y, z, T, VN, EN, f)[3] * dist


@jit
def _walk(R, t, tree, L, band, grid, cur, nxt, P, CS, Q, IX, D, LO, UP):
    """The node levels of the sphere tree for one pose: the leaf nodes left (in ``cur`` or
    ``nxt``, returned) and their count, and the smallest lower bound of the culled nodes.
    Each level's node centres are bounded together (:func:`_bound_points`)."""
    _, _, centres, offsets, radii, fan, n_levels, _ = tree
    lower = np.inf
    cur[0] = 0
    n = 1
    for li in range(n_levels):
        for i in range(n):
            c = offsets[li] + cur[i]
            P[i, 0] = ((R[0, 0] * centres[c, 0] + R[0, 2] * centres[c, 2]) + R[0, 1] * centres[c, 1]) + t[0]
            P[i, 1] = ((R[1, 0] * centres[c, 0] + R[1, 2] * centres[c, 2]) + R[1, 1] * centres[c, 1]) + t[1]
            P[i, 2] = ((R[2, 0] * centres[c, 0] + R[2, 2] * centres[c, 2]) + R[2, 1] * centres[c, 1]) + t[2]
        _bound_points(P, n, grid, CS, Q, IX, D, LO, UP)
        k = 0
        for i in range(n):
            lb = LO[i] - L * radii[offsets[li] + cur[i]]
            if lb >= band:
                lower = min(lower, lb)
            else:
                for j in range(fan[li]):
                    nxt[k] = cur[i] * fan[li] + j
                    k += 1
        cur, nxt = nxt, cur
        n = k
    return cur, n, lower


@jit
def _bound_points(P, m, grid, CS, Q, IX, D, LO, UP):
    """The certified bounds ``LO``, ``UP`` of the points ``P[:m]`` (those of
    :func:`~ddgc_bench.geometry.packed_fields.leaf_bounds`, the same numbers). Two passes: the
    grid lookups point by point, then the corner distances and bounds in a loop that the compiler
    vectorises (most of the work of a query)."""
    origin, spacing, hi, shape, strides, flat, floor, _ = grid
    for i in range(m):
        qx, qy, qz, dist, outside = box_clamp(P[i, 0], P[i, 1], P[i, 2], origin[0], origin[1],
                                              origin[2], hi[0], hi[1], hi[2])
        ix, iy, iz, _, _, _, c = cell_corners(qx, qy, qz, origin[0], origin[1], origin[2], spacing[0],
                                              spacing[1], spacing[2], shape[0], shape[1], shape[2],
                                              strides[0], strides[1], 0, flat)
        CS[0, i], CS[1, i], CS[2, i], CS[3, i], CS[4, i], CS[5, i], CS[6, i], CS[7, i] = c
        Q[0, i], Q[1, i], Q[2, i] = qx, qy, qz
        IX[0, i], IX[1, i], IX[2, i] = ix, iy, iz  # (as floats: exact, and the next loop vectorises)
        D[i] = dist if outside else -1.0
    for i in range(m):
        lo, up = corner_bounds((CS[0, i], CS[1, i], CS[2, i], CS[3, i], CS[4, i], CS[5, i], CS[6, i],
                                CS[7, i]), Q[0, i], Q[1, i], Q[2, i], IX[0, i], IX[1, i], IX[2, i],
                               origin[0], origin[1], origin[2], spacing[0], spacing[1], spacing[2])
        d = D[i]
        out = d >= 0.0  # outside the grid box: 1-Lipschitz from the box, mesh floor inside it
        LO[i] = max(lo - d, d + floor) if out else lo
        UP[i] = up + d if out else up


@jit
def _pose_leaves(R, t, tree, nodes, n, P):
    """The points of the leaf blocks ``nodes[:n]`` posed by ``R``, ``t`` into ``P`` (summed as
    :func:`~ddgc_bench.sim.hand_points.leaf_points` sums them); returns the number of points."""
    pts, leaf = tree[0], tree[1]
    m = 0
    for a in range(n):
        base = nodes[a] * leaf
        for p in range(leaf):
            x, y, z = pts[base + p, 0], pts[base + p, 1], pts[base + p, 2]
            P[m, 0] = ((R[0, 0] * x + R[0, 2] * z) + R[0, 1] * y) + t[0]
            P[m, 1] = ((R[1, 0] * x + R[1, 2] * z) + R[1, 1] * y) + t[1]
            P[m, 2] = ((R[2, 0] * x + R[2, 2] * z) + R[2, 1] * y) + t[2]
            m += 1
    return m


@jit
def _leaf_bounds(R, t, tree, grid, nodes, n, P, CS, Q, IX, D, LO, UP):
    """Pose the points of ``nodes[:n]`` (into ``P``) and bound them (:func:`_bound_points`);
    returns the number of points."""
    m = _pose_leaves(R, t, tree, nodes, n, P)
    _bound_points(P, m, grid, CS, Q, IX, D, LO, UP)
    return m


@jit
def _select(LO, cand, j, nc):
    """Move the candidate with the smallest lower bound of ``cand[j:nc]`` to position j and
    return it (the candidates are refined in increasing lower bound, usually one or two)."""
    b = j
    for q in range(j + 1, nc):
        if LO[cand[q]] < LO[cand[b]]:
            b = q
    cand[j], cand[b] = cand[b], cand[j]
    return cand[j]


class Scratch:
    """Work arrays of the kernels for one tree (sized for its largest query)."""

    def __init__(self, tree: tuple):
        n_nodes = max(len(tree[0]) // tree[1], 1)
        n_pts = len(tree[0])
        self.arrays = (np.empty(n_nodes, np.int64), np.empty(n_nodes, np.int64),
                       np.empty((n_pts, 3)), np.empty((8, n_pts)), np.empty((3, n_pts)),
                       np.empty((3, n_pts)),
                       np.empty(n_pts), np.empty(n_pts), np.empty(n_pts),
                       np.empty(n_pts, np.int64), np.empty(128, np.int64))


@jit
def tree_min(R, t, tree, L, band, grid, bvh, scratch):
    """The minimum signed distance of the tree's points posed by ``R (3, 3)``, ``t (3,)``:
    :meth:`~ddgc_bench.sim.hand_points.PointTree.query`'s value on a refined field (exact where
    below ``band``, else the same lower bound)."""
    cur, nxt, P, CS, Q, IX, D, LO, UP, cand, stack = scratch
    nodes, n, lower = _walk(R, t, tree, L, band, grid, cur, nxt, P, CS, Q, IX, D, LO, UP)
    if n == 0:
        return lower
    m = _leaf_bounds(R, t, tree, grid, nodes, n, P, CS, Q, IX, D, LO, UP)
    upper = np.inf
    for i in range(m):
        upper = min(upper, UP[i])
    # the numpy path refines every point with lo < band and lo <= upper ("todo") and keeps the
    # lower bound of the others: the minimum is min(refined todo, lo of the others, lower)
    other = lower
    nc = 0
    for i in range(m):
        if LO[i] < band and LO[i] <= upper:
            cand[nc] = i
            nc += 1
        else:
            other = min(other, LO[i])
    if nc == 0:
        return other
    best = np.inf
    for j in range(nc):
        i = _select(LO, cand, j, nc)
        cutoff = min(best, other)
        if LO[i] > cutoff + _MARGIN:  # every later one has an exact value above it
            break
        best = min(best, _refine(P[i, 0], P[i, 1], P[i, 2], LO[i], UP[i], grid, bvh, stack))
    return min(best, other)


@jit
def tree_min_batch(rot, tr, tree, L, band, grid, bvh, scratch):
    """:func:`tree_min` of ``R`` poses ``rot (R, 3, 3)``, ``tr (R, 3)`` -> ``(R,)``."""
    out = np.empty(rot.shape[0])
    for r in range(rot.shape[0]):
        out[r] = tree_min(rot[r], tr[r], tree, L, band, grid, bvh, scratch)
    return out


@jit
def tree_contacts(rot, tr, tree, L, band, threshold, grid, bvh, scratch, point, dist):
    """Per pose ``rot (R, 3, 3)``, ``tr (R, 3)``, the GraspIt! model's contact: of the real tree
    points with signed distance below ``threshold``, the one with the smallest (ties: the first
    in tree order) -> ``found (R,) bool``, its posed coordinates in ``point (R, 3)`` and its
    signed distance in ``dist (R,)``. ``threshold <= band``."""
    cur, nxt, P, CS, Q, IX, D, LO, UP, cand, stack = scratch
    real = tree[7]
    leaf = tree[1]
    found = np.zeros(rot.shape[0], np.bool_)
    for r in range(rot.shape[0]):
        nodes, n, _ = _walk(rot[r], tr[r], tree, L, band, grid, cur, nxt, P, CS, Q, IX, D, LO, UP)
        if n == 0:
            continue
        m = _leaf_bounds(rot[r], tr[r], tree, grid, nodes, n, P, CS, Q, IX, D, LO, UP)
        nc = 0
        for i in range(m):
            if LO[i] < threshold + _MARGIN and real[nodes[i // leaf] * leaf + i % leaf]:
                cand[nc] = i
                nc += 1
        if nc == 0:
            continue
        best, bi = threshold, -1
        for j in range(nc):
            i = _select(LO, cand, j, nc)
            if LO[i] > best + _MARGIN:
                break
            v = _refine(P[i, 0], P[i, 1], P[i, 2], LO[i], UP[i], grid, bvh, stack)
            if v < best or (v == best and bi >= 0 and i < bi):
                best, bi = v, i
        if bi >= 0:
            found[r] = True
            point[r, 0], point[r, 1], point[r, 2] = P[bi, 0], P[bi, 1], P[bi, 2]
            dist[r] = best
    return found


class UnionScratch:
    """Work arrays of :func:`union_min` for one tree on a union of M leaves."""

    def __init__(self, tree: tuple, M: int):
        n_nodes = max(len(tree[0]) // tree[1], 1)
        n_pts = len(tree[0])
        self.arrays = (np.empty((1, 3, 3)), np.empty((1, 3)), np.empty(1),
                       *(np.empty(n_nodes, np.int64) for _ in range(4)),
                       np.empty((n_pts, 3)), np.empty((n_pts, M)), np.empty((n_pts, M)),
                       np.empty((n_pts, M)), np.empty(n_pts), np.empty((n_pts, M), np.bool_),
                       np.empty(n_pts * M, np.int64), np.empty(n_pts * M, np.int64), np.empty(128, np.int64))


@jit
def _union_refine(m, x, y, z, lo, up, leaves, bvh, stack):
    """Leaf m's :meth:`~ddgc_bench.geometry.fields.RefinedGridField.refine` at a point of the
    union's frame whose bounds ``lo, up`` do not rule out ``|d| < band``: the exact signed
    distance, at the leaf coordinates :meth:`~ddgc_bench.geometry.packed_fields.PackedFields.local`
    computes (the nearest face searched within the certified bound, as there)."""
    posed, rot, tr = leaves[0], leaves[1], leaves[2]
    if posed[m]:
        lx = rot[m, 0, 0] * x + rot[m, 0, 1] * y + rot[m, 0, 2] * z + tr[m, 0]
        ly = rot[m, 1, 0] * x + rot[m, 1, 1] * y + rot[m, 1, 2] * z + tr[m, 1]
        lz = rot[m, 2, 0] * x + rot[m, 2, 1] * y + rot[m, 2, 2] * z + tr[m, 2]
    else:
        lx, ly, lz = x, y, z
    nlo, nhi, child, start, count, order, T, VN, EN, no, oo, fo = bvh
    a, b, c, d, e, f = no[m], no[m + 1], oo[m], oo[m + 1], fo[m], fo[m + 1]
    Tm = T[:, e:f]
    bound = max(abs(lo), abs(up)) * (1.0 + 1e-9) + 1e-12
    face, dd = bvh_nearest_one(lx, ly, lz, bound * bound, nlo[a:b], nhi[a:b], child[a:b], start[a:b],
                               count[a:b], order[c:d], Tm, stack)
    if face < 0:
        face, dd = bvh_nearest_one(lx, ly, lz, np.inf, nlo[a:b], nhi[a:b], child[a:b], start[a:b],
                                   count[a:b], order[c:d], Tm, stack)
    dist = math.sqrt(dd)
    if lo > 0.0:
        return dist
    if up < 0.0:
        return -dist
    return closest_side(lx, ly, lz, Tm, VN[e:f], EN[e:f], face)[3] * dist


@jit
def union_min(R, t, tree, L, band, union, scratch):
    """:meth:`~ddgc_bench.sim.hand_points.PointTree.query`'s minimum on a packed union for the
    tree posed by ``R (3, 3)``, ``t (3,)``: the node walk of
    :func:`~ddgc_bench.geometry.packed_fields.walk_nodes`, the union's value at the points of
    the leaves left (:func:`~ddgc_bench.geometry.packed_fields.union_value`: every leaf's value,
    a refined leaf's exact one where it can be the minimum), and of those exact values only the
    ones that can lower the minimum, in increasing lower bound: the same minimum."""
    leaves, bvh = union
    rot1, tr1, low1, cur_r, cur_n, nxt_r, nxt_n, P, coarse, lo, up, val, need, ci, cm, stack = scratch
    _, _, centres, offsets, radii, fan, n_levels, _ = tree
    for a in range(3):
        for b in range(3):
            rot1[0, a, b] = R[a, b]
        tr1[0, a] = t[a]
    low1[0] = np.inf
    n = _walk_kernel(rot1, tr1, centres, offsets, radii, fan, n_levels, L, band, *leaves, low1,
                     cur_r, cur_n, nxt_r, nxt_n)
    lower = low1[0]
    if n == 0:
        return lower
    m = _pose_leaves(R, t, tree, cur_n if n_levels % 2 == 0 else nxt_n, n, P)
    _kernel(P[:m], VALUE, *leaves, coarse[:m], lo[:m], up[:m], val[:m], need[:m])
    other = lower
    nc = 0
    M = need.shape[1]
    for i in range(m):
        other = min(other, val[i])
        for k in range(M):
            if need[i, k]:
                ci[nc], cm[nc] = i, k
                nc += 1
    best = np.inf
    for j in range(nc):
        b = j
        for q in range(j + 1, nc):  # the candidate of smallest lower bound next
            if lo[ci[q], cm[q]] < lo[ci[b], cm[b]]:
                b = q
        ci[j], ci[b] = ci[b], ci[j]
        cm[j], cm[b] = cm[b], cm[j]
        i, k = ci[j], cm[j]
        if lo[i, k] > min(best, other) + _MARGIN:  # every later one has an exact value above it
            break
        best = min(best, _union_refine(k, P[i, 0], P[i, 1], P[i, 2], lo[i, k], up[i, k], leaves, bvh, stack))
    return min(best, other)


@jit
def union_min_batch(rot, tr, tree, L, band, union, scratch):
    """:func:`union_min` of ``R`` poses ``rot (R, 3, 3)``, ``tr (R, 3)`` -> ``(R,)``."""
    out = np.empty(rot.shape[0])
    for r in range(rot.shape[0]):
        out[r] = union_min(rot[r], tr[r], tree, L, band, union, scratch)
    return out


@jit
def _link_min(R, t, tree, L, band, grid, bvh, union, scratch):
    """:func:`tree_min` on a refined field, or :func:`union_min` where ``union`` has leaves."""
    if len(union[0][0]) > 0:
        return union_min(R, t, tree, L, band, union, scratch[1])
    return tree_min(R, t, tree, L, band, grid, bvh, scratch[0])


@jit
def _dh(q, dh, j, out):
    """The DH transform ``Rz(q + θ0)·Tz(d)·Tx(a)·Rx(α)`` of joint j into ``out (4, 4)``."""
    th = q + dh[j, 0]
    ct, st = math.cos(th), math.sin(th)
    ca, sa = math.cos(dh[j, 3]), math.sin(dh[j, 3])
    a, d = dh[j, 2], dh[j, 1]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = ct, -st * ca, st * sa, a * ct
    out[1, 0], out[1, 1], out[1, 2], out[1, 3] = st, ct * ca, -ct * sa, a * st
    out[2, 0], out[2, 1], out[2, 2], out[2, 3] = 0.0, sa, ca, d
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@jit
def _mul(A, B, out):
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += A[i, k] * B[k, j]
            out[i, j] = s


@jit
def _finger_eval(K, qp, qd, jp, jd, dh, ps, prox, dist, L, band, grid, bvh, union, sp, sd, work):
    """Min signed distances (proximal, distal) of one finger with knuckle frame ``K (4, 4)`` at
    joints (qp, qd); the proximal one is inf where ``ps`` (held: not evaluated)."""
    A, Tp, Td = work[0], work[1], work[2]
    _dh(qp, dh, jp, A)
    _mul(K, A, Tp)
    _dh(qd, dh, jd, A)
    _mul(Tp, A, Td)
    md = _link_min(Td[:3, :3], Td[:3, 3], dist, L, band, grid, bvh, union, sd)
    mp = np.inf
    if not ps:
        mp = _link_min(Tp[:3, :3], Tp[:3, 3], prox, L, band, grid, bvh, union, sp)
    return mp, md


@jit
def close_fingers(K, fingers, theta, qp, qd, prox_stop, done, stopped, dmin_p, dmin_d, iters,
                  jp, jd, dh, upper, prox, dist, grid, bvh, union, sp, sd, params):
    """The autograsp cycles of every (grasp, finger) ``fingers (n, 2)`` not done, in place on the
    ``(B, 3)`` state arrays (``iters``: cycles each finger ran). ``K (B, 3, 4, 4)``: the knuckle
    frames (world_T_hand · base · spread joint); jp, jd ``(3,)``: proximal and distal joint of
    each finger; dh ``(8, 4)``; upper ``(3,)`` DOF limits; the scene: a refined field's
    ``grid, bvh`` (:func:`field_arrays`), or a union's arrays (:func:`union_arrays`; then grid
    and bvh are unused); sp, sd: ``(Scratch, UnionScratch)`` arrays of the proximal and distal
    trees; params: ``(L, band, thr, bisect tol, step, ratio, v_prox, v_full, v_break,
    max_cycles, bisect_iters)``."""
    L, band, thr, tol, step, ratio, v_prox, v_full, v_break, max_cycles, n_bisect = params
    work = np.empty((3, 4, 4))
    for a in range(fingers.shape[0]):
        b, f = fingers[a, 0], fingers[a, 1]
        Kb = K[b, f]
        it = 0
        while it < max_cycles and not done[b, f]:
            it += 1
            th, ps = theta[b, f], prox_stop[b, f]
            safe = dmin_d[b, f] / (L * (v_break if ps else v_full))
            if not ps:
                safe = min(safe, dmin_p[b, f] / (L * v_prox))
            k = max(np.floor(safe / step), 1.0)
            th1 = min(th + k * step, upper[f])
            qpe = qp[b, f] if ps else th1
            mp, md = _finger_eval(Kb, qpe, th1 * ratio, jp[f], jd[f], dh, ps, prox, dist, L, band,
                                  grid, bvh, union, sp, sd, work)
            cp1 = (not ps) and mp < 0.0
            cd1 = md < 0.0
            touch_p, touch_d = False, False
            if cp1 or cd1:  # bisect the step (autograsp.self_bisect, one finger)
                lo, hi = 0.0, 1.0
                mp_lo, md_lo = dmin_p[b, f], dmin_d[b, f]
                hp, hd = cp1, cd1
                width = th1 - th
                for _ in range(n_bisect):
                    mid = 0.5 * (lo + hi)
                    te = th + mid * width
                    qpe = qp[b, f] if ps else te
                    mpm, mdm = _finger_eval(Kb, qpe, te * ratio, jp[f], jd[f], dh, ps, prox, dist,
                                            L, band, grid, bvh, union, sp, sd, work)
                    cp = (not ps) and mpm < 0.0
                    cd = mdm < 0.0
                    near = False
                    if cp or cd:
                        hi = mid
                        hp, hd = cp, cd
                    else:
                        lo = mid
                        mp_lo, md_lo = mpm, mdm
                        near = min(np.inf if ps else mpm, mdm) <= tol
                    if near or (hi - lo) * width < 1e-9:
                        break
                close = min(np.inf if ps else mp_lo, md_lo) <= tol
                th1, mp, md = th + lo * width, mp_lo, md_lo
                touch_p, touch_d = hp and not close, hd and not close
            theta[b, f] = th1
            if not ps:
                qp[b, f] = th1
                dmin_p[b, f] = mp
            qd[b, f] = th1 * ratio
            dmin_d[b, f] = md
            if (not ps) and (mp < thr or touch_p):
                prox_stop[b, f] = True
            contact_d = md < thr or touch_d
            if contact_d:
                stopped[b, f] = True
            if contact_d or th1 >= upper[f] - 1e-12:
                done[b, f] = True
        iters[b, f] = it
