"""Epsilon (Ferrari–Canny) and wrench-space volume qualities, with GraspIt!'s conventions.

The public entry points are :func:`epsilon_quality` (one contact set) and :func:`epsilon_batch`
(many). They need only contact points, contact normals, the object's centre of mass and its max
radius, so anyone can check our numbers against their own.

Definitions (``docs/reference/grasp-quality.md`` Part A; GraspIt! ``contact.cpp``, ``gws.cpp``,
``qualEpsilon.cpp``, ``qualVolume.cpp``):

* **Normals point into the object**: a contact normal is the direction of the normal force the
  hand applies to the object (GraspIt!'s object-side contact normal; ``−`` the outward surface
  normal). Normals are normalised here. Give points, normals and com in the object's frame, as
  GraspIt! does: the tangent frame below depends on the frame's orientation.
* Tangent frame: ``t_x = normalise(n × (1,0,0))``, or ``normalise(n × (0,0,1))`` when
  ``|n·(1,0,0)| > 1 − 1e-9``; ``t_y = normalise(n × t_x)``.
* Friction edges ``(e_x, e_y, e_τ)`` sample a friction ellipsoid with semi-axes ``(1, 1, τ)`` at
  latitudes φ with ``k`` equally spaced directions θ_j = 2πj/k each; edge =
  ``(cosθ cosφ, sinθ cosφ, sinφ) / sqrt(cos²φ + sin²φ / τ²)``.
  ``point8``: φ = {0}, k = {8} (no torsion). ``soft20``: φ = {90°, 45°, 0°, −45°, −90°},
  k = {1, 5, 8, 5, 1}. GraspIt! builds the ellipsoid with τ in **millimetres**; we take the
  per-contact torsion limit τ in metres and use ``1000·τ`` as the semi-axis, so the edge set
  (and epsilon) match GraspIt! exactly (e.g. τ = 1.6408 mm gives the 45° edges r = 0.8539 of the
  BH8-280 virtual-contact file).
* Primitive wrench of each edge (unit normal force):
  ``f = n + μ (e_x t_x + e_y t_y)``, ``τ = ((c − com) × f + μ e_τ n) / r_max`` with ``e_τ`` in
  metres and r_max the object's max radius (com → farthest vertex). μ = 0 (frictionless): one
  wrench ``(n, (c − com) × n / r_max)`` per contact (GraspIt! stores 8 coincident copies; the hull
  is the same).
* L1 grasp wrench space = convex hull of the union of all primitive wrenches, origin not added,
  all 6 dimensions.
* epsilon = min over hull facets of the distance from the origin (−offset of the unit facet
  normal) when the origin is strictly inside the hull, else −1. Also −1 without a hull: no
  contacts, fewer than 7 wrenches, wrenches not spanning 6-D, qhull failure. Computed by
  :mod:`~ddgc_bench.metrics.wrench_hull` (only the nearest facet, certified; exact to ~1e-11 of
  the largest wrench); the few sets it cannot certify, and every set without numba, go to qhull
  (options :attr:`QualityConfig.qhull_options`, joggled: within ~1e-9 of exact).
* ``hull="graspit"`` computes what GraspIt! computes instead: qhull with its options
  (``Pp Qx QJ C-0.0001``) on every set, ε = −1 unless every facet has the origin strictly
  inside, and ε = −1, volume 0 where that qhull stops with an error. It does stop on many
  soft-contact sets whose exact hull is force closure (BENCHMARK.md, metric section); the
  default ``"exact"`` hull does not.
* volume = 6-D hull volume; 0.0 without a hull. Computed by the compiled full hull of
  :func:`~ddgc_bench.metrics.wrench_hull.hull_volume` (certified; equal to qhull's unjoggled
  ``Qt Qx`` hull to ~1e-14, where qhull's joggled ``QJ`` is up to ~1e-9 off), by qhull for the
  few sets it cannot certify and without numba. For grasps whose origin is certified outside
  by the cheap pre-check the volume is reported as 0.0 unless
  :attr:`QualityConfig.volume_when_outside` (GraspIt! reports the hull volume there too).

epsilon and volume are dimensionless (torques ÷ r_max) and unchanged when points, com and r_max
are scaled together (point8; soft20 torsion follows GraspIt!'s millimetre ellipsoid).
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

import numpy as np
from scipy.spatial import ConvexHull

try:  # scipy >= 1.x exposes QhullError here
    from scipy.spatial import QhullError
except ImportError:  # pragma: no cover
    from scipy.spatial.qhull import QhullError  # type: ignore

from ddgc_bench.config import DEFAULT_QUALITY, QualityConfig
from ddgc_bench.errors import InputError, unknown_name_error
from ddgc_bench.metrics import wrench_hull

log = logging.getLogger(__name__)

#: GraspIt!'s test for "normal along x" when choosing the tangent frame (MACHINE_ZERO).
_ALONG_X = 1.0 - 1.0e-9

CONES = ("point8", "soft20")
HULLS = ("exact", "graspit")

#: pre-check stops after this many iterations without a new "outside" certificate
_PATIENCE = 16


class Reason(str, Enum):
    """Why an epsilon is what it is; ``OK`` is a force-closure grasp, every other value means −1."""

    OK = "ok"
    NO_CONTACTS = "no_contacts"
    TOO_FEW_WRENCHES = "too_few_wrenches"
    DEGENERATE = "degenerate"
    ORIGIN_OUTSIDE = "origin_outside"
    QHULL_ERROR = "qhull_error"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class QualityResult:
    """Quality of one contact set: epsilon (−1 when not force closure), hull volume, reason."""

    epsilon: float
    volume: float
    reason: Reason
    n_wrenches: int


class BatchQuality(NamedTuple):
    """Qualities of a batch: ``epsilon (B,) float64``, ``volume (B,) float64`` (NaN when not asked for),
    ``reasons (B,) object`` (:class:`Reason` per grasp), ``counts`` (Counter of reason values)."""

    epsilon: np.ndarray
    volume: np.ndarray
    reasons: np.ndarray
    counts: Counter


# --------------------------------------------------------------------------- friction table

MATERIALS = ("frictionless", "glass", "metal", "plastic", "wood", "rubber", "stone")

#: Static friction coefficients of GraspIt!'s World table (symmetric; frictionless → 0).
_STATIC_MU = {
    ("rubber", "glass"): 1.0, ("rubber", "metal"): 1.0, ("rubber", "plastic"): 1.0,
    ("rubber", "wood"): 1.0, ("rubber", "stone"): 1.5, ("rubber", "rubber"): 2.0,
    ("glass", "glass"): 0.2, ("glass", "metal"): 0.2, ("glass", "plastic"): 0.2,
    ("glass", "wood"): 0.3, ("metal", "metal"): 0.2, ("metal", "plastic"): 0.2,
    ("metal", "wood"): 0.3, ("plastic", "plastic"): 0.3, ("plastic", "wood"): 0.4,
    ("wood", "wood"): 0.4, ("stone", "stone"): 0.7, ("stone", "glass"): 0.3,
    ("stone", "metal"): 0.4, ("stone", "plastic"): 0.4, ("stone", "wood"): 0.6,
}


def friction_coefficient(hand_material: str = "rubber", object_material: str = "wood") -> float:
    """GraspIt!'s static friction coefficient between two materials (default rubber–wood = 1.0)."""
    for name, arg in ((hand_material, "hand_material"), (object_material, "object_material")):
        if name not in MATERIALS:
            raise unknown_name_error(f"material ({arg})", str(name), MATERIALS)
    if "frictionless" in (hand_material, object_material):
        return 0.0
    key = (hand_material, object_material)
    return _STATIC_MU.get(key, _STATIC_MU.get(key[::-1], 0.0))


# --------------------------------------------------------------------------- wrench construction

def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """GraspIt!'s contact tangents for unit normals ``(..., 3)``; returns ``t_x, t_y (..., 3)``."""
    n = np.asarray(normals, dtype=np.float64)
    along_x = np.abs(n[..., 0]) > _ALONG_X
    ref = np.zeros_like(n)
    ref[..., 0] = np.where(along_x, 0.0, 1.0)
    ref[..., 2] = np.where(along_x, 1.0, 0.0)
    tx = np.cross(n, ref)
    tx /= np.linalg.norm(tx, axis=-1, keepdims=True)
    ty = np.cross(n, tx)
    ty /= np.linalg.norm(ty, axis=-1, keepdims=True)
    return tx, ty


def _ellipsoid_edges(latitudes, counts, tau_mm: np.ndarray) -> np.ndarray:
    """Edges ``(..., E, 3)`` of a friction ellipsoid with semi-axes (1, 1, tau_mm (...))."""
    tau = np.asarray(tau_mm, dtype=np.float64)[..., None]
    rows = []
    for phi, k in zip(latitudes, counts):
        theta = np.arange(k) * (2.0 * np.pi / k)
        c, s = np.cos(phi), np.sin(phi)
        denom = np.sqrt(c * c + (s * s) / (tau * tau))  # (..., 1)
        ex = np.cos(theta) * c / denom
        ey = np.sin(theta) * c / denom
        et = np.broadcast_to(s / denom, ex.shape)
        rows.append(np.stack([ex, ey, et], axis=-1))
    return np.concatenate(rows, axis=-2)


_POINT8 = _ellipsoid_edges([0.0], [8], np.ones(()))  # (8, 3), e_tau = 0
_SOFT_LAT = [np.pi / 2, np.pi / 4, 0.0, -np.pi / 4, -np.pi / 2]
_SOFT_CNT = [1, 5, 8, 5, 1]


def friction_edges(cone: str, torsion_limits: np.ndarray | float | None = None) -> np.ndarray:
    """Friction edges ``(e_x, e_y, e_τ)``, e_τ in metres.

    point8 → ``(8, 3)``; soft20 → ``(..., 20, 3)`` for torsion limits τ ``(...)`` in metres.
    """
    if cone == "point8":
        return _POINT8.copy()
    if cone == "soft20":
        if torsion_limits is None:
            raise InputError("torsion_limits: required for cone='soft20' (per-contact torsion "
                             "limit in metres, e.g. 1.64e-3 for the BH8-280)")
        tau_m = np.asarray(torsion_limits, dtype=np.float64)
        edges = _ellipsoid_edges(_SOFT_LAT, _SOFT_CNT, tau_m * 1000.0)
        edges[..., 2] /= 1000.0  # the ellipsoid's torsion axis is in mm, as in GraspIt!
        return edges
    raise unknown_name_error("friction cone", str(cone), CONES)


def primitive_wrenches(points, normals, com, max_radius, mu=1.0, cone="point8",
                       torsion_limits=None) -> np.ndarray:
    """Primitive contact wrenches ``(..., n, E, 6)`` (fx, fy, fz, τx, τy, τz).

    points, normals: ``(..., n, 3)`` (normals into the object, normalised here);
    com: ``(..., 3)``; max_radius: ``(...)``; torsion_limits: ``(..., n)`` metres (soft20 only).
    With μ = 0, E = 1 (one frictionless wrench per contact). No validation (see callers).
    """
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    com = np.asarray(com, dtype=np.float64)
    r = np.asarray(max_radius, dtype=np.float64)
    if mu == 0.0:
        edges = np.zeros(p.shape[:-1] + (1, 3))
    elif cone == "soft20":
        edges = friction_edges(cone, np.broadcast_to(torsion_limits, p.shape[:-1]))
    else:
        edges = np.broadcast_to(friction_edges(cone), p.shape[:-1] + _POINT8.shape)
    tx, ty = tangent_frames(n)
    ex, ey, et = edges[..., 0:1], edges[..., 1:2], edges[..., 2:3]  # (..., n, E, 1)
    f = n[..., None, :] + mu * (ex * tx[..., None, :] + ey * ty[..., None, :])
    arm = (p - com[..., None, :])[..., None, :]
    torque = (np.cross(arm, f) + mu * et * n[..., None, :]) / r[..., None, None, None]
    return np.concatenate([f, torque], axis=-1)


# --------------------------------------------------------------------------- input handling

def _as_padded(points, normals, mask, torsion_limits):
    """Pad ragged lists into ``(B, N, 3)`` arrays; returns points, normals, mask, torsion."""
    if isinstance(points, np.ndarray) and points.ndim == 3:
        p = np.asarray(points, dtype=np.float64)
        n = np.asarray(normals, dtype=np.float64)
        if n.shape != p.shape:
            raise InputError(f"normals: shape {n.shape} does not match points {p.shape}")
        m = np.ones(p.shape[:2], bool) if mask is None else np.asarray(mask, dtype=bool)
        if m.shape != p.shape[:2]:
            raise InputError(f"mask: shape {m.shape}, expected {p.shape[:2]}")
        tau = None if torsion_limits is None else np.broadcast_to(
            np.asarray(torsion_limits, dtype=np.float64), p.shape[:2])
        return p, n, m, tau
    if not isinstance(points, (list, tuple)) or not isinstance(normals, (list, tuple)):
        raise InputError("points: give a (B, n_max, 3) array with a mask, or a list of (n_i, 3) "
                         "arrays (normals likewise)")
    if len(points) != len(normals):
        raise InputError(f"normals: {len(normals)} contact sets for {len(points)} point sets")
    sets_p = [np.asarray(x, dtype=np.float64).reshape(-1, 3) for x in points]
    sets_n = [np.asarray(x, dtype=np.float64).reshape(-1, 3) for x in normals]
    B = len(sets_p)
    N = max([len(x) for x in sets_p] + [1])
    p = np.zeros((B, N, 3))
    n = np.zeros((B, N, 3))
    n[..., 2] = 1.0
    m = np.zeros((B, N), bool)
    tau = None if torsion_limits is None else np.ones((B, N))
    for b, (sp, sn) in enumerate(zip(sets_p, sets_n)):
        if sp.shape != sn.shape:
            raise InputError(f"normals: set {b} has shape {sn.shape}, points {sp.shape}")
        p[b, :len(sp)], n[b, :len(sp)], m[b, :len(sp)] = sp, sn, True
        if tau is not None:
            ragged = isinstance(torsion_limits, (list, tuple))  # np.ndim fails on ragged lists
            tl = torsion_limits[b] if ragged or np.ndim(torsion_limits) else torsion_limits
            tau[b, :len(sp)] = np.broadcast_to(np.asarray(tl, dtype=np.float64), (len(sp),))
    return p, n, m, tau


def _check_finite(name: str, arr: np.ndarray, where: np.ndarray | None = None) -> None:
    bad = ~np.isfinite(arr)
    if where is not None:
        bad &= where
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{name}: non-finite value (NaN or inf) at index {idx}; "
                         "pass finite numbers")


# --------------------------------------------------------------------------- public API

def epsilon_batch(points, normals, com, max_radius, mask=None, mu: float | None = None,
                  cone: str | None = None, torsion_limits=None,
                  config: QualityConfig = DEFAULT_QUALITY, volume: bool = True,
                  hull: str | None = None) -> BatchQuality:
    """Epsilon and volume of B contact sets; never raises for degenerate sets.

    points, normals: ``(B, n_max, 3) float64`` with ``mask (B, n_max) bool`` (True = real
        contact), or lists of ``(n_i, 3)`` arrays. Normals point into the object.
    com: ``(3,)`` or ``(B, 3)``; max_radius: scalar or ``(B,)`` (metres, > 0).
    mu, cone: default from ``config`` (1.0, "point8").
    torsion_limits: soft20 only; scalar, ``(B, n_max)`` or a list of ``(n_i,)`` (metres).
    volume: also compute the hull volume (the compiled full hull, qhull where it cannot certify
        one); False skips it (volume NaN) and is faster: epsilon alone comes from
        :mod:`~ddgc_bench.metrics.wrench_hull`.
    hull: ``"exact"`` or ``"graspit"`` (GraspIt!'s qhull call, failures included; see
        :class:`~ddgc_bench.config.QualityConfig`); default from ``config``.
    Returns :class:`BatchQuality` (epsilon (B,), volume (B,), reasons (B,), counts).
    Raises :class:`InputError` for NaN/inf inputs (naming the argument), bad shapes, μ < 0,
    max_radius ≤ 0, unknown cone.
    """
    mu = float(config.mu if mu is None else mu)
    cone = config.cone if cone is None else cone
    hull = config.hull if hull is None else hull
    if cone not in CONES:
        raise unknown_name_error("friction cone", str(cone), CONES)
    if hull not in HULLS:
        raise unknown_name_error("hull", str(hull), HULLS)
    if not np.isfinite(mu) or mu < 0:
        raise InputError(f"mu: friction coefficient must be finite and >= 0, got {mu}")
    p, n, m, tau = _as_padded(points, normals, mask, torsion_limits)
    B, N = m.shape
    _check_finite("points", p, m[..., None])
    _check_finite("normals", n, m[..., None])
    com = np.broadcast_to(np.asarray(com, dtype=np.float64), (B, 3)) if B else np.zeros((0, 3))
    _check_finite("com", com)
    r = np.broadcast_to(np.asarray(max_radius, dtype=np.float64), (B,))
    _check_finite("max_radius", r)
    if (r <= 0).any():
        raise InputError(f"max_radius: must be > 0 (object's max radius in metres), got {r.min()}")
    if cone == "soft20" and mu > 0:
        if tau is None:
            raise InputError("torsion_limits: required for cone='soft20' (per-contact torsion "
                             "limit in metres, e.g. 1.64e-3 for the BH8-280)")
        _check_finite("torsion_limits", tau, m)
        if (tau[m] <= 0).any():
            raise InputError("torsion_limits: must be > 0 metres")
    norms = np.linalg.norm(n, axis=-1)
    if (m & (norms < 1e-12)).any():
        raise InputError("normals: zero-length normal; give unit normals pointing into the object")

    # padded contacts get harmless values so the vectorised maths stays finite
    p = np.where(m[..., None], p, 0.0)
    n = np.where(m[..., None], n, np.array([0.0, 0.0, 1.0]))
    if tau is not None:
        tau = np.where(m, tau, 1.0)
    W = primitive_wrenches(p, n, com, r, mu, cone, tau)  # (B, N, E, 6)
    E = W.shape[2]
    W = W.reshape(B, N * E, 6)
    wmask = np.repeat(m, E, axis=1)  # (B, N*E)
    n_w = wmask.sum(axis=1)

    if hull == "graspit":
        return _graspit_hulls(W, wmask, m.sum(axis=1) > 0, config.graspit_qhull_options, volume)

    eps = np.full(B, -1.0)
    vol = np.zeros(B) if volume else np.full(B, np.nan)
    reasons = np.empty(B, dtype=object)
    reasons[:] = Reason.OK
    reasons[m.sum(axis=1) == 0] = Reason.NO_CONTACTS
    few = (n_w > 0) & (n_w < 7)
    reasons[few] = Reason.TOO_FEW_WRENCHES
    todo = np.flatnonzero(n_w >= 7)

    if todo.size:
        Wt, mt = W[todo], wmask[todo]
        mean = (Wt * mt[..., None]).sum(1) / n_w[todo, None]
        centred = np.where(mt[..., None], Wt - mean[:, None, :], 0.0)
        sv = np.linalg.svd(centred, compute_uv=False)  # (b, 6)
        flat = sv[:, -1] <= config.rank_rtol * sv[:, 0]
        reasons[todo[flat]] = Reason.DEGENERATE
        todo, mean = todo[~flat], mean[~flat]

    # the pre-check spares qhull's full hull; the compiled wrench hull finds "outside" faster itself
    precheck = volume or not wrench_hull.AVAILABLE
    if todo.size and precheck and config.precheck_iterations > 0 and not config.volume_when_outside:
        outside = _certify_outside(W[todo], wmask[todo], mean, config.precheck_iterations)
        reasons[todo[outside]] = Reason.ORIGIN_OUTSIDE
        todo = todo[~outside]

    use_qhull = todo
    if todo.size and wrench_hull.AVAILABLE:
        order = np.argsort(~wmask[todo], axis=1, kind="stable")  # each set's wrenches first
        Wt = np.take_along_axis(W[todo], order[..., None], axis=1)
        e, status = wrench_hull.hull_epsilon(Wt, n_w[todo], config.closure_tol)
        ok = status == wrench_hull.OK
        eps[todo[ok]] = e[ok]
        reasons[todo[status == wrench_hull.OUTSIDE]] = Reason.ORIGIN_OUTSIDE
        failed = status == wrench_hull.FAIL
        if failed.any():
            log.debug("wrench hull: %d of %d sets not certified; qhull decides", failed.sum(), todo.size)
        use_qhull = todo[failed]
        if volume:  # the compiled full hull; qhull where it cannot certify one
            v, vstatus = wrench_hull.hull_volume(Wt, n_w[todo])
            done = vstatus == wrench_hull.OK
            vol[todo[done]] = v[done]
            use_qhull = np.union1d(use_qhull, todo[~done])
        fallback = set(todo[failed].tolist())
    else:
        fallback = set(todo.tolist())

    for b in use_qhull:
        pts = W[b][wmask[b]]
        try:
            hull = ConvexHull(pts, qhull_options=config.qhull_options)
        except (QhullError, ValueError) as exc:
            log.debug("qhull failed on grasp %d: %s", b, str(exc).splitlines()[0] if str(exc) else exc)
            if b in fallback:
                reasons[b] = Reason.QHULL_ERROR
            continue
        if volume:
            vol[b] = hull.volume
        if b in fallback:
            e = float(-hull.equations[:, -1].max())
            if e > config.closure_tol:
                eps[b] = e
            else:
                reasons[b] = Reason.ORIGIN_OUTSIDE
    counts = Counter(str(x) for x in reasons)
    return BatchQuality(eps, vol, reasons, counts)


def _graspit_hulls(W: np.ndarray, wmask: np.ndarray, has_contacts: np.ndarray, options: str,
                   volume: bool) -> BatchQuality:
    """GraspIt!'s GWS (``gws.cpp``) and epsilon (``qualEpsilon.cpp``) on wrenches ``W (B, M, 6)``:
    qhull with GraspIt!'s options on every set that has contacts; a qhull error clears the hull
    (epsilon −1, volume 0); epsilon is −1 unless every facet has the origin strictly inside."""
    B = len(W)
    eps = np.full(B, -1.0)
    vol = np.zeros(B) if volume else np.full(B, np.nan)
    reasons = np.empty(B, dtype=object)
    reasons[:] = Reason.NO_CONTACTS
    for b in np.flatnonzero(has_contacts):
        try:
            h = ConvexHull(W[b][wmask[b]], qhull_options=options)
        except (QhullError, ValueError):
            reasons[b] = Reason.QHULL_ERROR
            continue
        offsets = h.equations[:, -1]
        if volume:
            vol[b] = h.volume
        if (offsets < 0).all():
            eps[b], reasons[b] = float(-offsets.max()), Reason.OK
        else:
            reasons[b] = Reason.ORIGIN_OUTSIDE
    return BatchQuality(eps, vol, reasons, Counter(str(x) for x in reasons))


def epsilon_quality(points, normals, com, max_radius: float, mu: float | None = None,
                    cone: str | None = None, torsion_limits=None,
                    config: QualityConfig = DEFAULT_QUALITY) -> QualityResult:
    """GraspIt!-style epsilon and volume of one contact set.

    points: ``(n, 3)`` contact locations; normals: ``(n, 3)`` pointing **into** the object (the
    direction of the normal force on the object); com: ``(3,)``; max_radius: the object's max
    radius (com → farthest vertex), same length unit as points; mu: friction coefficient
    (default 1.0); cone: ``"point8"`` | ``"soft20"``; torsion_limits: ``(n,)`` or scalar, metres
    (soft20). Returns :class:`QualityResult`; epsilon is −1 with a :class:`Reason` when the set
    is not force closure. Raises :class:`InputError` for NaN or malformed input.
    """
    p = np.asarray(points, dtype=np.float64)
    nn = np.asarray(normals, dtype=np.float64)
    if p.size == 0:
        p = p.reshape(0, 3)
    if nn.size == 0:
        nn = nn.reshape(0, 3)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points: expected shape (n, 3), got {p.shape}")
    if nn.shape != p.shape:
        raise InputError(f"normals: expected shape {p.shape}, got {nn.shape}")
    com = np.asarray(com, dtype=np.float64)
    if com.shape != (3,):
        raise InputError(f"com: expected shape (3,), got {com.shape}")
    if np.ndim(max_radius) != 0:
        raise InputError("max_radius: expected a scalar")
    tau = None
    if torsion_limits is not None:
        tau = np.broadcast_to(np.asarray(torsion_limits, dtype=np.float64), (len(p),))[None]
    res = epsilon_batch(p[None], nn[None], com, float(max_radius), None, mu, cone, tau, config)
    n_w = len(p) * (1 if (config.mu if mu is None else mu) == 0 else
                    (20 if (config.cone if cone is None else cone) == "soft20" else 8))
    return QualityResult(float(res.epsilon[0]), float(res.volume[0]), res.reasons[0], n_w)


def object_reference(vertices, faces=None, com=None) -> tuple[np.ndarray, float]:
    """Centre of mass and max radius of an object, GraspIt!'s defaults.

    vertices: ``(V, 3)``; faces: ``(F, 3) int`` (needed when com is None); com: ``(3,)`` or None
    for the area-weighted surface centroid (GraspIt!'s ``computeDefaultCoG``). The max radius is
    the largest distance from com to a vertex (``computeDefaultMaxRadius``).
    """
    v = np.asarray(vertices, dtype=np.float64)
    _check_finite("vertices", v)
    if com is None:
        if faces is None:
            raise InputError("faces: needed to compute the default centre of mass (or pass com)")
        tri = v[np.asarray(faces, dtype=np.int64)]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        if area.sum() <= 0:
            raise InputError("faces: the mesh has zero surface area")
        com = (tri.mean(axis=1) * area[:, None]).sum(0) / area.sum()
    com = np.asarray(com, dtype=np.float64)
    _check_finite("com", com)
    return com, float(np.linalg.norm(v - com, axis=1).max())


# --------------------------------------------------------------------------- pre-check

def _certify_outside(W: np.ndarray, wmask: np.ndarray, x0: np.ndarray, iters: int) -> np.ndarray:
    """Gilbert iterations towards the hull point nearest the origin; ``(b,) bool`` True where a
    strictly separating direction was found (all wrenches w satisfy w·x > 0, so the origin is
    outside the hull and epsilon is −1 whatever qhull would add). W ``(b, M, 6)``."""
    x = x0.copy()
    scale = np.linalg.norm(W, axis=-1).max(axis=1)
    done = np.zeros(len(W), bool)
    alive = np.ones(len(W), bool)
    idle = 0
    for _ in range(iters):
        if idle >= _PATIENCE:  # nothing certified lately: the rest are (nearly) closure sets
            break
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        Wi, xi = W[idx], x[idx]
        dots = np.einsum("bmk,bk->bm", Wi, xi)
        dots = np.where(wmask[idx], dots, np.inf)
        j = dots.argmin(axis=1)
        lo = dots[np.arange(idx.size), j]
        xn = np.linalg.norm(xi, axis=1)
        sep = lo > 1e-9 * xn * scale[idx]
        done[idx[sep]] = True
        idle = 0 if sep.any() else idle + 1
        tiny = xn <= 1e-12 * scale[idx]
        alive[idx[sep | tiny]] = False
        s = Wi[np.arange(idx.size), j]
        d = s - xi
        dd = np.einsum("bk,bk->b", d, d)
        gamma = np.clip(-np.einsum("bk,bk->b", xi, d) / np.maximum(dd, 1e-300), 0.0, 1.0)
        x[idx] = xi + gamma[:, None] * d
    return done
