"""The compiled closing (ddgc_bench.sim.closing) gives the numpy autograsp's results."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.geometry.fields import RefinedGridField
from ddgc_bench.geometry.sdf import compute_sdf_grid
from ddgc_bench.grasps.canonical import CanonicalParams, approach_poses
from ddgc_bench.jit import AVAILABLE
from ddgc_bench.sim import autograsp as ag
from ddgc_bench.sim.hand_points import hand_points

pytestmark = pytest.mark.skipif(not AVAILABLE, reason="the compiled closing needs numba")


def _case(mesh, n_directions=12, n_rolls=4, res=40):
    field = RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=res), mesh)
    cand = approach_poses(mesh, CanonicalParams(n_directions=n_directions, n_rolls=n_rolls), field)
    return field, cand["poses"], cand["spread"]


@pytest.fixture(scope="module", params=["box", "capsule", "thin"])
def case(request):
    mesh = {"box": lambda: trimesh.creation.box((0.05, 0.07, 0.09)),
            "capsule": lambda: trimesh.creation.capsule(height=0.08, radius=0.03),
            "thin": lambda: trimesh.creation.box((0.008, 0.12, 0.05))}[request.param]()
    return _case(mesh)


def _both(monkeypatch, fn):
    """``fn()`` on the compiled path, then with it switched off (the numpy path)."""
    fast = fn()
    with monkeypatch.context() as m:
        m.setattr(ag, "_compiled", lambda field: False)
        slow = fn()
    return fast, slow


def _same_contacts(a, b):
    assert len(a) == len(b)
    for k in ("grasp", "link", "point", "normal", "distance", "hand_point"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def test_compiled_closing_equals_numpy(case, monkeypatch):
    field, W, spread = case
    assert ag._compiled(field)
    fast, slow = _both(monkeypatch, lambda: ag.autograsp(W, spread, field))
    for k in ("dofs", "joints", "link_contact", "proximal_stopped", "finger_stopped",
              "start_collision", "cycles"):
        np.testing.assert_array_equal(getattr(fast, k), getattr(slow, k), err_msg=k)
    # link poses are composed in another order: rounding only
    np.testing.assert_allclose(fast.min_distance, slow.min_distance, rtol=0, atol=1e-12)
    _same_contacts(fast.contacts, slow.contacts)
    assert len(fast.contacts) > 0 and fast.cycles.max() > 10


def test_compiled_closing_from_flexion_equals_numpy(case, monkeypatch):
    field, W, spread = case
    flex = np.random.default_rng(3).uniform(0.0, 1.0, size=(len(W), 3))
    fast, slow = _both(monkeypatch, lambda: ag.autograsp(W, spread, field, start_flexion=flex))
    np.testing.assert_array_equal(fast.joints, slow.joints)
    np.testing.assert_array_equal(fast.cycles, slow.cycles)
    _same_contacts(fast.contacts, slow.contacts)


def test_compiled_queries_equal_numpy(case, monkeypatch):
    """Minimum distances (band 1 mm and a wide one) and GraspIt! contacts of posed links,
    including hands that start inside the object."""
    field, W, spread = case
    from ddgc_bench.hand.kinematics import forward_kinematics_joints

    joints = np.zeros((len(W), 8))
    joints[:, [0, 3]] = spread[:, None]
    joints[:, [1, 4, 6]] = 1.2
    joints[:, [2, 5, 7]] = 0.4
    links = W[:, None] @ forward_kinematics_joints(joints)
    deep = links.copy()
    deep[..., :3, 3] -= 0.02 * W[:, None, :3, 2]  # pushed 2 cm along the approach
    pts = hand_points()
    for T in (links, deep):
        for band in (1e-3, 2e-2):
            fast, slow = _both(monkeypatch, lambda T=T, band=band: ag.link_min_distance(T, field, pts, band))
            np.testing.assert_array_equal(fast, slow)
        fast, slow = _both(monkeypatch, lambda T=T: ag.hand_contacts(T, field, pts))
        _same_contacts(fast, slow)


def _scene(field):
    """The case's object as the target of a scene: a second object posed beside it (turned, and
    overlapping the target's box), and the table just under the target."""
    from ddgc_bench.geometry.fields import PlaneField, TransformedField, UnionField

    other = trimesh.creation.cylinder(radius=0.025, height=0.1)
    T = np.eye(4)
    T[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [1.0, 0.3, 0.0])[:3, :3]
    T[:3, 3] = [0.055, 0.02, 0.0]
    obstacle = TransformedField(RefinedGridField.from_grid_and_mesh(compute_sdf_grid(other, resolution=32), other), T)
    table = PlaneField(float(field.mesh.bounds[0, 2]) - 0.002)
    return [obstacle, table], UnionField([field, obstacle, table])


def test_compiled_closing_in_a_scene_equals_numpy(case, monkeypatch):
    """With other objects and the table stopping the fingers (the harness's case): the compiled
    union path makes the numpy path's decisions."""
    field, W, spread = case
    obstacles, union = _scene(field)
    assert ag._compiled(union)
    fast, slow = _both(monkeypatch, lambda: ag.autograsp(W, spread, field, obstacles))
    for k in ("dofs", "joints", "link_contact", "proximal_stopped", "finger_stopped",
              "start_collision", "cycles"):
        np.testing.assert_array_equal(getattr(fast, k), getattr(slow, k), err_msg=k)
    np.testing.assert_allclose(fast.min_distance, slow.min_distance, rtol=0, atol=1e-12)
    _same_contacts(fast.contacts, slow.contacts)
    plain = ag.autograsp(W, spread, field)
    assert (fast.joints != plain.joints).any()  # the obstacles did stop some fingers
    assert fast.start_collision.sum() > plain.start_collision.sum()


def test_compiled_queries_in_a_scene_equal_numpy(case, monkeypatch):
    """Minimum distances of posed links on the scene's union, bit for bit, at two bands."""
    field, W, spread = case
    from ddgc_bench.hand.kinematics import forward_kinematics_joints

    _, union = _scene(field)
    joints = np.zeros((len(W), 8))
    joints[:, [0, 3]] = spread[:, None]
    joints[:, [1, 4, 6]] = 0.9
    joints[:, [2, 5, 7]] = 0.3
    links = W[:, None] @ forward_kinematics_joints(joints)
    pts = hand_points()
    for band in (1e-3, 2e-2):
        fast, slow = _both(monkeypatch, lambda band=band: ag.link_min_distance(links, union, pts, band))
        np.testing.assert_array_equal(fast, slow)
        assert (fast < band).any()


def test_scenes_with_other_fields_keep_the_numpy_path(case):
    from ddgc_bench.geometry.fields import MeshDistanceField, UnionField

    field = case[0]
    mesh = trimesh.creation.icosphere(2, 0.02)
    assert not ag._compiled(UnionField([field, MeshDistanceField(mesh)]))
