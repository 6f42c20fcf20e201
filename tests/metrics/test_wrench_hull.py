"""The compiled wrench hull against qhull's exact (unjoggled) hull, and its certified fallbacks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from ddgc_bench.metrics import wrench_hull
from ddgc_bench.metrics.quality import epsilon_batch, primitive_wrenches
from ddgc_bench.metrics.wrench_hull import FAIL, OK, OUTSIDE, hull_epsilon, hull_volume

pytestmark = pytest.mark.skipif(not wrench_hull.AVAILABLE, reason="numba not installed")


def _exact(points: np.ndarray) -> float:
    """Nearest-facet distance of qhull's hull without joggle (Qt: triangulated, Qx: exact merges)."""
    h = ConvexHull(points, qhull_options="Qt Qx")
    return float(-h.equations[:, -1].max())


def _contact_wrenches(rng, n_contacts: int, box: bool = False) -> np.ndarray:
    """``(8 n, 6)`` point8 wrenches of random contacts on a unit sphere (or the faces of a cube:
    many contacts share a normal, so many wrenches are coplanar)."""
    if box:
        axis = rng.integers(0, 3, n_contacts)
        sign = rng.choice([-1.0, 1.0], n_contacts)
        p = rng.uniform(-0.5, 0.5, (n_contacts, 3))
        p[np.arange(n_contacts), axis] = 0.5 * sign
        nrm = np.zeros((n_contacts, 3))
        nrm[np.arange(n_contacts), axis] = -sign
    else:
        p = rng.normal(size=(n_contacts, 3))
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        nrm = -p
    W = primitive_wrenches(p[None], nrm[None], np.zeros((1, 3)), np.ones(1), 0.5, "point8", None)
    return W.reshape(-1, 6)


def test_matches_exact_hull_on_random_contact_sets(rng):
    sets = [_contact_wrenches(rng, int(rng.integers(3, 7)), box=bool(i % 2)) for i in range(80)]
    M = max(len(s) for s in sets)
    W = np.zeros((len(sets), M, 6))
    for i, s in enumerate(sets):
        W[i, :len(s)] = s
    eps, status = hull_epsilon(W, [len(s) for s in sets])
    assert (status == OK).sum() > 20 and (status == OUTSIDE).sum() > 5
    for s, e, st in zip(sets, eps, status):
        exact = _exact(s)
        if st == OK:
            assert e == pytest.approx(exact, abs=1e-9)
        elif st == OUTSIDE:
            assert e == -1.0 and exact <= 1e-9
        else:  # not certified: the caller asks qhull; there must be a reason (coplanar wrenches)
            assert e == -1.0


def test_random_points_in_general_position(rng):
    """Points around the origin (inside) and shifted away (outside), many sizes."""
    for m in (7, 12, 40, 90):
        for shift in (0.0, 0.3, 3.0):
            pts = rng.normal(size=(m, 6)) + shift
            (e,), (st,) = hull_epsilon(pts[None], [m])
            exact = _exact(pts)
            if exact > 1e-9:
                assert st == OK and e == pytest.approx(exact, rel=1e-12, abs=1e-14)
            else:
                assert st == OUTSIDE and e == -1.0


def test_cross_polytope_closed_form():
    """The 12 points ±e_k: every facet is at distance 1/sqrt(6)."""
    pts = np.vstack([np.eye(6), -np.eye(6)]) * 2.0
    (e,), (st,) = hull_epsilon(pts[None], [12])
    assert st == OK and e == pytest.approx(2.0 / np.sqrt(6.0), rel=1e-14)


def test_flat_and_small_sets_are_left_to_the_caller():
    flat = np.random.default_rng(0).normal(size=(20, 6))
    flat[:, 5] = 0.0  # all in a hyperplane through the origin: no 6-D simplex
    few = np.eye(6)  # six wrenches cannot span a 6-D simplex
    W = np.zeros((2, 20, 6))
    W[0], W[1, :6] = flat, few
    eps, status = hull_epsilon(W, [20, 6])
    assert list(status) == [FAIL, FAIL] and list(eps) == [-1.0, -1.0]


def test_batch_rows_are_independent(rng):
    """Scratch reused across a batch: each row's answer equals its answer alone."""
    sets = [_contact_wrenches(rng, 5, box=bool(i % 3 == 0)) for i in range(12)]
    W = np.stack(sets)
    eps, status = hull_epsilon(W, [len(s) for s in sets])
    for i, s in enumerate(sets):
        e1, s1 = hull_epsilon(s[None], [len(s)])
        assert e1[0] == eps[i] and s1[0] == status[i]


def test_epsilon_batch_same_epsilon_with_or_without_volume(rng, monkeypatch):
    """The harness's epsilon-only path and the volume path give identical epsilons and reasons;
    without numba (qhull only) they agree to qhull's joggle."""
    B, N = 40, 6
    p = rng.normal(size=(B, N, 3))
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    m = rng.random((B, N)) < 0.8
    a = epsilon_batch(p, -p, np.zeros(3), 1.0, m, mu=0.5, volume=False)
    b = epsilon_batch(p, -p, np.zeros(3), 1.0, m, mu=0.5)
    assert np.array_equal(a.epsilon, b.epsilon) and list(a.reasons) == list(b.reasons)
    assert np.isnan(a.volume).all() and (b.volume[b.epsilon > 0] > 0).all()
    monkeypatch.setattr(wrench_hull, "AVAILABLE", False)
    c = epsilon_batch(p, -p, np.zeros(3), 1.0, m, mu=0.5)
    assert list(c.reasons) == list(b.reasons)
    np.testing.assert_allclose(c.epsilon, b.epsilon, atol=1e-8)
    np.testing.assert_allclose(c.volume, b.volume, rtol=1e-8)  # qhull's joggle (QJ) ~1e-9


def _exact_volume(points: np.ndarray) -> float:
    """qhull's volume without joggle (Qt: triangulated, Qx: exact merges)."""
    return float(ConvexHull(points, qhull_options="Qt Qx").volume)


def _padded(sets):
    W = np.zeros((len(sets), max(len(s) for s in sets), 6))
    for i, s in enumerate(sets):
        W[i, :len(s)] = s
    return W, [len(s) for s in sets]


def test_volume_matches_exact_hull_on_contact_sets(rng):
    """Sphere contacts and box contacts (many coplanar wrenches: the joggled retry), 3 to 7
    contacts; inside or outside the origin alike."""
    sets = [_contact_wrenches(rng, int(rng.integers(3, 8)), box=bool(i % 2)) for i in range(30)]
    vol, status = hull_volume(*_padded(sets))
    assert (status == OK).mean() > 0.9
    for s, v, st in zip(sets, vol, status):
        if st == OK:
            assert v == pytest.approx(_exact_volume(s), rel=1e-8)
        else:
            assert v == 0.0


def test_volume_in_general_position_and_closed_form(rng):
    for m in (7, 12, 40, 90):
        pts = rng.normal(size=(m, 6)) + rng.normal(size=6)
        (v,), (st,) = hull_volume(pts[None], [m])
        assert st == OK and v == pytest.approx(_exact_volume(pts), rel=1e-12)
    cross = np.vstack([np.eye(6), -np.eye(6)]) * 2.0  # volume 2^6 a^6 / 6!
    (v,), (st,) = hull_volume(cross[None], [12])
    assert st == OK and v == pytest.approx(64 * 2.0 ** 6 / 720, rel=1e-13)
    cube = np.array(np.meshgrid(*[[0.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T  # 64 corners
    (v,), (st,) = hull_volume(cube[None], [64])
    assert st == OK and v == pytest.approx(1.0, rel=1e-8)


def test_volume_of_flat_and_small_sets_is_left_to_qhull(rng):
    flat = rng.normal(size=(20, 6))
    flat[:, 5] = 0.0
    W = np.zeros((2, 20, 6))
    W[0], W[1, :6] = flat, np.eye(6)
    vol, status = hull_volume(W, [20, 6])
    assert list(status) == [FAIL, FAIL] and list(vol) == [0.0, 0.0]


def test_volume_batch_rows_are_independent(rng):
    sets = [_contact_wrenches(rng, 5, box=bool(i % 3 == 0)) for i in range(12)]
    W, counts = _padded(sets)
    vol, status = hull_volume(W, counts)
    for i, s in enumerate(sets):
        v1, s1 = hull_volume(s[None], [len(s)])
        assert v1[0] == vol[i] and s1[0] == status[i]
