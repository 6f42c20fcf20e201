"""The hand as data: counts, order, limits, coupling, validation errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddgc_bench.errors import InputError
from ddgc_bench.hand import model
from ddgc_bench.hand.model import BARRETT, check_dofs, check_joints, clamp_dofs, dofs_to_joints, load_hand

DEG = math.pi / 180


def test_structure_and_order():
    hand = load_hand()
    assert hand is BARRETT
    assert (len(hand.dofs), len(hand.joints), len(hand.chains), len(hand.links)) == (4, 8, 3, 9)
    assert [d.name for d in hand.dofs] == ["spread", "f1", "f2", "f3"]
    assert hand.joint_names == [
        "c0_spread", "c0_proximal", "c0_distal", "c1_spread", "c1_proximal", "c1_distal",
        "c2_proximal", "c2_distal",
    ]
    assert hand.link_names == [
        "palm", "c0_knuckle", "c0_proximal", "c0_distal", "c1_knuckle", "c1_proximal", "c1_distal",
        "c2_proximal", "c2_distal",
    ]
    assert [link.mesh for link in hand.links] == [
        "palm", "knuckle", "proximal", "distal", "knuckle", "proximal", "distal", "proximal", "distal",
    ]
    assert [link.joint for link in hand.links] == [-1, 0, 1, 2, 3, 4, 5, 6, 7]
    assert hand.joint_dof.tolist() == [0, 1, 1, 0, 2, 2, 3, 3]
    assert hand.joint_parent.tolist() == [-1, 0, 1, -1, 3, 4, -1, 6]
    np.testing.assert_array_equal(hand.approach, [0, 0, 1])
    assert [link.mass for link in hand.links] == [1.0, 0.2, 0.1, 0.1, 0.2, 0.1, 0.1, 0.1, 0.1]


def test_limits_and_dh_values():
    hand = BARRETT
    np.testing.assert_allclose(hand.dof_lower, 0.0)
    np.testing.assert_allclose(hand.dof_upper, [math.pi, 140 * DEG, 140 * DEG, 140 * DEG])
    assert abs(hand.dof_upper[1] - 2.4435) < 1e-4
    np.testing.assert_allclose(hand.joint_upper, [math.pi, 140 * DEG, 140 * DEG, math.pi, 140 * DEG, 140 * DEG, 140 * DEG, 144 * DEG])
    np.testing.assert_allclose(hand.joint_upper[[0, 3]], math.pi)
    # DH (offset, d, a, alpha), metres / rad; proximal offset dropped as GraspIt! does
    np.testing.assert_allclose(hand.dh[0], [90 * DEG, 0, 0.05, -90 * DEG])
    np.testing.assert_allclose(hand.dh[3], [90 * DEG, 0, 0.05, 90 * DEG])
    np.testing.assert_allclose(hand.dh[[1, 4]], [[0, -0.0008, 0.07, 0]] * 2)
    np.testing.assert_allclose(hand.dh[6], [0, 0, 0.07, 0])
    np.testing.assert_allclose(hand.dh[[2, 5, 7]], [[42.46 * DEG, 0.0002, 0, 0]] * 3)
    for j in (1, 4, 6):
        assert hand.joints[j].offset == 0.0
        assert hand.joints[j].intended_offset == pytest.approx(-2.46 * DEG)
    assert model.REAL_HAND_PROXIMAL_OFFSET == pytest.approx(-2.46 * DEG)
    np.testing.assert_allclose(hand.chain_bases[1], [[1, 0, 0, -0.025], [0, 1, 0, 0], [0, 0, 1, -0.00332], [0, 0, 0, 1]])


def test_coupling():
    dofs = np.array([[0.3, 0.9, 1.2, 2.4], [0.0, 0.0, 0.0, 0.0]])
    q = dofs_to_joints(dofs)
    assert q.shape == (2, 8)
    np.testing.assert_allclose(q[0], [0.3, 0.9, 0.3, 0.3, 1.2, 0.4, 2.4, 0.8], rtol=1e-8)
    np.testing.assert_array_equal(q[1], 0.0)


def test_check_dofs_errors_name_the_argument():
    ok = check_dofs([[0.1, 0.2, 0.3, 2.4434609]])
    assert ok.dtype == np.float64 and ok.shape == (1, 4)
    with pytest.raises(InputError, match=r"dofs\[0, 2\] \(f2\) is nan"):
        check_dofs([[0.1, 0.2, np.nan, 0.3]])
    with pytest.raises(InputError, match=r"grasp_dofs\[1, 0\] \(spread\) = -0.1 rad is outside"):
        check_dofs([[0, 0, 0, 0], [-0.1, 0, 0, 0]], name="grasp_dofs")
    with pytest.raises(InputError, match=r"\(f3\) = 2.5 rad is outside \[0, 2.44346\]"):
        dofs_to_joints([[0, 0, 0, 2.5]])
    with pytest.raises(InputError, match=r"dofs: expected shape \(B, 4\), got \(4,\)"):
        check_dofs([0, 0, 0, 0])
    with pytest.raises(InputError, match="dofs: expected a numeric array"):
        check_dofs([["a", 0, 0, 0]])
    with pytest.raises(InputError, match=r"joints\[0, 7\] \(c2_distal\)"):
        check_joints([[0, 0, 0, 0, 0, 0, 0, 2.6]])
    check_joints([[0, 0, 0, 0, 0, 0, 0, 2.5]])  # thumb distal allows 144°


def test_clamp_dofs():
    c = clamp_dofs([[-1.0, 3.0, 1.0, -0.5], [4.0, 0.5, 2.0, 9.0]])
    np.testing.assert_allclose(c, [[0, 140 * DEG, 1.0, 0], [math.pi, 0.5, 2.0, 140 * DEG]])
    check_dofs(c)
