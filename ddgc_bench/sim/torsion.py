"""Per-contact soft-contact torsion from local curvature: paraboloid fits and a mattress model.

GraspIt! makes every BH8-280 contact soft (its links are elastic, Young's modulus 1500) and gives
each one a torsional semi-axis of the 20-edge friction ellipsoid that depends on the local shape
of the two bodies (``grasp-quality.md`` A3). This module derives that value from first
principles, as follows; it is written from the reference sheet's facts, not from GraspIt!'s code.

Curvature
---------
Around a contact, each body's surface is fitted by a paraboloid in the contact frame (``z``
along the object's outward normal, towards the hand): mesh vertices within
``curvature_radius`` of the contact point on the side facing the other body are fitted by
least squares with ``z = A u² + B uv + C v² + D u + E v + F``. Its Hessian ``H = [[2A, B],
[B, 2C]]`` is the body's second fundamental form there. The gap between the two surfaces is
``g(u, v) = z_hand − z_object ≈ ½ (u, v) (H_hand − H_object) (u, v)ᵀ``, so the **relative
curvature** is ``K = H_hand − H_object`` and its eigenvalues ``k₁, k₂`` give the relative
radii ``R = 1/k``. The contact is **degenerate**, and both radii fall back to
``Tolerances.torsion_default_radius`` (20 mm, the reference sheet's default), where either
body's fit fails (fewer than 6 vertices within ``torsion_fit_radius`` on the facing side, as on
a coarse mesh, or an ill-conditioned fit); a single radius that is not positive and finite
(flat or concave in that direction) also falls back to it. Measured against GraspIt!'s own
values (``benchmarks/fidelity_contacts.py``; the figures are in BENCHMARK.md, Metrics), a 3 mm
fit radius reproduces GraspIt!'s torsion for most of its contacts on its mug and flask, whose
values are mostly the default, while on its coarse box and cylinder meshes GraspIt! finds
curvatures that this fit does not. Fitting the hand's side on either the generated link meshes
or GraspIt!'s own, or taking a flat body where a fit fails, agrees worse.

Mattress model
--------------
An elastic layer of thickness ``h`` on a rigid base (the "mattress"), pressed by a rigid
paraboloid ``g(u, v) = u²/(2R₁) + v²/(2R₂)`` to a depth ``δ``, takes a local pressure
``p = (E / h) · (δ − g)`` where ``g < δ``. The contact patch is the ellipse with semi-axes
``a = √(2 R₁ δ)``, ``b = √(2 R₂ δ)``; the normal force is the volume of that paraboloid cap,
``F = (E / h) · π a b δ / 2 = (E / h) · π √(R₁ R₂) · δ²``, so for a given force
``δ = √(F h / (π E √(R₁ R₂)))``. With this pressure (parabolic in the radius for a circular patch)
the largest friction torque per unit normal force and unit μ is
``∫ p r dA / ∫ p dA = (8/15) a``; for the ellipse, with ``a`` replaced by ``√(a b)``,

    torsion = (8/15) · √(a b)    (metres; GraspIt! prints it × 1000, in mm)

with GraspIt!'s values ``h`` = 3 mm, ``F`` = 5 N and ``E`` = the larger Young's modulus of the two
bodies (1500 for the BH8-280 links, used as given in SI units). With ``R₁ = R₂ = 20 mm`` this is
11.9807 mm, the value most of GraspIt!'s contacts on its mug and flask carry.
"""

from __future__ import annotations

import numpy as np

from ddgc_bench.config import DEFAULT_TOLERANCES, Tolerances

__all__ = ["mattress_torsion", "tangent_frames", "fit_hessians", "relative_radii",
           "contact_torsion_from_vertices"]

_MIN_FIT_POINTS = 6


def mattress_torsion(r1, r2, youngs: float = DEFAULT_TOLERANCES.torsion_youngs,
                     thickness: float = DEFAULT_TOLERANCES.torsion_thickness,
                     force: float = DEFAULT_TOLERANCES.torsion_force) -> np.ndarray:
    """Torsional semi-axis (m) of soft contacts with relative radii ``r1, r2 (N,)`` (m, > 0):
    ``(8/15)·√(a b)`` of the mattress contact ellipse (see the module notes). Returns ``(N,)``."""
    r1 = np.asarray(r1, dtype=np.float64)
    r2 = np.asarray(r2, dtype=np.float64)
    rg = np.sqrt(r1 * r2)
    depth = np.sqrt(force * thickness / (np.pi * youngs * rg))
    ab = 2.0 * depth * rg          # a·b = √(2 R₁ δ)·√(2 R₂ δ)
    return (8.0 / 15.0) * np.sqrt(ab)


def tangent_frames(normals) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents ``t_u, t_v (N, 3)`` with ``(t_u, t_v, n)`` right-handed, for unit
    ``normals (N, 3)``."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    ref = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    tu = np.cross(ref, n)
    tu /= np.linalg.norm(tu, axis=1, keepdims=True)
    return tu, np.cross(n, tu)


def fit_hessians(vertices, vertex_normals, points, normals, radius: float, facing: float = 1.0,
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Paraboloid fits of one mesh around many surface points.

    vertices, vertex_normals: ``(V, 3)`` of the mesh (same frame as the points);
    points ``(N, 3)``: surface points; normals ``(N, 3)``: unit frame normals ``z`` (the fit is
    ``z = A u² + B uv + C v² + D u + E v + F`` in the frame of :func:`tangent_frames`);
    radius: vertices within this distance (m) are used; facing: ``+1`` uses vertices whose
    normal points along ``z`` (the object's side, ``z`` = its outward normal), ``−1`` those
    against it (the hand's side of the same frame).
    Returns ``H (N, 2, 2)`` (the Hessian ``[[2A, B], [B, 2C]]``; 0 where not fitted) and
    ``fitted (N,) bool`` (at least 6 usable vertices and a well-conditioned fit).
    """
    from scipy.spatial import cKDTree

    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    VN = np.asarray(vertex_normals, dtype=np.float64).reshape(-1, 3)
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    N = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    H = np.zeros((len(P), 2, 2))
    fitted = np.zeros(len(P), bool)
    if len(P) == 0 or len(V) == 0:
        return H, fitted
    tu, tv = tangent_frames(N)
    near = cKDTree(V).query_ball_point(P, radius)
    for i, idx in enumerate(near):
        if len(idx) < _MIN_FIT_POINTS:
            continue
        idx = np.asarray(idx)
        idx = idx[facing * (VN[idx] @ N[i]) > 0.0]
        if len(idx) < _MIN_FIT_POINTS:
            continue
        d = V[idx] - P[i]
        u, v, z = d @ tu[i], d @ tv[i], d @ N[i]
        s = 1.0 / radius  # scale to unit size for conditioning
        us, vs = u * s, v * s
        X = np.column_stack([us * us, us * vs, vs * vs, us, vs, np.ones_like(us)])
        sv = np.linalg.svd(X, compute_uv=False)
        if sv[-1] < 1e-6 * sv[0]:
            continue
        coef = np.linalg.lstsq(X, z * s, rcond=None)[0]
        a, b, c = coef[:3] * s  # back to 1/m
        H[i] = [[2 * a, b], [b, 2 * c]]
        fitted[i] = True
    return H, fitted


def relative_radii(h_object, h_hand, default: float = DEFAULT_TOLERANCES.torsion_default_radius,
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Relative radii ``(R₁, R₂) (N,)`` (m) of contacts from the two bodies' Hessians
    ``(N, 2, 2)`` in the common contact frame: eigenvalues of ``H_hand − H_object``; a radius that
    is not positive and finite becomes ``default``."""
    K = np.asarray(h_hand, dtype=np.float64) - np.asarray(h_object, dtype=np.float64)
    k = np.linalg.eigvalsh(0.5 * (K + np.swapaxes(K, -1, -2))) if len(K) else np.zeros((0, 2))
    with np.errstate(divide="ignore"):
        r = np.where(k > 0, 1.0 / np.where(k > 0, k, 1.0), np.inf)
    r = np.where(np.isfinite(r) & (r > 0), r, default)
    return r[:, 1], r[:, 0]


def contact_torsion_from_vertices(points, normals, object_vertices, object_vertex_normals,
                                  hand_points, hand_vertices, hand_vertex_normals,
                                  tolerances: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Soft-contact torsion (m) of N contacts (all in one frame).

    points ``(N, 3)``: contacts on the object surface; normals ``(N, 3)``: the object's outward
    unit normals there; object_vertices / object_vertex_normals ``(V, 3)``; hand_points
    ``(N, 3)``: the contacts' points on the hand; hand_vertices / hand_vertex_normals: the
    contact link's mesh, posed in the same frame, ``(N, W, 3)`` arrays or a list of N ``(W_i, 3)``
    arrays (one link mesh per contact). Returns ``(N,)``.
    """
    t = tolerances
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    h_obj, ok_obj = fit_hessians(object_vertices, object_vertex_normals, P, n, t.torsion_fit_radius, +1.0)
    h_hand = np.zeros_like(h_obj)
    ok_hand = np.zeros(len(P), bool)
    HP = np.asarray(hand_points, dtype=np.float64).reshape(-1, 3)
    for i in range(len(P)):
        h, ok = fit_hessians(hand_vertices[i], hand_vertex_normals[i], HP[i:i + 1], n[i:i + 1],
                             t.torsion_fit_radius, -1.0)
        h_hand[i], ok_hand[i] = h[0], ok[0]
    r1, r2 = relative_radii(h_obj, h_hand, t.torsion_default_radius)
    degenerate = ~(ok_obj & ok_hand)
    r1[degenerate] = r2[degenerate] = t.torsion_default_radius
    return mattress_torsion(r1, r2, t.torsion_youngs, t.torsion_thickness, t.torsion_force)
