"""The one grasp evaluator: its closings agree with each other, start collisions, table, chunks."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.config import QualityConfig
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.fields import PlaneField, RefinedGridField
from ddgc_bench.geometry.sdf import compute_sdf_grid
from ddgc_bench.metrics import Closing, ObjectGeometry, evaluate_grasps
from ddgc_bench.metrics.quality import epsilon_batch
from ddgc_bench.sim.autograsp import autograsp
from tests.sim._poses import palm_down as _down


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.06, 0.06, 0.06))
    field = RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=40), mesh)
    return ObjectGeometry(mesh, field, float(np.linalg.norm(mesh.vertices, axis=1).max()))


@pytest.fixture(scope="module")
def poses():
    return np.stack([_down(0.05), _down(0.05, 0.7), _down(0.035, 1.3), _down(0.0)])  # last: inside


def test_open_closing_is_autograsp_then_epsilon(box, poses):
    ev = evaluate_grasps(poses, np.full(4, 0.3), box)
    r = autograsp(poses, 0.3, box.field)
    np.testing.assert_array_equal(ev.joints, r.joints)
    np.testing.assert_array_equal(ev.start_collision, r.start_collision)
    assert ev.start_collision.tolist() == [False, False, False, True]
    assert ev.reasons[3] == "start_collision" and ev.epsilon[3] == -1
    p, n, m = r.contacts.padded(4)
    q = epsilon_batch(p, n, np.zeros(3), box.max_radius, m, volume=False)
    np.testing.assert_array_equal(ev.epsilon[:3], q.epsilon[:3])  # ε of autograsp's own contacts
    assert (ev.epsilon[:3] > 0).any() and np.isnan(ev.volume).all()  # volume only when asked
    assert ev.link_contact.shape == (4, 9) and (ev.contacts.counts(4)[:3] > 0).all()


def test_the_final_dofs_evaluated_without_closing_give_the_same_quality(box, poses):
    closed = evaluate_grasps(poses[:3], np.full(3, 0.3), box)
    again = evaluate_grasps(poses[:3], closed.dofs, box, closing=Closing.NONE)
    np.testing.assert_array_equal(again.dofs, closed.dofs)
    np.testing.assert_allclose(again.epsilon, closed.epsilon, atol=1e-9)
    np.testing.assert_array_equal(again.link_contact, closed.link_contact)
    assert (again.cycles == 0).all() and (closed.cycles > 0).all()


def test_closing_from_dofs_starts_there(box, poses):
    start = np.array([[0.3, 0.2, 0.2, 0.2]] * 3)
    ev = evaluate_grasps(poses[:3], start, box, closing="from_dofs")
    r = autograsp(poses[:3], 0.3, box.field, start_flexion=start[:, 1:])
    np.testing.assert_array_equal(ev.dofs, r.dofs)


def test_table_stops_fingers_and_contacts_stay_on_the_target(box, poses):
    table = PlaneField(-0.03)  # the box's bottom face
    free = evaluate_grasps(poses[:1], [0.0], box)
    on_table = evaluate_grasps(poses[:1], [0.0], box, [table])
    assert (on_table.dofs[0, 1:] <= free.dofs[0, 1:] + 1e-12).all()
    assert np.allclose(box.field.signed_distance(on_table.contacts.point), 0.0, atol=1e-3)


def test_chunks_volume_hull_and_bad_input(box, poses):
    whole = evaluate_grasps(poses, np.full(4, 0.3), box, volume=True)
    parts = evaluate_grasps(poses, np.full(4, 0.3), box, volume=True, batch=3)
    for k in ("joints", "dofs", "epsilon", "volume", "start_collision", "link_contact"):
        np.testing.assert_array_equal(getattr(parts, k), getattr(whole, k))
    assert len(parts.contacts) == len(whole.contacts)
    assert (whole.volume[:3] > 0).all() and whole.volume[3] == 0
    g = evaluate_grasps(poses, np.full(4, 0.3), box, quality=QualityConfig(hull="graspit"))
    # where GraspIt!'s qhull ran, the same force closure, but for GraspIt!'s lack of a closure
    # tolerance: an origin on the hull's boundary (ε ~ 1e-11) is force closure there
    ran = g.reasons != "qhull_error"
    closed = g.epsilon > QualityConfig().closure_tol
    np.testing.assert_array_equal(closed[ran], (whole.epsilon > 0)[ran])
    with pytest.raises(InputError, match="did you mean 'open'"):
        evaluate_grasps(poses, np.zeros(4), box, closing="opne")
    assert len(evaluate_grasps(np.zeros((0, 4, 4)), np.zeros((0, 4)), box)) == 0
