"""The paper code's metric: the min-norm point of a hull (known answers and a QP), the touching
rule on a tiny synthetic hand, and the finger sweep's 4 mm stop."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.optimize import minimize

from ddgc_bench.config import DEFAULT_PAPER_CODE, PaperCodeConfig
from ddgc_bench.metrics.paper_code import (min_norm_hull, paper_code_hand, paper_code_quality,
                                           paper_code_scores, part_touches, sweep_flexions, target_samples)


def _hull(*sets):
    """Pad the point sets ``(P_i, d)`` into ``(B, P, d)`` with a validity mask."""
    P, d = max(len(s) for s in sets), len(sets[0][0])
    X, ok = np.zeros((len(sets), P, d)), np.zeros((len(sets), P), bool)
    for i, s in enumerate(sets):
        X[i, :len(s)], ok[i, :len(s)] = s, True
    return X, ok


def test_min_norm_hull_known_answers():
    a = np.radians([0.0, 120.0, 240.0])
    X, ok = _hull([[1, 0, 0], [-1, 0, 0]],                                # opposing: origin inside
                  np.c_[np.cos(a), np.sin(a), np.zeros(3)],               # 120° in a plane: inside
                  [[0, 0, 1]],                                            # one normal: itself
                  [[1, 0, 0], [0, 1, 0]],                                 # orthogonal: the midpoint
                  [[1, 0, 0], [0, 1, 0], [0, 0, 1]],                      # octant: the centroid
                  [[2, 0, 0], [2, 1, 0], [2, -1, 0]])                     # a far edge: its foot
    got = min_norm_hull(X, ok)
    np.testing.assert_allclose(got, [0.0, 0.0, 1.0, np.sqrt(0.5), 1 / np.sqrt(3), 2.0], atol=1e-12)
    # the paper's 6-row grasp matrix with zero torque rows gives the same
    X6 = np.concatenate([X, np.zeros_like(X)], axis=-1)
    np.testing.assert_allclose(min_norm_hull(X6, ok), got, atol=1e-12)
    assert np.isnan(min_norm_hull(np.zeros((1, 2, 3)), np.zeros((1, 2), bool))[0])


def test_min_norm_hull_matches_a_qp_on_random_normal_sets():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(40, 7, 3)) + np.array([0.0, 0.0, 1.2])  # biased: many sets miss the origin
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    ok = rng.random((40, 7)) < 0.8
    ok[:, :3] = True
    got = min_norm_hull(n, ok)
    for b in range(len(n)):
        Y = n[b, ok[b]]
        res = minimize(lambda l: float(np.sum((l @ Y) ** 2)), np.full(len(Y), 1 / len(Y)),
                       jac=lambda l: 2 * Y @ (l @ Y), method="SLSQP", bounds=[(0, 1)] * len(Y),
                       constraints=[{"type": "eq", "fun": lambda l: l.sum() - 1}],
                       options={"ftol": 1e-14, "maxiter": 500})
        qp = float(np.linalg.norm(res.x @ Y))
        assert got[b] <= qp + 1e-7  # never worse than the QP ...
        assert got[b] == pytest.approx(qp, abs=1e-5)  # ... and the same optimum
    assert (got == 0).any() and (got > 0.1).any()  # both kinds of set occurred


def _two_part_hand():
    """Two parts of two points each, posed in a batch of 2: ``points (2, 2, 2, 3)``, normals."""
    pts = np.array([[[0.0, 0.0, 0.005], [0.0, 0.0, 0.030]],      # part 0: one point 5 mm up
                    [[0.050, 0.0, 0.0], [0.060, 0.0, 0.0]]])      # part 1: 50 mm away
    nrm = np.array([[[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]],
                    [[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]])
    shift = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.006]])         # grasp 1: 6 mm higher
    return pts[None] + shift[:, None, None], np.broadcast_to(nrm, (2, 2, 2, 3))


def test_touching_rule_on_a_tiny_hand():
    samples = np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 0.0]])
    points, normals = _two_part_hand()
    touching, n = part_touches(points, normals, samples, touch_distance=0.009)
    # grasp 0: part 0's nearest point is 5 mm away -> touches, with that point's normal;
    # grasp 1: 11 mm -> does not; part 1 is 50 mm away in both
    np.testing.assert_array_equal(touching, [[True, False], [False, False]])
    np.testing.assert_allclose(n[0, 0], [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(n[0, 1], 0.0)
    # a padding row (not valid) never touches, however near
    valid = np.array([[False, True], [True, True]])
    touching, _ = part_touches(points, normals, samples, valid, 0.009)
    assert not touching[0, 0]


def test_fewer_parts_than_the_minimum_give_zero_and_enough_give_the_hull():
    samples = np.zeros((1, 3))
    # three parts of one point each, all 2 mm from the sample, normals +x, +y, -x
    pts = np.array([[[0.002, 0, 0]], [[0, 0.002, 0]], [[-0.002, 0, 0]]])[None]
    nrm = np.array([[[1.0, 0, 0]], [[0, 1.0, 0]], [[-1.0, 0, 0]]])[None]
    value, parts = paper_code_quality(pts, nrm, samples)
    assert parts[0] == 3 and value[0] == pytest.approx(0.0, abs=1e-12)  # +x and -x: origin on the hull
    value, parts = paper_code_quality(pts, nrm, samples, config=PaperCodeConfig(min_parts=4))
    assert parts[0] == 3 and value[0] == 0.0
    nrm2 = np.array([[[1.0, 0, 0]], [[0, 1.0, 0]], [[0, 0, 1.0]]])[None]
    value, _ = paper_code_quality(pts, nrm2, samples)
    assert value[0] == pytest.approx(1 / np.sqrt(3))


def test_candidate_points_are_on_the_grasping_side_of_seven_parts():
    ph = paper_code_hand()
    assert ph.links.tolist() == [0, 2, 5, 7, 3, 6, 8]  # palm, proximal x3, distal x3; no knuckle
    assert ph.valid.sum(axis=1).tolist() == list(np.repeat(DEFAULT_PAPER_CODE.candidates, [1, 3, 3]))
    np.testing.assert_allclose(np.linalg.norm(ph.normals[ph.valid], axis=1), 1.0)
    assert (ph.normals[0][ph.valid[0]][:, 2] > 0.9).all()          # palm face: +z
    assert (ph.normals[1:][ph.valid[1:]][:, 1] > 0.7).all()        # finger pads: link +y


def test_sweep_stops_each_finger_at_the_first_step_within_4mm():
    box = trimesh.creation.box((0.06, 0.06, 0.06))
    samples = target_samples(box)
    assert samples.shape == (800, 3)
    np.testing.assert_array_equal(samples, target_samples(box))  # seeded
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # approach (palm +z) pointing down at the box
    W = np.repeat(T[None], 3, axis=0)
    W[:, 2, 3] = [0.045, 0.06, 0.40]        # 15 mm and 30 mm above the top, and far away
    spread = np.array([0.0, 1.0, 0.5])
    joints = sweep_flexions(W, spread, samples)
    from ddgc_bench.hand.kinematics import forward_kinematics_joints

    ph = paper_code_hand()
    cfg = DEFAULT_PAPER_CODE
    step = (140.0 / (cfg.sweep_steps - 1)) * np.pi / 180.0
    np.testing.assert_array_equal(joints[:, [2, 5, 7]], 0.0)        # distal joints stay open
    np.testing.assert_array_equal(joints[2, [1, 4, 6]], 0.0)        # nothing in reach: open

    def nearest(j, b):
        links = W[b] @ forward_kinematics_joints(j[None])[0]
        d = []
        for rows in ph.fingers:
            p = np.concatenate([(links[ph.links[q], :3, :3] @ ph.vertices[q][ph.valid[q]].T).T
                                + links[ph.links[q], :3, 3] for q in rows])
            d.append(np.linalg.norm(p[:, None] - samples[None], axis=-1).min())
        return np.array(d)

    for b in range(2):
        flex = joints[b, [1, 4, 6]]
        assert (flex > 0).all()
        assert (nearest(joints[b], b) < cfg.refine_distance).all()  # stopped within 4 mm ...
        before = joints[b].copy()
        before[[1, 4, 6]] = flex - step
        assert (nearest(before, b) >= cfg.refine_distance).all()    # ... at the first such step


def test_scores_of_a_grasp_around_a_box_and_of_a_hand_far_away():
    box = trimesh.creation.box((0.06, 0.06, 0.06))
    samples = target_samples(box)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    W = np.repeat(T[None], 2, axis=0)
    W[:, 2, 3] = [0.035, 0.40]
    r = paper_code_scores(W, np.array([0.0, 0.0]), samples)
    assert r.n_parts[0] >= 3 and r.n_parts[1] == 0
    assert r.value[1] == 0.0 and 0.0 <= r.value[0] <= 1.0
    assert r.joints.shape == (2, 8)
