"""Transfer into a scene: poses compose, collisions with the table / other objects label grasps."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.se3 import axis_angle_to_matrix, make_pose
from ddgc_bench.grasps.grasp_set import GraspSet
from ddgc_bench.grasps.transfer import transfer_grasps
from ddgc_bench.metrics.scene import scene_of


def _canonical():
    """Three grasps above an object at the origin, palm facing down (approach -z)."""
    R = np.diag([1.0, -1.0, -1.0])
    poses = np.stack([make_pose(R, [0, 0, 0.15]), make_pose(R, [0, 0, 0.15]), make_pose(R, [0, 0, 0.4])])
    return GraspSet.create(poses, np.zeros((3, 4)), epsilon=np.array([0.1, 0.2, -1.0]))


def test_poses_compose_and_epsilon_kept():
    g = _canonical()
    T = make_pose(axis_angle_to_matrix([[0.1, 0.2, 0.3]])[0], [0.5, -0.2, 0.1])
    w = transfer_grasps(g, T)
    np.testing.assert_allclose(w.poses, T[None] @ g.poses)
    np.testing.assert_allclose(w.approach, g.approach @ T[:3, :3].T)
    np.testing.assert_array_equal(w.epsilon, g.epsilon)
    assert w.frame == "world" and w.collision_free.all()


def test_collision_labels():
    g = _canonical()
    T = make_pose(None, [0.3, 0.0, 0.0])  # object placed at x = 0.3 m; table at z = 0
    other = trimesh.creation.box((0.05, 0.05, 0.05))
    # a second object right where grasp 0/1 put the palm (0.3, 0, 0.15); grasp 2 is clear above
    scene = scene_of({"blocker": (other, make_pose(None, [0.3, 0.0, 0.17]))}, table_height=-1.0)
    w = transfer_grasps(g, T, scene)
    assert w.collision_free.tolist() == [False, False, True]
    assert w.extra["object_collision"][:, 0].tolist() == [True, True, False]
    assert not w.extra["table_collision"].any()
    # table high enough to cut the lower hands
    w2 = transfer_grasps(g, T, scene_of({}, table_height=0.2))
    assert w2.collision_free.tolist() == [False, False, True]
    assert w2.extra["table_collision"].tolist() == [True, True, False]


def test_bad_poses_rejected():
    g = _canonical()
    with pytest.raises(InputError, match="world_T_object"):
        transfer_grasps(g, np.full((4, 4), np.nan))
    sheared = np.eye(4)
    sheared[0, 1] = 0.2
    with pytest.raises(InputError, match="world_T_object"):
        transfer_grasps(g, sheared)
    with pytest.raises(InputError, match="world_T_object"):
        scene_of({"x": (trimesh.creation.box(), sheared)})
    w = transfer_grasps(g, np.eye(4))
    with pytest.raises(InputError, match="frame"):
        transfer_grasps(w, np.eye(4))
