"""Autograsp: stops at contact without penetrating, breakaway, table, batching, bad input."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.config import DEFAULT_TOLERANCES
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.fields import MeshDistanceField, PlaneField, RefinedGridField
from ddgc_bench.geometry.sdf import compute_sdf_grid
from ddgc_bench.hand.kinematics import forward_kinematics_joints, pose_link_points
from ddgc_bench.sim.autograsp import DISTAL_LINKS, PROXIMAL_LINKS, autograsp
from ddgc_bench.sim.hand_points import hand_points
from tests.sim._poses import palm_down as _down

THR = DEFAULT_TOLERANCES.contact_distance


def _field(mesh, res=40):
    return RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=res), mesh)


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box((0.06, 0.06, 0.06))


@pytest.fixture(scope="module")
def box_field(box):
    return _field(box)


def _max_penetration(result, W, mesh):
    """Largest depth (m) of any hand lattice point inside ``mesh``, exact distances."""
    pts = hand_points().link_points()
    world = pose_link_points(W[:, None] @ forward_kinematics_joints(result.joints), pts)
    sd = MeshDistanceField(mesh).signed_distance(world.reshape(-1, 3))
    return max(0.0, -sd.min())


def test_box_stops_at_contact_without_penetrating(box, box_field):
    W = np.stack([_down(0.05, y) for y in (0.0, 0.7, 1.9)])
    spread = np.array([0.0, 0.5, 1.2])
    r = autograsp(W, spread, box_field)
    assert not r.start_collision.any()
    np.testing.assert_array_equal(r.dofs[:, 0], spread)  # spread never moves
    np.testing.assert_array_equal(r.joints[:, 0], spread)
    np.testing.assert_array_equal(r.joints[:, 3], spread)
    assert r.finger_stopped.all()  # every finger stops on the box
    assert (r.dofs[:, 1:] < 2.44).all() and (r.dofs[:, 1:] > 0.5).all()
    assert _max_penetration(r, W, box) < THR
    d = r.min_distance[:, DISTAL_LINKS]
    assert (d > 0).all() and (d < THR).all()  # distal links rest within the contact layer
    assert len(r.contacts) > 0
    exact = MeshDistanceField(box).signed_distance(r.contacts.hand_point)
    assert (np.abs(exact) < THR).all()
    assert r.link_contact[:, DISTAL_LINKS].all()


def test_thin_bar_breakaway_distal_keeps_closing():
    bar = trimesh.creation.box((0.2, 0.004, 0.004))
    bar.apply_translation([0.0, -0.085, 0.022])  # across the thumb's proximal link
    r = autograsp(np.eye(4), 0.0, _field(bar))
    assert r.proximal_stopped[0, 2] and not r.proximal_stopped[0, :2].any()
    prox, dist = r.joints[0, 6], r.joints[0, 7]
    assert 0.05 < prox < 1.0
    assert dist > prox / 3 + 0.1  # the distal joint kept closing after the proximal stopped
    assert np.isclose(dist, r.dofs[0, 3] * 0.333333333)  # at 1/3 of the DOF, which ran on
    assert r.link_contact[0, PROXIMAL_LINKS[2]]
    assert 0 < r.min_distance[0, PROXIMAL_LINKS[2]] < THR


def test_table_stops_fingers():
    far = trimesh.creation.icosphere(2, radius=0.02)
    far.apply_translation([1.0, 1.0, 1.0])
    target = MeshDistanceField(far)
    W = _down(0.06)
    free = autograsp(W, 0.0, target)
    assert np.allclose(free.dofs[0, 1:], 2.44346095) and not free.finger_stopped.any()
    r = autograsp(W, 0.0, target, [PlaneField(0.0)])
    assert r.finger_stopped.all() and (r.dofs[0, 1:] < 0.5).all()
    d = r.min_distance[0, DISTAL_LINKS]
    assert (d > 0).all() and (d < THR).all()
    assert len(r.contacts) == 0  # the table is an obstacle, not the target


def test_batch_equals_single(box_field):
    W = np.stack([_down(0.05, 0.3), _down(0.09, 1.0), _down(0.045, 2.0), _down(0.5)])
    spread = np.array([0.2, 1.0, 0.0, 0.4])
    batch = autograsp(W, spread, box_field)
    for i in range(len(W)):
        one = autograsp(W[i], spread[i], box_field)
        np.testing.assert_allclose(one.joints[0], batch.joints[i], atol=1e-12)
        np.testing.assert_allclose(one.dofs[0], batch.dofs[i], atol=1e-12)
        assert len(one.contacts) == int(batch.contacts.counts(len(W))[i])
    assert np.allclose(batch.dofs[3, 1:], 2.44346095)  # far above: closes fully, no contacts
    assert batch.contacts.counts(4)[3] == 0


def test_start_collision_flagged(box_field):
    W = np.stack([_down(0.02), _down(0.05)])  # palm inside the box / clear of it
    r = autograsp(W, 0.0, box_field)
    assert r.start_collision.tolist() == [True, False]
    assert np.all(r.dofs[0, 1:] == 0)


def test_bad_input_rejected(box_field):
    bad = np.eye(4)
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="world_T_hand"):
        autograsp(bad, 0.0, box_field)
    shear = np.eye(4)
    shear[0, 1] = 0.5
    with pytest.raises(InputError, match="world_T_hand"):
        autograsp(shear, 0.0, box_field)
    with pytest.raises(InputError, match="spread"):
        autograsp(np.eye(4), np.nan, box_field)
    with pytest.raises(InputError, match="spread"):
        autograsp(np.stack([np.eye(4)] * 2), [0.0, 4.0], box_field)


def test_closing_from_a_partly_closed_posture(box_field):
    """Starting at flexions the open sweep passes through freely gives the same final grasp."""
    W = np.stack([_down(0.05, 0.3), _down(0.09, 1.0)])
    spread = np.array([0.2, 1.0])
    opened = autograsp(W, spread, box_field)
    start = np.full((2, 3), 0.3)
    assert (opened.dofs[:, 1:] > start).all()  # the sweep from 0 passes 0.3 rad freely
    resumed = autograsp(W, spread, box_field, start_flexion=start)
    np.testing.assert_allclose(resumed.joints, opened.joints, atol=2 * DEFAULT_TOLERANCES.autograsp_step)
    assert (resumed.dofs[:, 1:] >= start - 1e-12).all()
    with pytest.raises(InputError, match="start_flexion"):
        autograsp(W, spread, box_field, start_flexion=np.full((2, 3), 3.0))
    with pytest.raises(InputError, match="start_flexion"):
        autograsp(W, spread, box_field, start_flexion=np.zeros((3, 3)))
