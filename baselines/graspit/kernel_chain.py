"""Compiled SA chain: GraspIt!'s ``SimAnn::iterate`` loop for one chain (numba, nopython).

Per try: an Ingber neighbour of the current state at ``T_y(k)`` (each variable ``v + y·jump``,
redrawn outside its range, circular ones wrapped, snapped within 1e−7 of a bound, at most 100
redraws), its legality and energy (:func:`~.kernel_eval.evaluate_state`); an illegal neighbour is
rejected without advancing the counter k; a legal one advances it and jumps with
``P = 1 if E_new < E_old else exp(ERR_ADJ·(E_old − E_new)/T_h(k))`` against a uniform draw.
A jump below the worst best-list entry (or below 1e5 while the list has room) is offered to the
chain's best list (uniqueness rule, distance 0.2). This is the sequential algorithm exactly
(the numpy reference draws blocks of speculative neighbours instead).

Random numbers: xoshiro256+ with a per-chain 256-bit state (seeded from the plan's numpy
generator), so a chain's run depends only on its own seed, not on how many chains run beside it.
"""

from __future__ import annotations

import math

import numpy as np

from ddgc_bench.jit import jit
from .kernel_eval import evaluate_state, state_transform

__all__ = ["run_chain", "evaluate_batch", "uniforms", "STAT_NAMES"]

#: order of the counters in a chain's ``stats`` array
STAT_NAMES = ("tries", "illegal", "jumps", "offers", "steps_counted", "hull_calls", "hull_failures",
              "iterations_failed")


@jit
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@jit
def next_uniform(s):
    """Uniform in [0, 1) from the xoshiro256+ state ``s (4,) uint64`` (updated in place)."""
    result = s[0] + s[3]
    t = s[1] << np.uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return float(result >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@jit
def uniforms(s, n):
    """``n`` uniforms from state ``s`` (for tests of the generator)."""
    out = np.empty(n)
    for i in range(n):
        out[i] = next_uniform(s)
    return out


@jit
def _ingber(u, T):
    w = abs(2.0 * u - 1.0)
    mag = T * math.expm1(w * math.log1p(1.0 / T))
    return -mag if u < 0.5 else mag


@jit
def neighbour(x, T, lo, hi, jump, circ, s, out):
    """Ingber neighbour of ``x (8,)`` at temperature ``T`` into ``out (8,)`` (see :func:`~.schedule.neighbours`)."""
    for i in range(len(x)):
        v = x[i] + _ingber(next_uniform(s), T) * jump[i]
        if circ[i]:
            if v > hi[i]:
                v -= hi[i] - lo[i]
            elif v < lo[i]:
                v += hi[i] - lo[i]
        n = 0
        while (v < lo[i] - 1e-7 or v > hi[i] + 1e-7) and n < 100:
            v = x[i] + _ingber(next_uniform(s), T) * jump[i]
            n += 1
        if v < lo[i] - 1e-7 or v > hi[i] + 1e-7:
            v = x[i]
        if abs(v - lo[i]) < 1e-7:
            v = lo[i]
        if abs(v - hi[i]) < 1e-7:
            v = hi[i]
        out[i] = v


@jit
def _distance(T, pos, rot, max_radius):
    """``state_distance`` between pose ``T (4, 4)`` and a listed (pos (3,), rot (3, 3))."""
    dx, dy, dz = T[0, 3] - pos[0], T[1, 3] - pos[1], T[2, 3] - pos[2]
    dt = math.sqrt(dx * dx + dy * dy + dz * dz) / max_radius
    tr = 0.0
    for i in range(3):
        for j in range(3):
            tr += T[i, j] * rot[i, j]
    c = min(max((tr - 1.0) / 2.0, -1.0), 1.0)
    return max(dt, 0.5 * math.acos(c) / math.pi)


@jit
def offer(x, E, gq, best, max_radius, unique_distance):
    """Offer state ``x`` with energy ``E`` to one chain's best list (``BestList.offer``) -> bool offered."""
    bs, be, bg, bp, bR = best
    S = len(be)
    worst = -np.inf
    for i in range(S):
        worst = max(worst, be[i])
    if not (E < 1.0e5 and E < worst):
        return False
    T = np.empty((4, 4))
    state_transform(x, T)
    near = np.zeros(S, np.bool_)
    for i in range(S):
        if np.isfinite(be[i]) and _distance(T, bp[i], bR[i], max_radius) < unique_distance:
            if be[i] <= E:
                return True
            near[i] = True
    slot = 0
    for i in range(S):
        if near[i]:
            be[i] = np.inf
        if be[i] > be[slot]:
            slot = i
    be[slot], bg[slot] = E, gq
    for a in range(8):
        bs[slot, a] = x[a]
    for a in range(3):
        bp[slot, a] = T[a, 3]
        for b in range(3):
            bR[slot, a, b] = T[a, b]
    return True


@jit
def run_chain(x, e, k, steps, max_tries, sched, space, energy, fk, col, geo, vc, ws, rng, best,
              max_radius, unique_distance, stats):
    """Run one chain from state ``x (8,)`` (updated in place), energy ``e``, counter ``k`` until
    ``k >= steps`` or ``max_tries`` tries. sched: ``(t0, yc, ydims, hc, hdims, nbr_adj, err_adj)``;
    space: ``(lower, upper, jump, circular)``; best: the chain's best-list arrays (updated);
    stats ``(8,) int64`` (:data:`STAT_NAMES`, added to). Returns ``(e, k)``."""
    t0, yc, ydims, hc, hdims, nbr_adj, err_adj = sched[0], sched[1], int(sched[2]), sched[3], int(sched[4]), sched[5], sched[6]
    lo, hi, jump, circ = space
    cand = np.empty(8)
    k0 = k
    tries = 0
    fails = 0
    while k < steps and tries < max_tries:
        Ty = t0 * math.exp(-yc * math.pow(k, 1.0 / ydims)) * nbr_adj
        neighbour(x, Ty, lo, hi, jump, circ, rng, cand)
        tries += 1
        legal, E, gq, ok, built = evaluate_state(cand, energy, fk, col, geo, vc, ws)
        if built:
            stats[5] += 1
            if not ok:
                stats[6] += 1
        if not legal:
            stats[1] += 1
            fails += 1
            if fails == 11:  # GraspIt!'s FAIL: 11 illegal tries in a row, the counter stays
                stats[7] += 1
                fails = 0
            continue
        fails = 0
        Th = t0 * math.exp(-hc * math.pow(k, 1.0 / hdims))
        k += 1
        u = next_uniform(rng)
        if E < e:
            P = 1.0
        else:
            P = math.exp(min((err_adj * e - err_adj * E) / Th, 0.0))
        if P > u:
            for a in range(8):
                x[a] = cand[a]
            e = E
            stats[2] += 1
            if offer(x, E, gq, best, max_radius, unique_distance):
                stats[3] += 1
    stats[0] += tries
    stats[4] += k - k0
    return e, k


@jit
def evaluate_batch(states, energy, fk, col, geo, vc, ws):
    """``states (n, 8)`` -> ``legal (n,) bool``, ``energy (n,)`` (NaN illegal), ``gq (n,)``."""
    n = len(states)
    legal = np.zeros(n, np.bool_)
    en = np.full(n, np.nan)
    gq = np.full(n, -1.0)
    x = np.empty(8)
    for i in range(n):
        for a in range(8):
            x[a] = states[i, a]
        lg, E, q, ok, built = evaluate_state(x, energy, fk, col, geo, vc, ws)
        legal[i], en[i], gq[i] = lg, E, q
    return legal, en, gq
