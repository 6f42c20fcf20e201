"""Compiled evaluation of one search state: pose, FK, collision, energy (numba, nopython).

The same computation as :class:`~.energy.Evaluator` (the numpy reference) for a single state,
on arrays packed once per plan by :func:`pack`:

* ``fk``: eigengrasp map and the BH8-280 DH chain (``(spread, f1, f2, f3)`` -> 9 link poses);
* ``col``: the collider's sphere-tree stages flattened into one node table (depth first here,
  breadth first in the reference: the same set of nodes is reached, so the same verdict);
* ``geo``: the stacked SDF grids of :class:`~.energy.SceneGeometry` (trilinear, in the target's
  frame), their bounding spheres and the table planes, as four arrays: the grids' values, one
  row of numbers per grid (:data:`_GRID_COLUMNS`), ``(G, 4)`` spheres and ``(P, 4)`` planes. A
  tuple of a dozen arrays cost a reference count per array at every lookup, more than the
  lookup itself;
* ``vc``: the 16 virtual contacts, μ, the 26 cheap-reject directions and the hull joggle table.

The potential quality's 3-D force hull is built here by an incremental (beneath–beyond) convex
hull of at most 128 points (largest first; a point within 1e−12 of the scale of a facet's plane
does not see it); the result is checked (Euler's formula; the nearest facet supports every
point) and on failure rebuilt from points joggled by ~1e−11 of their scale, like qhull's ``QJ``.
ε = the smallest facet offset, −1 unless it exceeds 1e−9 (as :func:`~.energy.hull_epsilon`).
"""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.geometry.packed_fields import box_clamp, cell_corners, trilinear
from ddgc_bench.jit import jit
from ddgc_bench.metrics.wrench_hull import joggled

__all__ = ["pack", "ENERGY_CODES", "evaluate_state", "workspace", "hull_epsilon_kernel"]

ENERGY_CODES = {"contact": 0, "potential_quality": 1, "guided_potential_quality": 2}
# one row per grid in ``geo[1]``: offset into the values, origin, spacing, shape, strides, upper
# corner, grid_T_object's top three rows (row-major), identity flag; integers are exact in float64
# (the z stride is kept for the record: the grids are C-ordered, cell_corners takes it as 1)
_OFFSET, _ORIGIN, _SPACING, _SHAPE, _STRIDES, _HI, _G_T_O, _IDENT = 0, 1, 4, 7, 10, 13, 16, 28
_GRID_COLUMNS = 29
_MAX_POINTS = 128
_MAX_FACES = 4096
_JOGGLE = 1.0e-11


# ----------------------------------------------------------------------------- packing (python)

def pack(scene, collider, vc_link, vc_loc, vc_normal, mu):
    """Arrays for the kernels from a :class:`~.energy.SceneGeometry` and :class:`~.energy.HandCollider`
    -> ``(fk, col, geo, vc)`` tuples (see the module notes). The scene must hold no generic fields."""
    from ddgc_bench.hand.model import BARRETT

    from .eigengrasps import EIGENGRASPS, ORIGIN
    from .energy import _DIRS

    h = BARRETT
    fk = (ORIGIN.copy(), EIGENGRASPS.copy(), h.dof_lower.copy(), h.dof_upper.copy(), h.dh.copy(),
          h.joint_dof.astype(np.int64), h.joint_ratio.copy(), h.joint_parent.astype(np.int64),
          np.array([j.chain for j in h.joints], np.int64), h.joint_link.astype(np.int64),
          h.chain_bases.copy())
    S = len(collider.stage_centre)
    sizes = [len(r) for r in collider.stage_radius]
    off = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    node_c = np.concatenate(collider.stage_centre)
    node_r = np.concatenate(collider.stage_radius)
    node_link = np.concatenate(collider.stage_link).astype(np.int64)
    cstart = np.concatenate([collider.child_start[s] + (off[s + 1] if s + 1 < S else 0) for s in range(S)])
    ccount = np.concatenate(collider.child_count).astype(np.int64)
    last = np.concatenate([np.full(sizes[s], s == S - 1) for s in range(S)])
    pts = np.ascontiguousarray(collider.points)
    leaf_c, leaf_r = collider.leaf_centre, collider.leaf_radius
    col = (node_c, node_r, node_link, cstart.astype(np.int64), ccount, last,
           np.arange(sizes[0], dtype=np.int64), pts, leaf_c, leaf_r, collider.leaf_count.astype(np.int64))
    planes = np.array([[*n, d] for n, d in scene.planes], np.float64).reshape(-1, 4)
    G = len(scene._offset)
    rows = np.zeros((G, _GRID_COLUMNS))
    rows[:, _OFFSET] = scene._offset
    rows[:, _ORIGIN:_ORIGIN + 3] = scene._origin
    rows[:, _SPACING:_SPACING + 3] = scene._spacing
    rows[:, _SHAPE:_SHAPE + 3] = scene._shape
    rows[:, _STRIDES:_STRIDES + 3] = scene._strides
    rows[:, _HI:_HI + 3] = scene._hi
    rows[:, _G_T_O:_G_T_O + 12] = np.asarray(scene._grid_T_obj)[:, :3, :].reshape(G, 12)
    rows[:, _IDENT] = scene._identity
    spheres = np.column_stack([scene.sphere_centre, scene.sphere_radius]).reshape(-1, 4)
    geo = (np.ascontiguousarray(scene._values, np.float64), rows, np.ascontiguousarray(spheres), planes)
    vc = (np.asarray(vc_link, np.int64), np.asarray(vc_loc, np.float64), np.asarray(vc_normal, np.float64),
          float(mu), _DIRS.copy())
    return fk, col, geo, vc


def workspace():
    """Scratch arrays of one kernel call (one per thread)."""
    return (np.zeros((9, 4, 4)), np.zeros(512, np.int64), np.zeros((_MAX_POINTS, 3)),
            np.zeros((_MAX_FACES, 3), np.int64), np.zeros((_MAX_FACES, 4)), np.zeros(_MAX_FACES, np.int64),
            np.zeros((3 * _MAX_FACES, 2), np.int64), np.zeros((16, 3)), np.zeros((16, 3)),
            np.zeros((_MAX_POINTS, 3)), np.random.default_rng(12345).uniform(-1.0, 1.0, (_MAX_POINTS, 3)))


# ----------------------------------------------------------------------------- pose and FK

@jit
def state_transform(x, T):
    """State ``(8,)`` -> object_T_hand written into ``T (4, 4)``."""
    st = math.sin(x[3])
    k0, k1, k2 = st * math.cos(x[4]), st * math.sin(x[4]), math.cos(x[3])
    c, s = math.cos(x[5]), math.sin(x[5])
    v = 1.0 - c
    # I + s K + (1 − c) K², K the cross-product matrix of k (as state._rotation)
    T[0, 0] = 1.0 + v * (-k1 * k1 - k2 * k2)
    T[0, 1] = -s * k2 + v * k0 * k1
    T[0, 2] = s * k1 + v * k0 * k2
    T[1, 0] = s * k2 + v * k0 * k1
    T[1, 1] = 1.0 + v * (-k0 * k0 - k2 * k2)
    T[1, 2] = -s * k0 + v * k1 * k2
    T[2, 0] = -s * k1 + v * k0 * k2
    T[2, 1] = s * k0 + v * k1 * k2
    T[2, 2] = 1.0 + v * (-k0 * k0 - k1 * k1)
    T[0, 3], T[1, 3], T[2, 3] = x[0], x[1], x[2]
    T[3, 0], T[3, 1], T[3, 2], T[3, 3] = 0.0, 0.0, 0.0, 1.0


@jit
def _mul(A, B, out):
    for i in range(3):
        for j in range(4):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
        out[i, 3] += A[i, 3]
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@jit
def link_poses(x, fk, links):
    """State ``(8,)`` -> object_T_link ``(9, 4, 4)`` into ``links``."""
    origin, eg, dlo, dhi, dh, jdof, jratio, jparent, jchain, jlink, bases = fk
    dof = np.empty(4)
    for i in range(4):
        v = origin[i] + x[6] * eg[0, i] + x[7] * eg[1, i]
        dof[i] = min(max(v, dlo[i]), dhi[i])
    H = np.empty((4, 4))
    state_transform(x, H)
    for r in range(4):
        for c in range(4):
            links[0, r, c] = H[r, c]
    frames = np.empty((8, 4, 4))
    A = np.zeros((4, 4))
    for j in range(8):
        th = dof[jdof[j]] * jratio[j] + dh[j, 0]
        d, a, al = dh[j, 1], dh[j, 2], dh[j, 3]
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
        A[0, 0], A[0, 1], A[0, 2], A[0, 3] = ct, -st * ca, st * sa, a * ct
        A[1, 0], A[1, 1], A[1, 2], A[1, 3] = st, ct * ca, -ct * sa, a * st
        A[2, 0], A[2, 1], A[2, 2], A[2, 3] = 0.0, sa, ca, d
        A[3, 3] = 1.0
        if jparent[j] < 0:
            _mul(bases[jchain[j]], A, frames[j])
        else:
            _mul(frames[jparent[j]], A, frames[j])
        _mul(H, frames[j], links[jlink[j]])


# ----------------------------------------------------------------------------- fields

@jit
def _cell(values, r, px, py, pz):
    """The cell of the object-frame point in the grid of row ``r`` (``geo[1][g]``), with the
    package's grid arithmetic (:func:`~ddgc_bench.geometry.packed_fields.box_clamp`,
    :func:`~ddgc_bench.geometry.packed_fields.cell_corners`; the grids' z stride is 1) ->
    ``(corners, tx, ty, tz, dx, dy, dz, dist)``: the 8 corner values, the position in the cell,
    the offset of the point from its clamp into the grid's box and its length."""
    if r[_IDENT] == 0.0:
        qx = r[_G_T_O] * px + r[_G_T_O + 1] * py + r[_G_T_O + 2] * pz + r[_G_T_O + 3]
        qy = r[_G_T_O + 4] * px + r[_G_T_O + 5] * py + r[_G_T_O + 6] * pz + r[_G_T_O + 7]
        qz = r[_G_T_O + 8] * px + r[_G_T_O + 9] * py + r[_G_T_O + 10] * pz + r[_G_T_O + 11]
        px, py, pz = qx, qy, qz
    cx, cy, cz, dist, _ = box_clamp(px, py, pz, r[_ORIGIN], r[_ORIGIN + 1], r[_ORIGIN + 2],
                                    r[_HI], r[_HI + 1], r[_HI + 2])
    _, _, _, tx, ty, tz, c = cell_corners(cx, cy, cz, r[_ORIGIN], r[_ORIGIN + 1], r[_ORIGIN + 2],
                                          r[_SPACING], r[_SPACING + 1], r[_SPACING + 2], int(r[_SHAPE]),
                                          int(r[_SHAPE + 1]), int(r[_SHAPE + 2]), int(r[_STRIDES]),
                                          int(r[_STRIDES + 1]), int(r[_OFFSET]), values)
    return c, tx, ty, tz, px - cx, py - cy, pz - cz, dist


@jit
def grid_value(values, rows, g, px, py, pz):
    """Trilinear value of grid ``g`` at the object-frame point (as ``SceneGeometry.grid_value``);
    ``values``, ``rows``: ``geo[0]``, ``geo[1]``."""
    c, tx, ty, tz, _, _, _, dist = _cell(values, rows[g], px, py, pz)
    return trilinear(c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], tx, ty, tz)[0] + dist


@jit
def target_value(values, rows, p, nout):
    """Target (grid 0) signed distance at ``p (3,)``; its unit outward normal into ``nout (3,)``."""
    r = rows[0]
    c, tx, ty, tz, dx, dy, dz, od = _cell(values, r, p[0], p[1], p[2])
    c000, c001, c010, c011, c100, c101, c110, c111 = c
    inner, c00, c01, c10, c11, c0, c1 = trilinear(c000, c001, c010, c011, c100, c101, c110, c111, tx, ty, tz)
    val = inner + od
    gx = c1 - c0
    gy = (c01 - c00) * (1 - tx) + (c11 - c10) * tx
    e0 = (c001 - c000) * (1 - ty) + (c011 - c010) * ty
    e1 = (c101 - c100) * (1 - ty) + (c111 - c110) * ty
    gz = e0 * (1 - tx) + e1 * tx
    gx, gy, gz = gx / r[_SPACING], gy / r[_SPACING + 1], gz / r[_SPACING + 2]
    if od > 0:
        gx = (0.0 if dx != 0 else gx) + dx / od
        gy = (0.0 if dy != 0 else gy) + dy / od
        gz = (0.0 if dz != 0 else gz) + dz / od
    if r[_IDENT] == 0.0:
        hx = r[_G_T_O] * gx + r[_G_T_O + 4] * gy + r[_G_T_O + 8] * gz
        hy = r[_G_T_O + 1] * gx + r[_G_T_O + 5] * gy + r[_G_T_O + 9] * gz
        hz = r[_G_T_O + 2] * gx + r[_G_T_O + 6] * gy + r[_G_T_O + 10] * gz
        gx, gy, gz = hx, hy, hz
    n = math.sqrt(gx * gx + gy * gy + gz * gz)
    if n <= 1e-12:
        n = 1.0
    nout[0], nout[1], nout[2] = gx / n, gy / n, gz / n
    return val


@jit
def _classify(geo, cx, cy, cz, r):
    """Sphere -> 0 free, 1 undecided, 2 inside (every point penetrates): ``SceneGeometry.classify``."""
    values, rows, sph, pl = geo
    free = True
    for g in range(len(sph)):
        dx, dy, dz = cx - sph[g, 0], cy - sph[g, 1], cz - sph[g, 2]
        if dx * dx + dy * dy + dz * dz < (sph[g, 3] + r) * (sph[g, 3] + r):
            v = grid_value(values, rows, g, cx, cy, cz)
            if v < -r:
                return 2
            if v < r:
                free = False
    for i in range(len(pl)):
        h = cx * pl[i, 0] + cy * pl[i, 1] + cz * pl[i, 2] - pl[i, 3]
        if h < -r:
            return 2
        if h < r:
            free = False
    return 0 if free else 1


@jit
def _block_hits(geo, pts, m, links, link, lr, cx, cy, cz):
    """Any of the ``m`` points of one leaf block (link frame ``pts (≥m, 3)``) inside the scene
    (``penetrating``), after the block's own sphere test."""
    v = _classify(geo, cx, cy, cz, lr)
    if v != 1:
        return v == 2
    values, rows, sph, pl = geo
    L = links[link]
    for g in range(len(sph)):
        dx, dy, dz = cx - sph[g, 0], cy - sph[g, 1], cz - sph[g, 2]
        if dx * dx + dy * dy + dz * dz < (sph[g, 3] + lr) * (sph[g, 3] + lr):
            for i in range(m):
                x = L[0, 0] * pts[i, 0] + L[0, 1] * pts[i, 1] + L[0, 2] * pts[i, 2] + L[0, 3]
                y = L[1, 0] * pts[i, 0] + L[1, 1] * pts[i, 1] + L[1, 2] * pts[i, 2] + L[1, 3]
                z = L[2, 0] * pts[i, 0] + L[2, 1] * pts[i, 1] + L[2, 2] * pts[i, 2] + L[2, 3]
                if grid_value(values, rows, g, x, y, z) < 0:
                    return True
    for k in range(len(pl)):
        for i in range(m):
            x = L[0, 0] * pts[i, 0] + L[0, 1] * pts[i, 1] + L[0, 2] * pts[i, 2] + L[0, 3]
            y = L[1, 0] * pts[i, 0] + L[1, 1] * pts[i, 1] + L[1, 2] * pts[i, 2] + L[1, 3]
            z = L[2, 0] * pts[i, 0] + L[2, 1] * pts[i, 1] + L[2, 2] * pts[i, 2] + L[2, 3]
            if x * pl[k, 0] + y * pl[k, 1] + z * pl[k, 2] - pl[k, 3] < 0:
                return True
    return False


@jit
def collides(links, col, geo, stack):
    """Hierarchical collision test of the posed hand (``HandCollider.collides``) -> bool."""
    node_c, node_r, node_link, cstart, ccount, last, roots, pts, leaf_c, leaf_r, leaf_n = col
    sp = 0
    for i in range(len(roots)):
        stack[sp] = roots[i]
        sp += 1
    while sp > 0:
        sp -= 1
        nd = stack[sp]
        L = links[node_link[nd]]
        c = node_c[nd]
        cx = L[0, 0] * c[0] + L[0, 1] * c[1] + L[0, 2] * c[2] + L[0, 3]
        cy = L[1, 0] * c[0] + L[1, 1] * c[1] + L[1, 2] * c[2] + L[1, 3]
        cz = L[2, 0] * c[0] + L[2, 1] * c[1] + L[2, 2] * c[2] + L[2, 3]
        v = _classify(geo, cx, cy, cz, node_r[nd])
        if v == 2:
            return True
        if v == 0:
            continue
        s, n = cstart[nd], ccount[nd]
        if last[nd]:
            for b in range(s, s + n):
                q = leaf_c[b]
                bx = L[0, 0] * q[0] + L[0, 1] * q[1] + L[0, 2] * q[2] + L[0, 3]
                by = L[1, 0] * q[0] + L[1, 1] * q[1] + L[1, 2] * q[2] + L[1, 3]
                bz = L[2, 0] * q[0] + L[2, 1] * q[1] + L[2, 2] * q[2] + L[2, 3]
                if _block_hits(geo, pts[b], leaf_n[b], links, node_link[nd], leaf_r[b], bx, by, bz):
                    return True
        else:
            for ch in range(s, s + n):
                stack[sp] = ch
                sp += 1
    return False


# ----------------------------------------------------------------------------- the force hull

@jit
def hull_epsilon_kernel(P, n, faces, planes, alive, edges):
    """ε of the convex hull of ``P[:n] (n, 3)`` (origin strictly inside, else −1); ``faces``,
    ``planes``, ``alive``, ``edges``: scratch. Returns ``(epsilon, ok)``; ok is False when the
    result fails its checks (Euler's formula, the nearest facet supports every point) or the
    scratch overflows."""
    if n < 4:
        return -1.0, True
    # initial tetrahedron: extreme point, farthest from it, from the line, from the plane
    i0 = 0
    for i in range(n):
        if P[i, 0] < P[i0, 0]:
            i0 = i
    i1, best = i0, -1.0
    for i in range(n):
        d = (P[i, 0] - P[i0, 0]) ** 2 + (P[i, 1] - P[i0, 1]) ** 2 + (P[i, 2] - P[i0, 2]) ** 2
        if d > best:
            best, i1 = d, i
    scale = math.sqrt(best)
    if scale <= 0.0:
        return -1.0, True
    ux, uy, uz = (P[i1, 0] - P[i0, 0]) / scale, (P[i1, 1] - P[i0, 1]) / scale, (P[i1, 2] - P[i0, 2]) / scale
    i2, best = i0, -1.0
    for i in range(n):
        wx, wy, wz = P[i, 0] - P[i0, 0], P[i, 1] - P[i0, 1], P[i, 2] - P[i0, 2]
        cx, cy, cz = wy * uz - wz * uy, wz * ux - wx * uz, wx * uy - wy * ux
        d = cx * cx + cy * cy + cz * cz
        if d > best:
            best, i2 = d, i
    if math.sqrt(best) <= 1e-10 * scale:
        return -1.0, True  # collinear: no interior
    ax, ay, az = P[i1, 0] - P[i0, 0], P[i1, 1] - P[i0, 1], P[i1, 2] - P[i0, 2]
    bx, by, bz = P[i2, 0] - P[i0, 0], P[i2, 1] - P[i0, 1], P[i2, 2] - P[i0, 2]
    nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    i3, best = i0, 0.0
    for i in range(n):
        d = abs((P[i, 0] - P[i0, 0]) * nx + (P[i, 1] - P[i0, 1]) * ny + (P[i, 2] - P[i0, 2]) * nz)
        if d > best:
            best, i3 = d, i
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if best <= 1e-10 * scale * nn:
        return -1.0, True  # coplanar: no interior
    tol = 1e-12 * scale
    mx = (P[i0, 0] + P[i1, 0] + P[i2, 0] + P[i3, 0]) / 4
    my = (P[i0, 1] + P[i1, 1] + P[i2, 1] + P[i3, 1]) / 4
    mz = (P[i0, 2] + P[i1, 2] + P[i2, 2] + P[i3, 2]) / 4
    nf = 0
    tet = ((i0, i1, i2), (i0, i1, i3), (i0, i2, i3), (i1, i2, i3))
    for t in range(4):
        a, b, c = tet[t]
        if not _set_face(P, faces, planes, nf, a, b, c, mx, my, mz):
            return -1.0, False
        alive[nf] = 1
        nf += 1
    n_alive = 4
    # the largest forces first: the hull grows fast and most later points are inside it
    norms = np.empty(n)
    for i in range(n):
        norms[i] = P[i, 0] * P[i, 0] + P[i, 1] * P[i, 1] + P[i, 2] * P[i, 2]
    order = np.argsort(-norms)
    for oi in range(n):
        i = order[oi]
        if i == i0 or i == i1 or i == i2 or i == i3:
            continue
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        ne = 0
        for f in range(nf):
            if alive[f] and planes[f, 0] * px + planes[f, 1] * py + planes[f, 2] * pz - planes[f, 3] > tol:
                alive[f] = 0
                n_alive -= 1
                for e in range(3):
                    edges[ne, 0], edges[ne, 1] = faces[f, e], faces[f, (e + 1) % 3]
                    ne += 1
        if ne == 0:
            continue
        for e in range(ne):  # horizon: visible edges whose reverse is not visible
            a, b = edges[e, 0], edges[e, 1]
            if a < 0:
                continue
            for e2 in range(e + 1, ne):
                if edges[e2, 0] == b and edges[e2, 1] == a:
                    edges[e2, 0] = -1
                    edges[e, 0] = -1
                    break
        for e in range(ne):
            if edges[e, 0] < 0:
                continue
            if nf >= faces.shape[0]:
                return -1.0, False
            a, b = edges[e, 0], edges[e, 1]
            faces[nf, 0], faces[nf, 1], faces[nf, 2] = a, b, i
            ax, ay, az = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
            bx, by, bz = px - P[a, 0], py - P[a, 1], pz - P[a, 2]
            nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            if nn <= 0.0:
                return -1.0, False
            nx, ny, nz = nx / nn, ny / nn, nz / nn
            planes[nf, 0], planes[nf, 1], planes[nf, 2] = nx, ny, nz
            planes[nf, 3] = nx * px + ny * py + nz * pz
            alive[nf] = 1
            n_alive += 1
            nf += 1
        if nf > 2 * n_alive + 32:  # drop the dead faces
            m = 0
            for f in range(nf):
                if alive[f]:
                    for c in range(3):
                        faces[m, c] = faces[f, c]
                    for c in range(4):
                        planes[m, c] = planes[f, c]
                    alive[m] = 1
                    m += 1
            nf = m
    eps = np.inf
    fmin = -1
    n_vert = 0
    seen = np.zeros(n, np.bool_)
    for f in range(nf):
        if alive[f]:
            if planes[f, 3] < eps:
                eps, fmin = planes[f, 3], f
            for c in range(3):
                if not seen[faces[f, c]]:
                    seen[faces[f, c]] = True
                    n_vert += 1
    if n_alive != 2 * n_vert - 4:  # a closed triangulated sphere: F = 2V − 4
        return -1.0, False
    for i in range(n):  # the nearest facet must support every point
        if planes[fmin, 0] * P[i, 0] + planes[fmin, 1] * P[i, 1] + planes[fmin, 2] * P[i, 2] - eps > 1e-9 * scale:
            return -1.0, False
    return (eps if eps > 1e-9 else -1.0), True


@jit
def hull_epsilon_robust(P, n, ws):
    """:func:`hull_epsilon_kernel`, retried once on joggled points (~1e−11 of their scale, as
    qhull's ``QJ``) when the first result fails its checks -> (epsilon, ok)."""
    faces, planes, alive, edges, Q, jog = ws[3], ws[4], ws[5], ws[6], ws[9], ws[10]
    eps, ok = hull_epsilon_kernel(P, n, faces, planes, alive, edges)
    if ok:
        return eps, ok
    return hull_epsilon_kernel(joggled(P, n, _JOGGLE, jog, Q), n, faces, planes, alive, edges)


@jit
def _set_face(P, faces, planes, f, a, b, c, mx, my, mz):
    """Face (a, b, c) oriented away from the point (mx, my, mz)."""
    ax, ay, az = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    bx, by, bz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nn <= 0.0:
        return False
    nx, ny, nz = nx / nn, ny / nn, nz / nn
    d = nx * P[a, 0] + ny * P[a, 1] + nz * P[a, 2]
    if nx * mx + ny * my + nz * mz - d > 0:
        nx, ny, nz, d = -nx, -ny, -nz, -d
        b, c = c, b
    faces[f, 0], faces[f, 1], faces[f, 2] = a, b, c
    planes[f, 0], planes[f, 1], planes[f, 2], planes[f, 3] = nx, ny, nz, d
    return True


# ----------------------------------------------------------------------------- energies

@jit
def potential_quality_one(dist, cos, cn, vc, ws):
    """``potential_quality`` of one state: dist ``(16,)`` mm, cos ``(16,)``, VC normals ``cn (16, 3)``
    -> (gq, hull_ok, hull_built)."""
    mu, dirs = vc[3], vc[4]
    P = ws[2]
    K = len(dist)
    sf = np.zeros(K)
    n_active = 0
    for i in range(K):
        if cos[i] >= 0.7 and dist[i] <= 50.0:
            sf[i] = math.cos(3.14 * dist[i] / 50.0) + 1.0
        if sf[i] > 0.25:
            n_active += 1
    if n_active < 3:
        return -1.0, True, False
    n = 0
    for i in range(K):
        if sf[i] <= 0.0:
            continue
        nx, ny, nz = cn[i, 0], cn[i, 1], cn[i, 2]
        tx, ty, tz = nz, 0.0, -nx  # (0, 1, 0) × n
        t = math.sqrt(tx * tx + tz * tz)
        if t > 1e-9:
            tx, tz = tx / t, tz / t
        else:  # n along y: (1, 0, 0) × n
            tx, ty, tz = 0.0, -nz, ny
            t = math.sqrt(ty * ty + tz * tz)
            ty, tz = ty / t, tz / t
        bx, by, bz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx
        for j in range(8):
            co, si = math.cos(j * math.pi / 4), math.sin(j * math.pi / 4)
            P[n, 0] = sf[i] * (nx + mu * (co * tx + si * bx))
            P[n, 1] = sf[i] * (ny + mu * (co * ty + si * by))
            P[n, 2] = sf[i] * (nz + mu * (co * tz + si * bz))
            n += 1
    for d in range(len(dirs)):  # cheap necessary test: positive support along 26 directions
        s = -np.inf
        for i in range(n):
            s = max(s, P[i, 0] * dirs[d, 0] + P[i, 1] * dirs[d, 1] + P[i, 2] * dirs[d, 2])
        if not s > 1e-9:
            return -1.0, True, False
    eps, ok = hull_epsilon_robust(P, n, ws)
    return eps, ok, True


@jit
def evaluate_state(x, energy, fk, col, geo, vc, ws):
    """One state ``(8,)`` -> (legal, energy, gq, hull_ok, hull_built); energy NaN when illegal."""
    links, stack = ws[0], ws[1]
    link_poses(x, fk, links)
    if collides(links, col, geo, stack):
        return False, np.nan, -1.0, True, False
    vc_link, vc_loc, vc_nrm = vc[0], vc[1], vc[2]
    K = len(vc_link)
    dist = np.empty(K)
    cos = np.empty(K)
    cn = ws[7]
    nrm = ws[8]
    p = np.empty(3)
    total = 0.0
    for i in range(K):
        L = links[vc_link[i]]
        for a in range(3):
            p[a] = L[a, 0] * vc_loc[i, 0] + L[a, 1] * vc_loc[i, 1] + L[a, 2] * vc_loc[i, 2] + L[a, 3]
            cn[i, a] = L[a, 0] * vc_nrm[i, 0] + L[a, 1] * vc_nrm[i, 1] + L[a, 2] * vc_nrm[i, 2]
        sd = target_value(geo[0], geo[1], p, nrm[i])
        sg = 1.0 if sd > 0 else (-1.0 if sd < 0 else 0.0)
        dist[i] = abs(sd) * 1.0e3
        cos[i] = -sg * (cn[i, 0] * nrm[i, 0] + cn[i, 1] * nrm[i, 1] + cn[i, 2] * nrm[i, 2])
        total += dist[i] + 50.0 * (1.0 - cos[i])
    contact = total / K
    if energy == 0:
        return True, contact, -1.0, True, False
    gq, ok, built = potential_quality_one(dist, cos, cn, vc, ws)
    if energy == 1:
        return True, -gq, gq, ok, built
    return True, (contact if -gq > 0 else -gq), gq, ok, built
