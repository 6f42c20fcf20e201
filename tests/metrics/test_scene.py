"""Scene scoring geometry (ddgc_bench.metrics.scene): target frame, obstacles, static links."""

import numpy as np
import trimesh

from ddgc_bench.geometry.se3 import make_pose
from ddgc_bench.hand.model import BARRETT, dofs_to_joints
from ddgc_bench.metrics.scene import (collision_free, label_collisions, object_geometry, scene_of,
                                      static_collisions, static_links, target_frame)


def test_static_links_are_the_palm_and_the_knuckles():
    assert [BARRETT.links[i].name for i in static_links()] == ["palm", "c0_knuckle", "c1_knuckle"]


def test_static_collision_implies_final_hand_collision_whatever_the_flexions():
    rng = np.random.default_rng(0)
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    R = np.diag([1.0, -1.0, -1.0])  # palm facing down
    W = np.stack([make_pose(R, [0, 0, z]) for z in np.linspace(0.0, 0.2, 24)])
    spread = rng.uniform(0, np.pi, len(W))
    scene = scene_of({"b": (box, make_pose(None, [0, 0, 0.03]))}, table_height=-1.0)
    obj, table = static_collisions(W, spread, scene)
    hit = obj.any(axis=1) | table
    assert hit.any() and (~hit).any()
    for flex in (0.0, 0.7, 2.4):
        dofs = np.column_stack([spread, np.full((len(W), 3), flex)])
        f_obj, f_table = label_collisions(W, dofs_to_joints(dofs), scene)
        assert (f_obj.any(axis=1) | f_table)[hit].all()
        assert not collision_free(f_obj, f_table, np.zeros(len(W), bool))[hit].any()


def test_target_frame_poses_obstacles_in_the_target_frame():
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    geo = [object_geometry(box), object_geometry(box)]
    wTo = np.stack([make_pose(None, [0.1, 0, 0.02]), make_pose(None, [0.3, 0, 0.02])])
    oTw, target, obstacles = target_frame(wTo, 0, 0.0, geo)
    np.testing.assert_allclose(oTw @ wTo[0], np.eye(4), atol=1e-12)
    assert target is geo[0] and len(obstacles) == 2
    # the other box's centre is 0.2 m along x in the target frame; the table is 2 cm below
    d = [float(f.signed_distance(np.array([[0.2, 0.0, 0.0]]))[0]) for f in obstacles]
    assert d[0] < 0 and abs(d[1] - 0.02) < 1e-9


def test_object_field_and_hand_points_are_cached_per_content():
    from ddgc_bench.hand.model import BARRETT
    from ddgc_bench.metrics.scene import object_field
    from ddgc_bench.sim.hand_points import hand_points

    mesh = trimesh.creation.box((0.03, 0.04, 0.05))
    assert object_field(mesh) is object_field(mesh.copy())  # keyed by the arrays, not the object
    assert object_field(mesh) is not object_field(trimesh.creation.box((0.03, 0.04, 0.051)))
    from ddgc_bench.config import DEFAULT_TOLERANCES

    assert hand_points() is hand_points(DEFAULT_TOLERANCES.hand_point_spacing, BARRETT)
