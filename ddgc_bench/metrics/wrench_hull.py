"""Epsilon of 6-D wrench sets by an expanding polytope, compiled: the hull facet nearest the origin
without the whole hull.

qhull builds every facet of the grasp wrench space (about 1,700 for 38 wrenches), but epsilon
needs only the one nearest the origin. :func:`hull_epsilon` grows a polytope ``P ⊆ conv(W)``
from a full-dimensional simplex of the wrenches (beneath–beyond, as EPA does for penetration depth):

1. take the facet of P with the smallest signed offset d (unit outward normal n);
2. find the wrench w* furthest along n (the support point, h = n·w*);
3. h ≤ ``closure_tol``: every wrench lies in ``n·x ≤ closure_tol``, so the origin is not strictly
   inside and epsilon is −1;
4. h ≤ d + tol: the facet is a facet of conv(W), so epsilon = d (the ball of radius d lies in
   P ⊆ conv(W) and the facet bounds conv(W)): done;
5. else add w*: the facets it sees are replaced by cones from their horizon ridges to w*.

The answer is certified before it is returned: every facet of P has every vertex of P beneath it
(within tol), every ridge joins exactly two facets, and every new facet passes through its six
vertices. Where a check fails (coplanar wrenches, as on a box's flat faces; scratch overflow) the
set is tried once more with every wrench moved by at most ``JOGGLE_REL ×`` the largest coordinate
(qhull's ``QJ`` idea); if that fails too the status is ``FAIL`` and the caller falls back to qhull.
``tol = TOL_REL ×`` the largest wrench norm, so epsilon is exact to about that (1e-9 after a joggle;
qhull's joggled ``QJ`` hull is about 3e-11 off on autograsp contact sets).

:func:`hull_volume` builds the whole hull instead, for the GWS volume: beneath–beyond over every
wrench with facet adjacency (a new facet's plane from the pencil of its two neighbours across its
horizon ridge, no elimination), certified the same way (every wrench beneath every facet, every
facet's plane through its vertices, every ridge between two facets), with the same one joggled
retry and ``FAIL`` (qhull) where that fails too. On autograsp contact sets it equals qhull's
unjoggled ``Qt Qx`` hull volume to ~1e-14 relative (qhull's joggled ``QJ``, the volume stored
before, is up to ~1e-9 off) at about a third of qhull's time.
"""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.jit import AVAILABLE, jit

__all__ = ["AVAILABLE", "OK", "OUTSIDE", "FAIL", "TOL_REL", "hull_epsilon", "hull_volume"]

#: status codes of :func:`hull_epsilon`
OK, OUTSIDE, FAIL = 0, 1, 2
_FLAT = 3  # internal: no full-dimensional simplex (not retried with joggle)

#: joggle of the one retry, relative to the largest wrench norm (qhull's ``QJ`` idea)
JOGGLE_REL = 1.0e-9

#: visibility, termination and check tolerance, relative to the largest wrench norm
TOL_REL = 1.0e-11

_MAX_FACETS = 8192
_BITS = 12  # ridge keys pack five vertex indices of 12 bits each into an int64
_MAX_POINTS = 1 << _BITS
_RIDGE_TABLE = 1 << 14  # slots of the open-addressing table of new ridges (a power of two)


@jit
def _plane(W, v, c, tol, out, sc):
    """Unit normal (into ``out (6,)``) and offset of the hyperplane through the six wrenches
    ``W[v]``, oriented away from the interior point ``c (6,)`` -> (offset, ok). ``sc``: the
    scratch arrays of :func:`_scratch`."""
    A, perm, x = sc[0], sc[1], sc[2]
    for r in range(5):
        for k in range(6):
            A[r, k] = W[v[r + 1], k] - W[v[0], k]
    for k in range(6):
        perm[k] = k
    for r in range(5):  # Gaussian elimination with full pivoting
        pi, pj, best = r, r, 0.0
        for i in range(r, 5):
            for j in range(r, 6):
                a = abs(A[i, j])
                if a > best:
                    best, pi, pj = a, i, j
        if best <= 1e-300:
            return 0.0, False
        if pi != r:
            for k in range(6):
                A[r, k], A[pi, k] = A[pi, k], A[r, k]
        if pj != r:
            for i in range(5):
                A[i, r], A[i, pj] = A[i, pj], A[i, r]
            perm[r], perm[pj] = perm[pj], perm[r]
        for i in range(r + 1, 5):
            f = A[i, r] / A[r, r]
            if f != 0.0:
                for k in range(r, 6):
                    A[i, k] -= f * A[r, k]
    x[5] = 1.0
    for r in range(4, -1, -1):
        s = A[r, 5]
        for k in range(r + 1, 5):
            s += A[r, k] * x[k]
        x[r] = -s / A[r, r]
    nn = 0.0
    for k in range(6):
        nn += x[k] * x[k]
    nn = math.sqrt(nn)
    if not (nn > 0.0) or not math.isfinite(nn):
        return 0.0, False
    for k in range(6):
        out[perm[k]] = x[k] / nn
    d = 0.0
    for r in range(6):
        for k in range(6):
            d += out[k] * W[v[r], k]
    d /= 6.0
    dc = 0.0
    for k in range(6):
        dc += out[k] * c[k]
    if dc > d:
        for k in range(6):
            out[k] = -out[k]
        d, dc = -d, -dc
    if d - dc <= tol:
        return d, False
    for r in range(6):  # the plane must pass through its six vertices
        s = -d
        for k in range(6):
            s += out[k] * W[v[r], k]
        if abs(s) > 0.1 * tol:
            return d, False
    return d, True


@jit
def _residual(W, i, i0, Q, m, passes, r):
    """``r (6,)`` = ``W[i] − W[i0]`` less its projection on the orthonormal rows ``Q[:m]``
    (Gram–Schmidt, ``passes`` times) -> its squared norm."""
    for k in range(6):
        r[k] = W[i, k] - W[i0, k]
    for _ in range(passes):
        for q in range(m):
            p = 0.0
            for k in range(6):
                p += r[k] * Q[q, k]
            for k in range(6):
                r[k] -= p * Q[q, k]
    s = 0.0
    for k in range(6):
        s += r[k] * r[k]
    return s


@jit
def _scratch():
    """Work arrays of :func:`_plane` (A, perm, x), the facet vertices being built and
    :func:`_det6`'s matrix, allocated once per batch."""
    return (np.empty((5, 6)), np.empty(6, np.int64), np.empty(6), np.empty(6, np.int64),
            np.empty((6, 6)))


@jit
def _add_facet(W, v, c, tol, fv, fn, fd, alive, f, sc):
    """Store the facet through ``W[v]`` (v sorted) in slot f -> False if its plane is unsound."""
    d, ok = _plane(W, v, c, tol, fn[f], sc)
    if ok:
        for k in range(6):
            fv[f, k] = v[k]
        fd[f] = d
        alive[f] = True
    return ok


@jit
def _height(W, i, fn, fd, g):
    """Signed distance of wrench ``W[i]`` above the plane of facet g (positive: beyond it)."""
    s = -fd[g]
    for k in range(6):
        s += fn[g, k] * W[i, k]
    return s


@jit
def _ridge_key(fv, g, omit):
    key = 0
    for k in range(6):
        if k != omit:
            key = (key << _BITS) | fv[g, k]
    return key


@jit
def _start(W, n, fv, fn, fd, alive, chosen, sc):
    """The initial full-dimensional simplex of the wrenches ``W[:n]``: the wrench farthest from
    the mean, then greedily the farthest from the affine hull of those chosen; its 7 facets go
    into slots 0-6. Returns ``(status, tol, interior point c (6,))`` with status ``OK``, ``FAIL``
    or ``_FLAT`` (no full-dimensional simplex); ``chosen (7,)`` gets the simplex (sorted)."""
    c = np.zeros(6)
    scale = 0.0
    mean = np.zeros(6)
    for i in range(n):
        s = 0.0
        for k in range(6):
            s += W[i, k] * W[i, k]
            mean[k] += W[i, k] / n
        scale = max(scale, math.sqrt(s))
    if not (scale > 0.0):
        return FAIL, 0.0, c
    tol = TOL_REL * scale
    best, i0 = -1.0, 0
    for i in range(n):
        s = 0.0
        for k in range(6):
            s += (W[i, k] - mean[k]) ** 2
        if s > best:
            best, i0 = s, i
    chosen[0] = i0
    Q = np.zeros((6, 6))
    r = np.empty(6)
    for step in range(6):
        best, bi = -1.0, -1
        for i in range(n):
            s = _residual(W, i, i0, Q, step, 1, r)
            if s > best:
                best, bi = s, i
        if math.sqrt(best) <= 1e-9 * scale:
            return _FLAT, tol, c  # (nearly) flat: the caller's rank test decides
        s = math.sqrt(_residual(W, bi, i0, Q, step, 2, r))  # twice: an orthonormal basis
        for k in range(6):
            Q[step, k] = r[k] / s
        chosen[step + 1] = bi
    for t in range(7):
        for k in range(6):
            c[k] += W[chosen[t], k] / 7.0
    chosen.sort()
    v = sc[3]
    for omit in range(7):
        m = 0
        for t in range(7):
            if t != omit:
                v[m] = chosen[t]
                m += 1
        if not _add_facet(W, v, c, tol, fv, fn, fd, alive, omit, sc):
            return FAIL, tol, c
    return OK, tol, c


@jit
def _cone(W, j, nv, nf, c, tol, fv, fn, fd, alive, keys, vis, sc):
    """Replace the ``nv`` facets ``vis[:nv]`` that wrench ``W[j]`` sees by the cones from their
    horizon ridges to it -> the new number of facet slots, or −1 where the facets do not fit or
    a ridge joins more than two of them (numerically inconsistent)."""
    cap = fv.shape[0]
    if 6 * nv > keys.shape[0]:
        return -1
    nk = 0
    for t in range(nv):
        for omit in range(6):
            keys[nk] = _ridge_key(fv, vis[t], omit)
            nk += 1
        alive[vis[t]] = False
    ks = np.sort(keys[:nk])
    if nf + nk > cap:  # drop the dead facets first
        m = 0
        for g in range(nf):
            if alive[g]:
                for k in range(6):
                    fv[m, k] = fv[g, k]
                    fn[m, k] = fn[g, k]
                fd[m] = fd[g]
                alive[m] = True
                m += 1
        nf = m
        if nf + nk > cap:
            return -1
    v = sc[3]
    a = 0
    while a < nk:
        b = a + 1
        while b < nk and ks[b] == ks[a]:
            b += 1
        if b - a > 2:
            return -1
        if b - a == 1:  # a horizon ridge: cone it to w*
            key = ks[a]
            m = 5
            placed = False
            for t in range(5):
                vi = (key >> (_BITS * t)) & (_MAX_POINTS - 1)
                if not placed and j > vi:
                    v[m] = j
                    m -= 1
                    placed = True
                v[m] = vi
                m -= 1
            if not placed:
                v[0] = j
            if not _add_facet(W, v, c, tol, fv, fn, fd, alive, nf, sc):
                return -1
            nf += 1
        a = b
    return nf


@jit
def _one_set(W, n, closure_tol, fv, fn, fd, alive, keys, vis, sc):
    """(epsilon, status) of the wrenches ``W[:n] (n, 6)``; the other arguments are scratch."""
    if n < 7 or n > _MAX_POINTS:
        return -1.0, _FLAT
    chosen = np.empty(7, np.int64)
    st, tol, c = _start(W, n, fv, fn, fd, alive, chosen, sc)
    if st != OK:
        return -1.0, st
    added = np.zeros(n, np.bool_)
    for t in range(7):
        added[chosen[t]] = True
    nf = 7
    for _ in range(n + 1):
        f, dmin = -1, np.inf
        for g in range(nf):
            if alive[g] and fd[g] < dmin:
                dmin, f = fd[g], g
        h, j = -np.inf, -1
        for i in range(n):
            s = 0.0
            for k in range(6):
                s += fn[f, k] * W[i, k]
            if s > h:
                h, j = s, i
        if h <= closure_tol:
            return -1.0, OUTSIDE  # all wrenches in n·x <= closure_tol: epsilon <= h
        if h - dmin <= tol:
            if not _certified(W, n, added, fv, fn, fd, alive, nf, keys, tol):
                return -1.0, FAIL
            return (dmin, OK) if dmin > closure_tol else (-1.0, OUTSIDE)
        if added[j]:
            return -1.0, FAIL  # a vertex of P beyond one of its facets: numerically inconsistent
        nv = 0
        for g in range(nf):
            if alive[g] and _height(W, j, fn, fd, g) > tol:
                vis[nv] = g
                nv += 1
        nf = _cone(W, j, nv, nf, c, tol, fv, fn, fd, alive, keys, vis, sc)
        if nf < 0:
            return -1.0, FAIL
        added[j] = True
    return -1.0, FAIL


@jit
def _certified(W, n, added, fv, fn, fd, alive, nf, keys, tol):
    """Every vertex of P beneath every facet, and every ridge shared by exactly two facets."""
    nk = 0
    for g in range(nf):
        if not alive[g]:
            continue
        for i in range(n):
            if added[i] and _height(W, i, fn, fd, g) > tol:
                return False
        if nk + 6 > keys.shape[0]:
            return False
        for omit in range(6):
            keys[nk] = _ridge_key(fv, g, omit)
            nk += 1
    ks = np.sort(keys[:nk])
    if nk % 2:
        return False
    for a in range(0, nk, 2):
        if ks[a] != ks[a + 1] or (a + 2 < nk and ks[a + 2] == ks[a]):
            return False
    return True


@jit
def joggled(P, n, rel, jog, out):
    """``out[:n]`` = the points ``P[:n] (n, d)`` each moved by ``rel`` × their largest absolute
    coordinate × ``jog`` (fixed offsets in [−1, 1], ``(≥n, d)``): qhull's ``QJ`` joggle, for a
    retry on coplanar input (the wrenches here, GraspIt!'s 3-D force hull). Returns ``out``."""
    d = P.shape[1]
    scale = 0.0
    for i in range(n):
        for k in range(d):
            scale = max(scale, abs(P[i, k]))
    for i in range(n):
        for k in range(d):
            out[i, k] = P[i, k] + rel * scale * jog[i, k]
    return out


@jit
def _batch(W, counts, closure_tol, jog, eps, status):
    cap = _MAX_FACETS
    Wj = np.empty((W.shape[1], 6))
    fv = np.empty((cap, 6), np.int64)
    fn = np.empty((cap, 6))
    fd = np.empty(cap)
    alive = np.zeros(cap, np.bool_)
    keys = np.empty(6 * cap, np.int64)
    vis = np.empty(cap, np.int64)
    sc = _scratch()
    for b in range(W.shape[0]):
        n = counts[b]
        e, s = _one_set(W[b], n, closure_tol, fv, fn, fd, alive, keys, vis, sc)
        if s == FAIL:  # coplanar wrenches defeated the checks: once more on joggled wrenches
            e, s = _one_set(joggled(W[b], n, JOGGLE_REL, jog, Wj), n, closure_tol, fv, fn, fd, alive, keys, vis, sc)
        eps[b] = e
        status[b] = FAIL if s == _FLAT else s


@jit
def _det6(W, v, c, M):
    """``det(W[v[k]] − c)`` of six wrenches (Gaussian elimination, partial pivoting; ``M (6,
    6)`` scratch)."""
    for r in range(6):
        for k in range(6):
            M[r, k] = W[v[r], k] - c[k]
    det = 1.0
    for col in range(6):
        p, best = col, abs(M[col, col])
        for r in range(col + 1, 6):
            if abs(M[r, col]) > best:
                p, best = r, abs(M[r, col])
        if best == 0.0:
            return 0.0
        if p != col:
            for k in range(6):
                M[col, k], M[p, k] = M[p, k], M[col, k]
            det = -det
        det *= M[col, col]
        for r in range(col + 1, 6):
            f = M[r, col] / M[col, col]
            for k in range(col + 1, 6):
                M[r, k] -= f * M[col, k]
    return det


@jit
def _pair_ridge(key, N, q, table, used, nb):
    """Enter ridge ``key`` of facet N (the one without its vertex q) in the open-addressing
    ``table (T, 3)`` (rows: key, facet, slot; facet −1 empty, −2 paired); ``used``: the
    number of rows taken, then their indices. The second facet with the key becomes the first
    one's neighbour and it its. False for a third (a ridge of more than two facets) or a full
    table."""
    T = table.shape[0]
    if used[0] >= len(used) - 1:
        return False
    h = ((key * 0x2545F4914F6CDD1D) >> 40) & (T - 1)  # the product's high bits
    for _ in range(T):
        f = table[h, 1]
        if f == -1:
            table[h, 0], table[h, 1], table[h, 2] = key, N, q
            used[0] += 1
            used[used[0]] = h
            return True
        if table[h, 0] == key:
            if f < 0:
                return False
            nb[f, table[h, 2]] = N
            nb[N, q] = f
            table[h, 1] = -2
            return True
        h = (h + 1) & (T - 1)
    return False


@jit
def _clear_ridges(table, used):
    """Empty the ridge table -> whether every ridge entered was paired."""
    ok = True
    for u in range(1, used[0] + 1):
        h = used[u]
        ok = ok and table[h, 1] == -2
        table[h, 1] = -1
    used[0] = 0
    return ok


@jit
def _full_volume(W, n, fv, fn, fd, alive, nb, free, keys, used, sc, seen, vis):
    """(volume, status) of the convex hull of the wrenches ``W[:n] (n, 6)``: beneath–beyond with
    facet adjacency. Every wrench, farthest from the starting simplex first, replaces the facets
    it sees by the cones from their horizon ridges to it; a new facet's hyperplane is the one of
    the pencil of its two neighbours across the horizon ridge (the visible facet and the other)
    that passes through the wrench. Certified before the volume is returned: every facet's plane
    passes through its six vertices and has every wrench beneath it (within ``tol``), and every
    new ridge joins exactly two new facets; else ``FAIL``. The volume is the sum over the facets
    of the simplices they span with an interior point. ``nb (cap, 6)``: the neighbour across
    the ridge without each vertex; ``free``, ``seen``, ``vis (cap,)``, ``keys``, ``used``: scratch
    (:func:`_pair_ridge`)."""
    if n < 7 or n > _MAX_POINTS:
        return 0.0, _FLAT
    cap = fv.shape[0]
    chosen = np.empty(7, np.int64)
    st, tol, c = _start(W, n, fv, fn, fd, alive, chosen, sc)
    if st != OK:
        return 0.0, st
    for t in range(7):  # facet t omits chosen[t]; its ridge without chosen[u] is shared with facet u
        seen[t] = -1
        for k in range(6):
            nb[t, k] = k if k < t else k + 1
    far = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(6):
            s += (W[i, k] - c[k]) ** 2
        far[i] = -s
    for t in range(7):
        far[chosen[t]] = 0.0  # already vertices: last (they see no facet)
    nf, n_free = 7, 0
    for j in np.argsort(far, kind="mergesort"):
        nv = 0
        for g in range(nf):
            if alive[g] and _height(W, j, fn, fd, g) > tol:
                vis[nv] = g
                nv += 1
                seen[g] = j
        if nv == 0:
            continue  # inside (or on) the hull so far
        for t in range(nv):
            F = vis[t]
            h1 = _height(W, j, fn, fd, F)
            for k in range(6):
                G = nb[F, k]
                if seen[G] == j:
                    continue  # both sides visible: the ridge goes
                if n_free > 0:  # a slot: reuse a dead facet's (not one dying now), else a new one
                    n_free -= 1
                    N = free[n_free]
                else:
                    if nf >= cap:
                        return 0.0, FAIL
                    N = nf
                    nf += 1
                seen[N] = -1  # (seen: the wrench a facet was last found visible from)
                m, placed = 0, False  # vertices: the ridge's and j, sorted
                for q in range(6):
                    if q == k:
                        continue
                    u = fv[F, q]
                    if not placed and j < u:
                        fv[N, m] = j
                        m += 1
                        placed = True
                    fv[N, m] = u
                    m += 1
                if not placed:
                    fv[N, m] = j
                h2 = _height(W, j, fn, fd, G)
                nn, dd, dc = 0.0, h1 * fd[G] - h2 * fd[F], 0.0
                for q in range(6):
                    x = h1 * fn[G, q] - h2 * fn[F, q]
                    fn[N, q] = x
                    nn += x * x
                nn = math.sqrt(nn)
                if not (nn > 0.0) or not math.isfinite(nn):
                    return 0.0, FAIL
                for q in range(6):
                    fn[N, q] /= nn
                    dc += fn[N, q] * c[q]
                fd[N] = dd / nn
                if fd[N] - dc <= tol:
                    return 0.0, FAIL
                alive[N] = True
                for q in range(6):  # the other ridges pair up with other new facets'
                    if fv[N, q] == j:
                        nb[N, q] = G
                    elif not _pair_ridge(_ridge_key(fv, N, q), N, q, keys, used, nb):
                        return 0.0, FAIL
                for q in range(6):
                    if nb[G, q] == F:
                        nb[G, q] = N
        if not _clear_ridges(keys, used):  # every new ridge joins exactly two new facets
            return 0.0, FAIL
        for t in range(nv):
            alive[vis[t]] = False
            free[n_free] = vis[t]
            n_free += 1
    WT = np.ascontiguousarray(W[:n].T)
    vol = 0.0
    for g in range(nf):
        if not alive[g]:
            continue
        hmax = -np.inf
        for i in range(n):  # every wrench beneath; the plane through its own six
            h = (((((fn[g, 0] * WT[0, i] + fn[g, 1] * WT[1, i]) + fn[g, 2] * WT[2, i])
                   + fn[g, 3] * WT[3, i]) + fn[g, 4] * WT[4, i]) + fn[g, 5] * WT[5, i]) - fd[g]
            hmax = max(hmax, h)
        if hmax > tol:
            return 0.0, FAIL
        for q in range(6):
            if abs(_height(W, fv[g, q], fn, fd, g)) > tol:
                return 0.0, FAIL
        vol += abs(_det6(W, fv[g], c, sc[4]))
    return vol / 720.0, OK


@jit
def _volume_batch(W, counts, jog, vol, status):
    cap = 4 * _MAX_FACETS
    Wj = np.empty((W.shape[1], 6))
    fv = np.empty((cap, 6), np.int64)
    fn = np.empty((cap, 6))
    fd = np.empty(cap)
    alive = np.zeros(cap, np.bool_)
    nb = np.empty((cap, 6), np.int64)
    free = np.empty(cap, np.int64)
    keys = np.empty((_RIDGE_TABLE, 3), np.int64)
    keys[:, 1] = -1
    used = np.zeros(_RIDGE_TABLE // 2, np.int64)
    seen = np.empty(cap, np.int64)
    vis = np.empty(cap, np.int64)
    sc = _scratch()
    for b in range(W.shape[0]):
        n = counts[b]
        v, s = _full_volume(W[b], n, fv, fn, fd, alive, nb, free, keys, used, sc, seen, vis)
        if s == FAIL:  # coplanar wrenches defeated the checks: once more on joggled wrenches
            v, s = _full_volume(joggled(W[b], n, JOGGLE_REL, jog, Wj), n, fv, fn, fd, alive, nb, free, keys, used,
                                sc, seen, vis)
        vol[b] = v
        status[b] = FAIL if s == _FLAT else s


def hull_volume(W: np.ndarray, counts: np.ndarray):
    """6-D convex-hull volume of B wrench sets: ``W (B, M, 6) float64`` whose first ``counts
    (B,) int`` rows are each set's wrenches. Returns ``volume (B,) float64`` (0 unless status
    is ``OK``) and ``status (B,) int8``: ``OK`` or ``FAIL`` (not certified: use qhull)."""
    W = np.ascontiguousarray(W, dtype=np.float64)
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    vol = np.zeros(len(W))
    status = np.full(len(W), FAIL, dtype=np.int8)
    if len(W):
        _volume_batch(W, counts, _joggle(W.shape[1]), vol, status)
    return vol, status


def _joggle(m: int) -> np.ndarray:
    """``(m, 6)`` fixed pseudo-random offsets in [−1, 1] (the same for every call)."""
    return np.random.default_rng(20201).uniform(-1.0, 1.0, size=(max(m, 1), 6))


def hull_epsilon(W: np.ndarray, counts: np.ndarray, closure_tol: float = 1.0e-9):
    """Epsilon of B wrench sets: ``W (B, M, 6) float64`` whose first ``counts (B,) int`` rows are
    each set's wrenches. Returns ``epsilon (B,) float64`` (−1 unless status is ``OK``) and
    ``status (B,) int8``: ``OK`` (origin strictly inside, epsilon > closure_tol), ``OUTSIDE``
    (not force closure) or ``FAIL`` (not certified: use qhull)."""
    W = np.ascontiguousarray(W, dtype=np.float64)
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    eps = np.full(len(W), -1.0)
    status = np.full(len(W), FAIL, dtype=np.int8)
    if len(W):
        _batch(W, counts, float(closure_tol), _joggle(W.shape[1]), eps, status)
    return eps, status
