"""Known-answer tests of the GraspIt!-style epsilon and volume qualities."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddgc_bench.config import QualityConfig
from ddgc_bench.errors import InputError
from ddgc_bench.metrics import wrench_hull
from ddgc_bench.metrics.quality import (
    Reason,
    epsilon_batch,
    epsilon_quality,
    friction_coefficient,
    friction_edges,
    object_reference,
    primitive_wrenches,
    tangent_frames,
)

AXES = np.eye(3)
SPHERE6 = np.r_[AXES, -AXES]  # contacts at ±x, ±y, ±z on the unit sphere


def cube12(s: float = 1.0):
    """12 frictionless contacts on the cube [-s, s]^3 (two per face, offset by s/2)."""
    h = s / 2
    pts, nrm = [], []
    for sx in (-1, 1):
        for sz in (-1, 1):
            pts += [(sx * s, 0, sz * h), (sz * h, sx * s, 0), (0, sz * h, sx * s)]
            nrm += [(-sx, 0, 0), (0, -sx, 0), (0, 0, -sx)]
    return np.array(pts, float), np.array(nrm, float)


def test_frictionless_cube_epsilon_and_volume_analytic():
    """Cube [-s, s]^3, com 0, r_max = s√3, μ = 0, 12 contacts: on face x = ∓s at (∓s, 0, ±s/2)
    pushing ±x, on face y = ∓s at (±s/2, ∓s, 0), on face z = ∓s at (0, ±s/2, ∓s).

    Each frictionless wrench is (n, c × n / r_max). With k = (s/2)/r_max = 1/(2√3) the 12 wrenches
    are ±(x̂ | ±k ŷ), ±(ŷ | ±k ẑ), ±(ẑ | ±k x̂): three rectangles R_i = {(±1, ±k)} lying in the
    mutually orthogonal planes (f_x, τ_y), (f_y, τ_z), (f_z, τ_x). The hull of sets in orthogonal
    subspaces has support h(u) = max_i h_{R_i}(u_i) with h_R(α, β) = |α| + k|β| ≥ k‖u_i‖ (k < 1).
    For a unit u, Σ‖u_i‖² = 1, so max_i ‖u_i‖ ≥ 1/√3 and h(u) ≥ k/√3, with equality at the pure
    torque u = (0, 0, 0, 1, 1, 1)/√3. Hence ε = k/√3 = 1/6.
    Volume: for convex bodies K_i of dims d_i in orthogonal subspaces, each containing the origin,
    vol conv(∪K_i) = Π d_i! / (Σ d_i)! · Π vol K_i = 8/720 · (2 · 2k)^3 = (2/√3)^3 / 90.
    """
    for s in (1.0, 0.037):
        p, n = cube12(s)
        res = epsilon_quality(p, n, np.zeros(3), s * math.sqrt(3), mu=0.0)
        assert res.reason == Reason.OK
        assert res.epsilon == pytest.approx(1 / 6, abs=1e-6)
        assert res.volume == pytest.approx((2 / math.sqrt(3)) ** 3 / 90, rel=1e-6)


def test_frictional_sphere_six_contacts_closed_form():
    """Unit sphere, com 0, r_max = 1, contacts at ±x, ±y, ±z with inward normals, 8 edges.

    Contact c = e (normal −e), edge direction d ⊥ e: w = (−e + μd, μ e × d). GraspIt!'s tangent
    frames are axis-aligned here (e.g. n = −x̂ → t_x = n × ẑ = ŷ, t_y = n × t_x = −ẑ), so each
    contact's 8 edge directions are the 4 axis and 4 diagonal directions of its face plane.
    Along the pure-torque direction u* = (0 | b), b = (−1, −1, 1)/√3, the support is
    h(u*) = μ max_{e,d} d·(b × e); |b × e| = √(2/3) for every axis e and b × e is a diagonal of
    the face plane, e.g. b × x̂ = (0, 1, 1)/√3, which is an edge direction. So h(u*) = μ√(2/3):
    the facet with normal u* lies at distance μ√(2/3), and ε ≤ μ√(2/3). (h(a, b) ≥ h(0, b)
    for all (a, b) by the f ↦ −f symmetry of the wrench set and convexity; that the pure-torque
    facet is the nearest one is what the hull computation establishes.) ε = μ√(2/3).
    """
    for mu in (1.0, 0.5, 0.3):
        res = epsilon_quality(SPHERE6, -SPHERE6, np.zeros(3), 1.0, mu=mu)
        assert res.reason == Reason.OK
        assert res.epsilon == pytest.approx(mu * math.sqrt(2 / 3), abs=1e-6)
        assert res.volume > 0


def test_tangent_frame_graspit_rule():
    n = np.array([[0, 0, -1.0], [-1, 0, 0], [1, 0, 0], [0, 1, 0]])
    tx, ty = tangent_frames(n)
    # n = -z: t_x = n × x̂ = (0, -1, 0), t_y = n × t_x = (-1, 0, 0)
    np.testing.assert_allclose(tx[0], [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(ty[0], [-1, 0, 0], atol=1e-15)
    # n along ±x: t_x = n × ẑ
    np.testing.assert_allclose(tx[1], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(ty[1], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(tx[2], [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(np.einsum("ij,ij->i", tx, n), 0, atol=1e-15)
    np.testing.assert_allclose(np.einsum("ij,ij->i", ty, n), 0, atol=1e-15)


def test_primitive_wrench_by_hand():
    """Contact at (0, 0, 2) on an object with com (0, 0, 1), r_max 4, normal −z, μ 0.5.
    Edge 0 (θ = 0) is t_x = (0, −1, 0): f = (0, −0.5, −1); arm = (0, 0, 1);
    arm × f = (0·(−1) − 1·(−0.5), 1·0 − 0·(−1), 0) = (0.5, 0, 0); τ = (0.125, 0, 0)."""
    W = primitive_wrenches(np.array([[0, 0, 2.0]]), np.array([[0, 0, -3.0]]),
                           np.array([0, 0, 1.0]), 4.0, mu=0.5)
    assert W.shape == (1, 8, 6)
    np.testing.assert_allclose(W[0, 0], [0, -0.5, -1, 0.125, 0, 0], atol=1e-15)
    np.testing.assert_allclose(W[0, :, 2], -1.0)  # unit normal force on every edge


def test_soft20_edges_match_bh8_virtual_contact_table():
    """barrett-bh8-280.md §9: τ_max 1.6408 / 1.6886 / 1.6398 mm ↔ 45° radii 0.8539 / 0.8604 /
    0.8538; 20 edges by latitude with counts 1, 5, 8, 5, 1."""
    for tau_mm, r in ((1.6408, 0.8539), (1.6886, 0.8604), (1.6398, 0.8538)):
        e = friction_edges("soft20", tau_mm / 1000)
        assert e.shape == (20, 3)
        np.testing.assert_allclose(e[0], [0, 0, tau_mm / 1000], atol=1e-15)
        np.testing.assert_allclose(np.hypot(e[1:6, 0], e[1:6, 1]), r, atol=5e-5)
        np.testing.assert_allclose(e[1:6, 2] * 1000, r, atol=5e-5)
        np.testing.assert_allclose(np.hypot(e[6:14, 0], e[6:14, 1]), 1.0)
        np.testing.assert_allclose(e[6:14, 2], 0.0)
        np.testing.assert_allclose(e[-1], [0, 0, -tau_mm / 1000], atol=1e-15)
    np.testing.assert_allclose(friction_edges("point8")[:, 2], 0.0)


def test_antipodal_frictionless_is_minus_one():
    p = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    res = epsilon_quality(p, -p, np.zeros(3), 1.0, mu=0.0)
    assert res.epsilon == -1.0 and res.reason == Reason.TOO_FEW_WRENCHES and res.volume == 0.0


def test_no_contacts():
    res = epsilon_quality(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3), 1.0)
    assert res.epsilon == -1.0 and res.reason == Reason.NO_CONTACTS


def _cap(n: int, polar_deg: float) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    a = math.radians(polar_deg)
    return np.stack([np.sin(a) * np.cos(t), np.sin(a) * np.sin(t), np.full(n, math.cos(a))], 1)


def test_degenerate_sets_inside_batch_never_raise(monkeypatch):
    """Each bad set gives −1 with its counted reason; the good one in the same batch is unharmed.

    one contact: its 8 wrenches span 3 dimensions → degenerate.
    parallel normals: every wrench has n·f = 1, an affine hyperplane → degenerate.
    coplanar frictionless (7 contacts on the equator, normals in the plane): wrenches
    (fx, fy, 0 | 0, 0, τz) → degenerate.
    cap grasp (6 contacts 30° from the pole, μ 0.2): every force has f_z < 0 → origin outside.
    """
    ring = _cap(7, 90.0)
    cap = _cap(6, 30.0)
    points = [SPHERE6, np.array([[1.0, 0, 0]]), ring[:4], ring, cap, np.zeros((0, 3)),
              np.array([[1.0, 0, 0], [-1.0, 0, 0]])]
    normals = [-SPHERE6, np.array([[-1.0, 0, 0]]), np.tile([0, 0, -1.0], (4, 1)), -ring, -cap,
               np.zeros((0, 3)), np.array([[-1.0, 0, 0], [1.0, 0, 0]])]
    expected = [Reason.OK, Reason.DEGENERATE, Reason.DEGENERATE, Reason.DEGENERATE,
                Reason.ORIGIN_OUTSIDE, Reason.NO_CONTACTS, Reason.TOO_FEW_WRENCHES]
    mus = [1.0, 1.0, 1.0, 0.0, 0.2, 1.0, 0.0]
    for cfg in (QualityConfig(), QualityConfig(precheck_iterations=0)):
        got = [epsilon_batch([p], [n], np.zeros(3), 1.0, mu=mu, config=cfg)
               for p, n, mu in zip(points, normals, mus)]
        assert [g.reasons[0] for g in got] == expected
        assert got[0].epsilon[0] > 0
        assert all(g.epsilon[0] == -1.0 for g in got[1:])
    # mixed in one batch (one μ): never raises, reasons counted
    res = epsilon_batch(points[:3] + points[4:6], normals[:3] + normals[4:6], np.zeros(3), 1.0,
                        mu=0.2)
    assert list(res.reasons) == [Reason.OK, Reason.DEGENERATE, Reason.DEGENERATE,
                                 Reason.ORIGIN_OUTSIDE, Reason.NO_CONTACTS]
    assert res.counts == {"ok": 1, "degenerate": 2, "origin_outside": 1, "no_contacts": 1}

    # qhull failure (forced by an option qhull rejects) is caught and counted where qhull
    # decides epsilon (no numba, or a set the wrench hull cannot certify) ...
    monkeypatch.setattr(wrench_hull, "AVAILABLE", False)
    bad = epsilon_batch([SPHERE6], [-SPHERE6], np.zeros(3), 1.0,
                        config=QualityConfig(qhull_options="E-1"))
    assert bad.reasons[0] == Reason.QHULL_ERROR and bad.epsilon[0] == -1.0
    assert bad.counts == {"qhull_error": 1}
    monkeypatch.undo()
    # ... is not called where the compiled hulls give epsilon and the volume ...
    good = epsilon_batch([SPHERE6], [-SPHERE6], np.zeros(3), 1.0)
    bad = epsilon_batch([SPHERE6], [-SPHERE6], np.zeros(3), 1.0,
                        config=QualityConfig(qhull_options="E-1"))
    assert bad.reasons[0] == Reason.OK and bad.epsilon[0] == good.epsilon[0]
    assert bad.volume[0] == good.volume[0] > 0
    # ... and costs only the volume where the compiled full hull could not certify one
    monkeypatch.setattr(wrench_hull, "hull_volume",
                        lambda W, counts: (np.zeros(len(W)), np.full(len(W), wrench_hull.FAIL, np.int8)))
    qh = epsilon_batch([SPHERE6], [-SPHERE6], np.zeros(3), 1.0)
    assert qh.volume[0] == pytest.approx(good.volume[0], rel=1e-8)  # qhull's, to its joggle
    bad = epsilon_batch([SPHERE6], [-SPHERE6], np.zeros(3), 1.0,
                        config=QualityConfig(qhull_options="E-1"))
    assert bad.reasons[0] == Reason.OK and bad.epsilon[0] == good.epsilon[0] and bad.volume[0] == 0.0


def test_padded_batch_matches_single_calls(rng):
    B, N = 12, 9
    pts = rng.normal(size=(B, N, 3))
    pts /= np.linalg.norm(pts, axis=-1, keepdims=True)
    nrm = -pts + 0.3 * rng.normal(size=(B, N, 3))
    counts = rng.integers(0, N + 1, size=B)
    mask = np.arange(N)[None] < counts[:, None]
    pts[~mask] = np.nan  # padding may hold anything
    res = epsilon_batch(pts, nrm, np.zeros(3), 1.0, mask=mask)
    for b in range(B):
        k = counts[b]
        one = epsilon_quality(pts[b, :k], nrm[b, :k], np.zeros(3), 1.0)
        assert one.reason == res.reasons[b]
        assert one.epsilon == pytest.approx(res.epsilon[b], abs=1e-9)
    assert res.counts["ok"] >= 1


def test_precheck_agrees_with_full_hull(rng):
    """The cheap outside certificate never changes epsilon."""
    B, N = 40, 6
    pts = rng.normal(size=(B, N, 3))
    pts /= np.linalg.norm(pts, axis=-1, keepdims=True)
    nrm = -pts + 0.8 * rng.normal(size=(B, N, 3))
    fast = epsilon_batch(pts, nrm, np.zeros(3), 1.0, mu=0.5)
    full = epsilon_batch(pts, nrm, np.zeros(3), 1.0, mu=0.5,
                         config=QualityConfig(precheck_iterations=0))
    np.testing.assert_allclose(fast.epsilon, full.epsilon, atol=1e-9)
    assert fast.counts["origin_outside"] > 0 and fast.counts["ok"] > 0


def test_scale_invariance(rng):
    """Scaling points, com and max radius together leaves every wrench, so ε and volume, alone."""
    p = rng.normal(size=(7, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    n = -p + 0.2 * rng.normal(size=(7, 3))
    com = np.array([0.05, -0.02, 0.01])
    a = epsilon_quality(p + com, n, com, 1.2)
    for s in (1e-3, 0.07, 25.0):
        b = epsilon_quality(s * (p + com), n, s * com, s * 1.2)
        assert a.reason == b.reason == Reason.OK
        assert b.epsilon == pytest.approx(a.epsilon, rel=1e-7)
        assert b.volume == pytest.approx(a.volume, rel=1e-6)


def test_soft20_not_below_point8(rng):
    """soft20 contains the 8 point edges at latitude 0, so its hull contains point8's."""
    for _ in range(5):
        p = rng.normal(size=(5, 3))
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        n = -p + 0.3 * rng.normal(size=(5, 3))
        a = epsilon_quality(p, n, np.zeros(3), 1.0)
        b = epsilon_quality(p, n, np.zeros(3), 1.0, cone="soft20", torsion_limits=0.3)
        assert b.epsilon >= a.epsilon - 1e-9
        if a.reason == Reason.OK:
            assert b.volume > a.volume
    pts = np.array([[0, 0, 1.0], [0, 0, -1.0]])  # antipodal pinch: torsion needed about z
    c8 = epsilon_quality(pts, -pts, np.zeros(3), 1.0)
    c20 = epsilon_quality(pts, -pts, np.zeros(3), 1.0, cone="soft20", torsion_limits=0.5)
    assert c8.epsilon == -1.0 and c20.reason == Reason.OK and c20.epsilon > 0


def test_qhull_options_graspit_merge_variant_agrees():
    """GraspIt! sources use 'Qx C-0.0001' (merging) where docs/reference/grasp-quality.md lists QJ; both agree."""
    for mu in (1.0, 0.4):
        a = epsilon_quality(SPHERE6, -SPHERE6, np.zeros(3), 1.0, mu=mu)
        b = epsilon_quality(SPHERE6, -SPHERE6, np.zeros(3), 1.0, mu=mu,
                            config=QualityConfig(qhull_options="Pp Qx C-0.0001"))
        assert b.epsilon == pytest.approx(a.epsilon, abs=1e-4)


def test_bad_input_errors():
    p = SPHERE6.copy()
    p[2, 1] = np.nan
    with pytest.raises(InputError, match="^points"):
        epsilon_quality(p, -SPHERE6, np.zeros(3), 1.0)
    with pytest.raises(InputError, match="^normals"):
        epsilon_quality(SPHERE6, np.full((6, 3), np.nan), np.zeros(3), 1.0)
    with pytest.raises(InputError, match="^com"):
        epsilon_quality(SPHERE6, -SPHERE6, np.array([0, np.nan, 0]), 1.0)
    with pytest.raises(InputError, match="^max_radius"):
        epsilon_quality(SPHERE6, -SPHERE6, np.zeros(3), float("nan"))
    with pytest.raises(InputError, match="^max_radius"):
        epsilon_quality(SPHERE6, -SPHERE6, np.zeros(3), 0.0)
    with pytest.raises(InputError, match="^mu"):
        epsilon_quality(SPHERE6, -SPHERE6, np.zeros(3), 1.0, mu=-1)
    with pytest.raises(InputError, match="^normals"):
        epsilon_quality(SPHERE6, np.zeros((6, 3)), np.zeros(3), 1.0)
    with pytest.raises(InputError, match="^torsion_limits"):
        epsilon_quality(SPHERE6, -SPHERE6, np.zeros(3), 1.0, cone="soft20")
    with pytest.raises(InputError, match="friction cone"):
        epsilon_quality(SPHERE6, -SPHERE6, np.zeros(3), 1.0, cone="soft8")
    pts = np.zeros((2, 3, 3))
    pts[1, 0, 0] = np.nan
    with pytest.raises(InputError, match="^points"):
        epsilon_batch(pts, np.ones((2, 3, 3)), np.zeros(3), 1.0)


def test_friction_table_and_object_reference():
    assert friction_coefficient() == 1.0
    assert friction_coefficient("rubber", "stone") == 1.5
    assert friction_coefficient("wood", "plastic") == 0.4
    assert friction_coefficient("glass", "frictionless") == 0.0
    with pytest.raises(InputError, match="material"):
        friction_coefficient("rubber", "woood")
    import trimesh

    box = trimesh.creation.box(extents=(2.0, 4.0, 6.0))
    box.apply_translation((1.0, 2.0, 3.0))
    com, r = object_reference(box.vertices, box.faces)
    np.testing.assert_allclose(com, [1, 2, 3], atol=1e-12)
    assert r == pytest.approx(math.sqrt(1 + 4 + 9))
