"""Annealing parameter sets, Ingber's VFSR schedule, neighbour generation and acceptance
(``docs/reference/graspit-planner.md`` §3–§6, GraspIt!'s ``simAnnParams.cpp`` / ``simAnn.cpp``).

* temperatures: ``T_y(k) = T0·exp(−YC·k^(1/YDIMS))`` (neighbours), ``T_h(k) = T0·exp(−HC·k^(1/HDIMS))``
  (acceptance), k = the step counter, which starts at K0 and grows by one per legal evaluation;
* neighbours: every variable moves by ``y·max_jump`` with Ingber's heavy-tailed
  ``|y| = T((1 + 1/T)^|2u−1| − 1)``, sign from ``u < 0.5``; a value outside the range is redrawn
  (circular variables wrap), values within 1e−7 of a bound snap to it, at most 100 redraws;
* acceptance: ``P = 1`` if ``E_new < E_old`` else ``exp(ERR_ADJ·(E_old − E_new)/T_h)``; jump iff ``P > U``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .state import AXIS_ANGLE, StateSpace

__all__ = ["AnnealParams", "ANNEAL_DEFAULT", "ANNEAL_LOOP", "ANNEAL_MODIFIED", "ANNEAL_STRICT",
           "ANNEAL_ONLINE", "ANNEAL_SETS", "temperature", "ingber_y", "ingber_w", "ingber_cdf",
           "prob_abs_y_above", "neighbours", "biased_neighbours", "accept_probability", "accept", "evaluations"]

_SNAP = 1.0e-7
_MAX_REDRAWS = 100


@dataclass(frozen=True)
class AnnealParams:
    """One annealing parameter set (``SimAnnParams``)."""

    name: str
    yc: float
    hc: float
    ydims: int
    hdims: int
    nbr_adj: float
    err_adj: float
    t0: float
    k0: int

    def neighbour_temperature(self, k) -> np.ndarray:
        """``T_y(k) · NBR_ADJ`` for step(s) ``k``."""
        return temperature(k, self.t0, self.yc, self.ydims) * self.nbr_adj

    def accept_temperature(self, k) -> np.ndarray:
        """``T_h(k)`` for step(s) ``k``."""
        return temperature(k, self.t0, self.hc, self.hdims)


ANNEAL_DEFAULT = AnnealParams("ANNEAL_DEFAULT", 7.0, 7.0, 8, 8, 1.0, 1e-6, 1e6, 30000)
ANNEAL_LOOP = AnnealParams("ANNEAL_LOOP", 7.0, 7.0, 8, 8, 1.0, 1e-6, 1e6, 35000)
ANNEAL_MODIFIED = AnnealParams("ANNEAL_MODIFIED", 2.38, 2.38, 8, 8, 1e-3, 1e-1, 1e3, 0)
ANNEAL_STRICT = AnnealParams("ANNEAL_STRICT", 0.72, 0.22, 2, 2, 1.0, 1.0, 10.0, 0)
ANNEAL_ONLINE = AnnealParams("ANNEAL_ONLINE", 0.24, 0.54, 2, 3, 1.0, 1e-2, 10.0, 100)
ANNEAL_SETS = {p.name: p for p in (ANNEAL_DEFAULT, ANNEAL_LOOP, ANNEAL_MODIFIED, ANNEAL_STRICT, ANNEAL_ONLINE)}


def temperature(k, t0: float, c: float, dims: int) -> np.ndarray:
    """VFSR temperature ``t0·exp(−c·k^(1/int(dims)))`` for step(s) ``k`` (scalar or array)."""
    return t0 * np.exp(-c * np.power(np.asarray(k, dtype=np.float64), 1.0 / int(dims)))


def ingber_y(u, T) -> np.ndarray:
    """Ingber's neighbour variate from uniforms ``u`` ∈ [0, 1] at temperature(s) ``T`` (broadcast):
    ``sign(u − 0.5)·T·((1 + 1/T)^|2u − 1| − 1)`` ∈ [−1, 1]."""
    u = np.asarray(u, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    w = np.abs(2.0 * u - 1.0)
    # (1 + 1/T)^w − 1 via expm1 keeps precision for tiny w·log(1 + 1/T)
    mag = T * np.expm1(w * np.log1p(1.0 / T))
    return np.where(u < 0.5, -mag, mag)


def ingber_cdf(y, T: float) -> np.ndarray:
    """Analytic CDF of :func:`ingber_y` at temperature ``T``, ``y`` ∈ [−1, 1]."""
    y = np.asarray(y, dtype=np.float64)
    g = np.log1p(np.abs(y) / T) / math.log1p(1.0 / T)  # P(|Y| <= |y|)
    return 0.5 + 0.5 * np.sign(y) * g


def prob_abs_y_above(c, T) -> np.ndarray:
    """``P(|y| > c) = 1 − ln(1 + c/T)/ln(1 + 1/T)`` (``docs/reference/graspit-planner.md`` §6)."""
    T = np.asarray(T, dtype=np.float64)
    return 1.0 - np.log1p(np.asarray(c) / T) / np.log1p(1.0 / T)


def neighbours(states, T, rng: np.random.Generator, space: StateSpace = AXIS_ANGLE) -> np.ndarray:
    """Ingber neighbours of ``states (..., 8)`` at temperatures ``T`` (broadcast to ``states[..., 0]``).

    Each variable independently: ``v' = v + y·jump``; outside ``[lower, upper]`` it is redrawn
    (circular ones wrap by the range); within 1e−7 of a bound it snaps to it. Returns ``(..., 8)``.
    """
    x = np.asarray(states, dtype=np.float64)
    T = np.broadcast_to(np.asarray(T, dtype=np.float64)[..., None], x.shape)
    lo, hi, jump, circ = space.lower, space.upper, space.jump, space.circular
    width = hi - lo
    out = x + ingber_y(rng.random(x.shape), T) * jump
    out = np.where(circ & (out > hi), out - width, np.where(circ & (out < lo), out + width, out))
    bad = (out < lo - _SNAP) | (out > hi + _SNAP)
    for _ in range(_MAX_REDRAWS):
        if not bad.any():
            break
        idx = np.nonzero(bad)
        j = idx[-1]
        v = x[idx] + ingber_y(rng.random(len(j)), T[idx]) * jump[j]
        out[idx] = v
        bad[idx] = (v < lo[j] - _SNAP) | (v > hi[j] + _SNAP)
    if bad.any():  # the safety break: keep the old value
        out[bad] = x[bad]
    out = np.where(np.abs(out - lo) < _SNAP, lo, out)
    return np.where(np.abs(out - hi) < _SNAP, hi, out)


def ingber_w(y, T) -> np.ndarray:
    """Inverse of the Ingber map: the ``w = 2u − 1`` ∈ [−1, 1] that :func:`ingber_y` sends to ``y``."""
    y = np.asarray(y, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    return np.sign(y) * np.log1p(np.abs(y) / T) / np.log1p(1.0 / T)


def biased_neighbours(states, targets, T, confidence, rng: np.random.Generator,
                      space: StateSpace = AXIS_ANGLE) -> np.ndarray:
    """Neighbours of ``states (..., 8)`` drawn toward ``targets (..., 8)`` (GraspIt!'s guided
    mode, ``docs/reference/graspit-planner.md`` §5): per variable the desired change, capped at
    ±jump and divided by it, goes through the inverse Ingber map at temperature ``T`` (broadcast to ``states[..., 0]``) to
    give a mean; a Gaussian of variance ``1 − confidence`` (``(8,)`` or scalar) around it,
    truncated to [−1, 1] (redrawn, then clipped), goes back through the map: ``v' = v + y·jump``.
    Out-of-range values wrap (circular) or are clipped to the range. Returns ``(..., 8)``."""
    x = np.asarray(states, dtype=np.float64)
    T = np.broadcast_to(np.asarray(T, dtype=np.float64)[..., None], x.shape)
    lo, hi, jump, circ = space.lower, space.upper, space.jump, space.circular
    d = np.asarray(targets, dtype=np.float64) - x
    d = np.where(circ & (d > (hi - lo) / 2), d - (hi - lo), np.where(circ & (d < -(hi - lo) / 2), d + (hi - lo), d))
    mean = ingber_w(np.clip(d / jump, -1.0, 1.0), T)
    sd = np.sqrt(np.clip(1.0 - np.asarray(confidence, dtype=np.float64), 0.0, 1.0))
    w = mean + sd * rng.standard_normal(x.shape)
    for _ in range(_MAX_REDRAWS):
        bad = np.abs(w) > 1.0
        if not bad.any():
            break
        w = np.where(bad, mean + sd * rng.standard_normal(x.shape), w)
    w = np.clip(w, -1.0, 1.0)
    y = np.sign(w) * T * np.expm1(np.abs(w) * np.log1p(1.0 / T))
    out = x + y * jump
    width = hi - lo
    out = np.where(circ & (out > hi), out - width, np.where(circ & (out < lo), out + width, out))
    return np.clip(out, lo, hi)


def accept_probability(e_old, e_new, T_h, err_adj: float) -> np.ndarray:
    """``1`` where ``e_new < e_old``, else ``exp((err_adj·e_old − err_adj·e_new)/T_h)``."""
    e_old = np.asarray(e_old, dtype=np.float64)
    e_new = np.asarray(e_new, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore"):
        p = np.exp(np.minimum((err_adj * e_old - err_adj * e_new) / T_h, 0.0))
    return np.where(e_new < e_old, 1.0, p)


def accept(e_old, e_new, T_h, err_adj: float, u) -> np.ndarray:
    """Jump decisions ``P > U`` for uniforms ``u`` (broadcast) -> bool array."""
    return accept_probability(e_old, e_new, T_h, err_adj) > np.asarray(u)


def evaluations(max_steps: int, params: AnnealParams = ANNEAL_DEFAULT) -> int:
    """Legal evaluations of one run: the step counter starts at K0 and stops at ``max_steps``."""
    return max(0, int(max_steps) - int(params.k0))
