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
"""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.jit import AVAILABLE, jit

__all__ = ["AVAILABLE", "OK", "OUTSIDE", "FAIL", "TOL_REL", "hull_epsilon"]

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


@jit
def _plane(W, v, c, tol, out):
    """Unit normal (into ``out (6,)``) and offset of the hyperplane through the six wrenches
    ``W[v]``, oriented away from the interior point ``c (6,)`` -> (offset, ok)."""
    A = np.empty((5, 6))
    for r in range(5):
        for k in range(6):
            A[r, k] = W[v[r + 1], k] - W[v[0], k]
    perm = np.arange(6)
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
    x = np.empty(6)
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
def _add_facet(W, v, c, tol, fv, fn, fd, alive, f):
    """Store the facet through ``W[v]`` (v sorted) in slot f -> False if its plane is unsound."""
    d, ok = _plane(W, v, c, tol, fn[f])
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
def _one_set(W, n, closure_tol, fv, fn, fd, alive, keys, vis):
    """(epsilon, status) of the wrenches ``W[:n] (n, 6)``; the other arguments are scratch."""
    if n < 7 or n > _MAX_POINTS:
        return -1.0, _FLAT
    scale = 0.0
    mean = np.zeros(6)
    for i in range(n):
        s = 0.0
        for k in range(6):
            s += W[i, k] * W[i, k]
            mean[k] += W[i, k] / n
        scale = max(scale, math.sqrt(s))
    if not (scale > 0.0):
        return -1.0, FAIL
    tol = TOL_REL * scale
    # initial simplex: the wrench farthest from the mean, then greedily the farthest from the
    # affine hull of those chosen
    chosen = np.empty(7, np.int64)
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
            return -1.0, _FLAT  # (nearly) flat: the caller's rank test decides
        s = math.sqrt(_residual(W, bi, i0, Q, step, 2, r))  # twice: an orthonormal basis
        for k in range(6):
            Q[step, k] = r[k] / s
        chosen[step + 1] = bi
    c = np.zeros(6)
    for t in range(7):
        for k in range(6):
            c[k] += W[chosen[t], k] / 7.0
    chosen.sort()
    added = np.zeros(n, np.bool_)
    for t in range(7):
        added[chosen[t]] = True
    nf = 0
    v = np.empty(6, np.int64)
    for omit in range(7):
        m = 0
        for t in range(7):
            if t != omit:
                v[m] = chosen[t]
                m += 1
        if not _add_facet(W, v, c, tol, fv, fn, fd, alive, nf):
            return -1.0, FAIL
        nf += 1
    cap = fv.shape[0]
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
        if 6 * nv > keys.shape[0]:
            return -1.0, FAIL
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
                return -1.0, FAIL
        a = 0
        while a < nk:
            b = a + 1
            while b < nk and ks[b] == ks[a]:
                b += 1
            if b - a > 2:
                return -1.0, FAIL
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
                if not _add_facet(W, v, c, tol, fv, fn, fd, alive, nf):
                    return -1.0, FAIL
                nf += 1
            a = b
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
def _batch(W, counts, closure_tol, jog, eps, status):
    cap = _MAX_FACETS
    Wj = np.empty((W.shape[1], 6))
    fv = np.empty((cap, 6), np.int64)
    fn = np.empty((cap, 6))
    fd = np.empty(cap)
    alive = np.zeros(cap, np.bool_)
    keys = np.empty(6 * cap, np.int64)
    vis = np.empty(cap, np.int64)
    for b in range(W.shape[0]):
        n = counts[b]
        e, s = _one_set(W[b], n, closure_tol, fv, fn, fd, alive, keys, vis)
        if s == FAIL:  # coplanar wrenches defeated the checks: once more on joggled wrenches
            scale = 0.0
            for i in range(n):
                for k in range(6):
                    scale = max(scale, abs(W[b, i, k]))
            for i in range(n):
                for k in range(6):
                    Wj[i, k] = W[b, i, k] + JOGGLE_REL * scale * jog[i, k]
            e, s = _one_set(Wj, n, closure_tol, fv, fn, fd, alive, keys, vis)
        eps[b] = e
        status[b] = FAIL if s == _FLAT else s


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
