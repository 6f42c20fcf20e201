"""SE(3) helpers against scipy / pybullet references and algebraic identities."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from scipy.spatial.transform import Rotation

from ddgc_bench.errors import InputError
from ddgc_bench.geometry import se3


def _random_poses(rng, n):
    R = Rotation.random(n, random_state=int(rng.integers(1 << 31))).as_matrix()
    return se3.make_pose(R, rng.normal(size=(n, 3)))


@pytest.mark.parametrize("fn,axis", [(se3.rot_x, 0), (se3.rot_y, 1), (se3.rot_z, 2)])
def test_axis_rotations_match_scipy(fn, axis, rng):
    a = rng.uniform(-np.pi, np.pi, 50)
    rv = np.zeros((50, 3))
    rv[:, axis] = a
    R = fn(a)
    assert R.shape == (50, 3, 3)
    np.testing.assert_allclose(R, Rotation.from_rotvec(rv).as_matrix(), atol=1e-12)
    assert fn(0.3).shape == (1, 3, 3)


def test_make_pose_shapes_and_invert(rng):
    T = _random_poses(rng, 20)
    assert T.shape == (20, 4, 4)
    np.testing.assert_allclose(T @ se3.invert_pose(T), np.broadcast_to(np.eye(4), T.shape), atol=1e-12)
    np.testing.assert_allclose(se3.invert_pose(T), np.linalg.inv(T), atol=1e-12)
    assert se3.make_pose().shape == (4, 4)
    assert se3.make_pose(np.eye(3), np.zeros((5, 3))).shape == (5, 4, 4)
    np.testing.assert_allclose(se3.invert_pose(T[0]), np.linalg.inv(T[0]), atol=1e-12)


def test_transform_points_all_shape_combinations(rng):
    T = _random_poses(rng, 4)
    pts = rng.normal(size=(4, 7, 3))
    ref = np.einsum("nij,nmj->nmi", T, np.concatenate([pts, np.ones((4, 7, 1))], -1))[..., :3]
    np.testing.assert_allclose(se3.transform_points(T, pts), ref, atol=1e-12)
    out = se3.transform_points(T, pts[0])
    assert out.shape == (4, 7, 3)
    np.testing.assert_allclose(out[2], se3.transform_points(T[2], pts[0]), atol=1e-12)
    assert se3.transform_points(T[1], pts).shape == (4, 7, 3)
    assert se3.transform_points(T[1], pts[0]).shape == (7, 3)
    v = se3.transform_vectors(T, pts)
    np.testing.assert_allclose(v, np.einsum("nij,nmj->nmi", T[:, :3, :3], pts), atol=1e-12)


def test_axis_angle_roundtrip_including_edge_angles(rng):
    rv = Rotation.random(200, random_state=1).as_rotvec()
    rv = np.concatenate([rv, [[0, 0, 0], [1e-10, 0, 0], [np.pi, 0, 0], [0, 0, np.pi - 1e-9]]])
    R = se3.axis_angle_to_matrix(rv)
    np.testing.assert_allclose(R, Rotation.from_rotvec(rv).as_matrix(), atol=1e-10)
    back = se3.matrix_to_axis_angle(R)
    np.testing.assert_allclose(se3.axis_angle_to_matrix(back), R, atol=1e-9)
    assert np.all(np.linalg.norm(back, axis=1) <= np.pi + 1e-12)


def test_quaternions_match_pybullet_xyzw_order(rng):
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R = se3.quat_xyzw_to_matrix(q)
    for qi, Ri in zip(q[:10], R[:10]):
        np.testing.assert_allclose(Ri, np.array(p.getMatrixFromQuaternion(qi.tolist())).reshape(3, 3), atol=1e-7)
    q2 = se3.matrix_to_quat_xyzw(R)
    assert np.all(q2[:, 3] >= 0)
    np.testing.assert_allclose(np.abs(np.sum(q2 * q, axis=1)), 1.0, atol=1e-12)  # same up to sign
    np.testing.assert_allclose(se3.quat_xyzw_to_matrix(q2), R, atol=1e-12)
    # near-180° rotations take the other branches of the conversion
    Rs = se3.rot_x([np.pi]) @ se3.rot_y([1e-3])
    np.testing.assert_allclose(se3.quat_xyzw_to_matrix(se3.matrix_to_quat_xyzw(Rs)), Rs, atol=1e-12)


def test_is_rigid_and_check_rigid(rng):
    T = _random_poses(rng, 3)
    assert se3.is_rigid(T).all()
    assert se3.check_rigid(T[0], "world_T_hand").shape == (4, 4)
    bad = T.copy()
    bad[1, :3, :3] *= 1.01
    assert se3.is_rigid(bad).tolist() == [True, False, True]
    with pytest.raises(InputError, match="world_T_hand: pose 1 is not rigid"):
        se3.check_rigid(bad, "world_T_hand")
    refl = T.copy()
    refl[0, :3, 0] *= -1
    with pytest.raises(InputError, match="object_T_hand"):
        se3.check_rigid(refl, "object_T_hand")
    nan = T.copy()
    nan[2, 0, 3] = np.nan
    assert not se3.is_rigid(nan)[2]
    with pytest.raises(InputError, match="pose 2 contains NaN"):
        se3.check_rigid(nan, "poses")
    with pytest.raises(InputError, match=r"poses: expected poses of shape"):
        se3.check_rigid(np.eye(3), "poses")
    with pytest.raises(InputError, match="poses"):
        se3.check_rigid("abc", "poses")
