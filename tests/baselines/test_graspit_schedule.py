"""Eigengrasps, state transforms and the annealing schedule against docs/reference/graspit-planner.md's numbers."""

import math

import numpy as np
import pytest
from scipy import stats

from ddgc_baselines.graspit.eigengrasps import amplitudes_to_dofs, dofs_to_amplitudes
from ddgc_baselines.graspit.schedule import (ANNEAL_DEFAULT, accept, accept_probability, evaluations,
                                        ingber_cdf, ingber_y, neighbours, prob_abs_y_above)
from ddgc_baselines.graspit.state import (AXIS_ANGLE, state_distance, state_to_dofs, state_to_transform,
                                     transform_to_state)


def test_eigengrasp_map_and_clamping():
    d = amplitudes_to_dofs(np.array([[0.0, 0.0], [-4.0, -4.0], [4.0, 4.0], [1.0, math.sqrt(3)]]))
    np.testing.assert_allclose(d[0], [1.13, 0.79, 0.79, 0.79])
    np.testing.assert_allclose(d[1], 0.0)  # reset state: fully open
    np.testing.assert_allclose(d[2], [math.pi, 2.4435, 2.4435, 2.4435], atol=1e-4)  # clamped
    np.testing.assert_allclose(d[3], [2.13, 1.79, 1.79, 1.79])
    # saturation thresholds of docs/reference/graspit-planner.md: spread at a0 = -1.13 / 2.01, flexion at a1 = -1.368 / 2.864
    assert amplitudes_to_dofs([[-1.13, -1.3683]])[0] == pytest.approx([0, 0, 0, 0], abs=1e-3)
    assert amplitudes_to_dofs([[2.0116, 2.8640]])[0] == pytest.approx([math.pi, 2.4435, 2.4435, 2.4435], abs=1e-3)
    a = np.array([[0.3, -0.7], [1.5, 2.0]])
    np.testing.assert_allclose(dofs_to_amplitudes(amplitudes_to_dofs(a)), a, atol=1e-12)


def test_state_pose_round_trip(rng):
    sp = AXIS_ANGLE
    x = sp.lower + rng.random((200, 8)) * (sp.upper - sp.lower)
    T = state_to_transform(x)
    assert np.allclose(T[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2), np.eye(3), atol=1e-12)
    y = transform_to_state(T, x[:, 6:])
    np.testing.assert_allclose(state_to_transform(y), T, atol=1e-9)
    # reset state: 0.35 m above the object, rotated pi/2 about z, hand open
    r = state_to_transform(sp.reset_state)
    np.testing.assert_allclose(r[:3, 3], [0, 0, 0.35])
    np.testing.assert_allclose(r[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(state_to_dofs(sp.reset_state), 0.0)
    assert sp.jump[:3] == pytest.approx([0.15] * 3) and sp.circular.tolist() == [0, 0, 0, 0, 1, 0, 0, 0]


# docs/reference/graspit-planner.md §6: step, T, P(|y| > 0.1), P(|y| > 0.5), accept(dE = +1), accept(dE = +5)
TABLE = [(30000, 9.36e-6, 0.20, 0.060, 0.90, 0.59), (40000, 3.69e-6, 0.18, 0.055, 0.76, 0.26),
         (50000, 1.76e-6, 0.17, 0.052, 0.57, 0.06), (60000, 9.40e-7, 0.17, 0.050, 0.35, 0.005),
         (69999, 5.49e-7, 0.16, 0.048, 0.16, None)]


@pytest.mark.parametrize("k,T,p01,p05,a1,a5", TABLE)
def test_derived_temperature_table(k, T, p01, p05, a1, a5):
    Ty, Th = ANNEAL_DEFAULT.neighbour_temperature(k), ANNEAL_DEFAULT.accept_temperature(k)
    assert float(Ty) == float(Th)
    # printed to 3 digits; docs/reference/graspit-planner.md's 1.76e-6 at k = 50000 is 1.7545e-6 (rounded up): 0.3 %
    assert float(Ty) == pytest.approx(T, rel=3.5e-3)
    assert float(Ty) / ANNEAL_DEFAULT.err_adj == pytest.approx(T * 1e6, rel=3.5e-3)
    assert round(float(prob_abs_y_above(0.1, Ty)), 2) == p01
    assert round(float(prob_abs_y_above(0.5, Ty)), 3) == p05
    assert round(float(accept_probability(0.0, 1.0, Th, ANNEAL_DEFAULT.err_adj)), 2) == a1
    p5 = float(accept_probability(0.0, 5.0, Th, ANNEAL_DEFAULT.err_adj))
    if a5 is None:
        assert p5 < 1e-3
    else:
        assert f"{p5:.1g}" == f"{a5:.1g}" if a5 < 0.01 else round(p5, 2) == a5
    if k == 30000:  # "median |y| ≈ √T: about 0.003 at the start, 0.0007 at the end"
        assert math.sqrt(float(Ty)) == pytest.approx(0.003, abs=1e-4)
    if k == 69999:
        assert math.sqrt(float(Ty)) == pytest.approx(0.0007, abs=1e-4)


def test_neighbour_distribution_matches_ingber_cdf():
    T = float(ANNEAL_DEFAULT.neighbour_temperature(30000))
    y = ingber_y(np.random.default_rng(7).random(200_000), T)
    assert np.abs(y).max() <= 1.0
    assert stats.kstest(y, lambda v: ingber_cdf(v, T)).pvalue > 0.01
    assert abs(np.mean(y > 0) - 0.5) < 0.005  # symmetric
    assert np.median(np.abs(y)) == pytest.approx(math.sqrt(T), rel=0.05)
    # a neighbour of a state: within bounds, phi wraps, others only redraw
    sp = AXIS_ANGLE
    x = np.tile(np.array([0.24, 0.0, 0.34, 0.01, 3.1, 3.1, 3.9, -3.9]), (5000, 1))
    nb = neighbours(x, np.full(5000, 0.5), np.random.default_rng(1))
    assert ((nb >= sp.lower) & (nb <= sp.upper)).all()
    assert (nb[:, 4] < 0).any()  # phi wrapped past +pi


def test_acceptance_and_step_counting():
    Th = ANNEAL_DEFAULT.accept_temperature(30000)
    assert accept_probability(5.0, 4.0, Th, 1e-6) == 1.0
    u = np.random.default_rng(3).random(100_000)
    rate = accept(np.zeros_like(u), np.ones_like(u), Th, 1e-6, u).mean()
    assert rate == pytest.approx(float(np.exp(-1e-6 / Th)), abs=0.01)
    assert evaluations(70000) == 40000 and evaluations(75000) == 45000 and evaluations(20000) == 0


def test_state_distance_rule():
    R = np.eye(3)
    Rz = state_to_transform(np.array([0, 0, 0, 0, 0, math.pi, 0, 0]))[:3, :3]
    assert state_distance(np.zeros(3), R, np.array([0.02, 0, 0]), R, 0.1) == pytest.approx(0.2)
    assert state_distance(np.zeros(3), R, np.zeros(3), Rz, 0.1) == pytest.approx(0.5)
