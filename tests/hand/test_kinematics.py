"""numpy FK against docs/reference/barrett-bh8-280.md's reference positions and GraspIt!'s own link poses."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.se3 import make_pose, rot_z
from ddgc_bench.hand.kinematics import (
    forward_kinematics,
    forward_kinematics_joints,
    pose_link_points,
    posed_points,
    stack_link_points,
    world_link_poses,
)
from ddgc_bench.hand.model import BARRETT, dofs_to_joints

MM = 1e-3
EG_ORIGIN = [1.13, 0.79, 0.79, 0.79]
# docs/reference/barrett-bh8-280.md §7: link origins in the palm frame (mm); columns c0 link1, c0 link2, c0 link3, c1 link3, c2 link3
SHEET_7 = {
    (0.0, 0.0, 0.0, 0.0): [(25, 50, -3.32), (24.2, 120.0, -3.32), (24.4, 120.0, -3.32), (-25.6, 120.0, -3.32), (0.6, -120.0, -3.05)],
    (math.pi / 2, 0.0, 0.0, 0.0): [(75, 0, -3.32), (145.0, 0.8, -3.32), (145.0, 0.6, -3.32), (-145.0, -0.6, -3.32), (0.6, -120.0, -3.05)],
    tuple(EG_ORIGIN): [(70.2, 21.3, -3.32), (114.4, 43.1, 46.4), (114.5, 42.9, 46.4), (-115.0, 41.8, 46.4), (0.6, -99.3, 46.7)],
}
SHEET_7_LINKS = [1, 2, 3, 6, 8]
# graspit (chain, link-in-chain) -> our link index
GRASPIT_LINK = {(0, 0): 1, (0, 1): 2, (0, 2): 3, (1, 0): 4, (1, 1): 5, (1, 2): 6, (2, 0): 7, (2, 1): 8}
# sheet rounding is 0.01 mm in z and 0.1 mm in x/y: compare to 0.1 mm
TOL_SHEET = 0.1 * MM


@pytest.mark.parametrize("dofs", list(SHEET_7))
def test_sheet_section7_link_origins(dofs):
    T = forward_kinematics(np.array([dofs]))
    got = T[0, SHEET_7_LINKS, :3, 3]
    np.testing.assert_allclose(got, np.array(SHEET_7[dofs]) * MM, atol=TOL_SHEET, rtol=0)


def test_sheet_section3_offset_dropped_and_intended_offset():
    T = forward_kinematics(np.array([[0, 0, 0, 0], EG_ORIGIN], dtype=float))
    np.testing.assert_allclose(T[:, 3, :3, 3], np.array([(24.4, 120.0, -3.32), (114.5, 42.9, 46.4)]) * MM, atol=TOL_SHEET)
    # the recorded real-hand offset reproduces docs/reference/barrett-bh8-280.md's "offset -2.46° applied" column
    real = dataclasses.replace(
        BARRETT, joints=tuple(dataclasses.replace(j, offset=j.intended_offset) for j in BARRETT.joints)
    )
    Tr = forward_kinematics(np.array([[0, 0, 0, 0], EG_ORIGIN], dtype=float), hand=real)
    np.testing.assert_allclose(Tr[:, 3, :3, 3], np.array([(24.4, 119.94, -6.32), (116.4, 43.8, 44.2)]) * MM, atol=TOL_SHEET)


def test_graspit_own_link_poses(graspit_ref):
    ref = json.loads((graspit_ref / "meshes.json").read_text())["hand_link_poses_in_palm_frame"]
    sets = ref["dofsets"]
    dofs = np.array([sets[str(i)] for i in range(len(sets))])
    T = forward_kinematics(dofs)
    assert len(ref["poses"]) == 4 * 8
    for pose in ref["poses"]:
        got = T[pose["dofset"], GRASPIT_LINK[(pose["chain"], pose["link"])]]
        np.testing.assert_allclose(got, np.array(pose["T"]), atol=1e-6, rtol=0, err_msg=pose["graspit_name"])
    np.testing.assert_allclose(T[:, 0], np.broadcast_to(np.eye(4), (4, 4, 4)))


def test_distal_rotates_by_a_third_plus_offset(rng):
    dofs = rng.uniform(BARRETT.dof_lower, BARRETT.dof_upper, (20, 4))
    T = forward_kinematics(dofs)
    for prox, dist, dof in ((2, 3, 1), (5, 6, 2), (7, 8, 3)):
        rel = np.linalg.inv(T[:, prox]) @ T[:, dist]
        angle = np.arctan2(rel[:, 1, 0], rel[:, 0, 0])
        np.testing.assert_allclose(angle, dofs[:, dof] * 0.333333333 + np.deg2rad(42.46), atol=1e-12)
        np.testing.assert_allclose(rel[:, :3, 3], np.broadcast_to([0, 0, 0.0002], (20, 3)), atol=1e-12)
    # spread is shared: both knuckles rotate by the spread DOF about their chain-base z
    for k, base in ((1, 0), (4, 1)):
        rel = np.linalg.inv(BARRETT.chain_bases[base]) @ T[:, k]
        ang = np.arctan2(rel[:, 1, 3], rel[:, 0, 3])
        np.testing.assert_allclose(np.cos(ang - dofs[:, 0] - np.pi / 2), 1.0, atol=1e-12)


def test_batched_matches_single_and_joint_variant(rng):
    dofs = rng.uniform(BARRETT.dof_lower, BARRETT.dof_upper, (64, 4))
    T = forward_kinematics(dofs)
    assert T.shape == (64, 9, 4, 4) and T.dtype == np.float64
    for b in (0, 17, 63):
        np.testing.assert_array_equal(forward_kinematics(dofs[b : b + 1])[0], T[b])
    np.testing.assert_allclose(forward_kinematics_joints(dofs_to_joints(dofs)), T, atol=0)
    R = T[..., :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)


def test_joints_driven_individually():
    q = dofs_to_joints(np.array([[0.2, 1.0, 1.0, 1.0]]))
    q2 = q.copy()
    q2[0, 2] += 0.3  # c0 distal breaks away
    T, T2 = forward_kinematics_joints(q), forward_kinematics_joints(q2)
    np.testing.assert_array_equal(T[0, :3], T2[0, :3])
    np.testing.assert_array_equal(T[0, 4:], T2[0, 4:])
    assert not np.allclose(T[0, 3], T2[0, 3])
    with pytest.raises(InputError, match=r"joints\[0, 1\] \(c0_proximal\)"):
        forward_kinematics_joints([[0, -1, 0, 0, 0, 0, 0, 0]])


def test_world_poses_and_posed_points(rng):
    B = 5
    dofs = rng.uniform(BARRETT.dof_lower, BARRETT.dof_upper, (B, 4))
    W = make_pose(rot_z(rng.uniform(-3, 3, B)), rng.normal(size=(B, 3)))
    Tw = world_link_poses(W, dofs)
    np.testing.assert_allclose(Tw, W[:, None] @ forward_kinematics(dofs), atol=1e-15)
    np.testing.assert_allclose(world_link_poses(W[0], dofs)[1], W[0] @ forward_kinematics(dofs)[1], atol=1e-15)
    pts = [rng.normal(size=(n, 3)) * 0.01 for n in (3, 0, 2, 1, 4, 1, 1, 2, 5)]
    P, idx = posed_points(W, dofs, pts)
    assert P.shape == (B, 19, 3)
    stacked, idx2 = stack_link_points(pts)
    np.testing.assert_array_equal(idx, idx2)
    assert idx.tolist() == [0, 0, 0, 2, 2, 3, 4, 4, 4, 4, 5, 6, 7, 7, 8, 8, 8, 8, 8]
    manual = np.einsum("bpij,pj->bpi", Tw[:, idx][..., :3, :3], stacked) + Tw[:, idx][..., :3, 3]
    np.testing.assert_allclose(P, manual, atol=1e-15)
    np.testing.assert_allclose(pose_link_points(Tw, pts), P)
    with pytest.raises(InputError, match="link_points: expected 9 arrays"):
        pose_link_points(Tw, pts[:3])
    bad = W.copy()
    bad[2, 0, 0] = np.nan
    with pytest.raises(InputError, match="world_T_hand: pose 2 contains NaN"):
        world_link_poses(bad, dofs)
    with pytest.raises(InputError, match="world_T_hand: batch 4 does not match"):
        world_link_poses(W[:4], dofs)
    with pytest.raises(InputError, match=r"dofs\[0, 1\]"):
        posed_points(W[:1], [[0, np.nan, 0, 0]], pts)
