"""Issue #15: the object distance field against exact mesh distances, on thin walls, sharp and
concave edges and GraspIt!'s flask: exact (0.05 mm) within 10 mm of the surface, certified
bounds (lower bound ≤ exact ≤ upper bound) everywhere."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.geometry.fields import RefinedGridField, UnionField, field_lower_bound
from ddgc_bench.geometry.sdf import compute_sdf_grid
from ddgc_bench.geometry.winding import exact_signed_distance
from tests.geometry.field_fixtures import fixtures, sample_points

TOL = 5e-5  # the goal: within 0.05 mm where |d| < 10 mm
NAMES = list(fixtures())


def _field(mesh, res=64):
    return RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=res), mesh)


def _check(field, mesh, points):
    exact = exact_signed_distance(mesh, points)
    sd = field.signed_distance(points)
    _, lo, up = field.bounds(points)
    near = np.abs(exact) < 0.01
    assert near.sum() > len(points) // 2  # most points are within 10 mm
    assert np.abs(sd - exact)[near].max() <= TOL
    assert (lo <= exact + 1e-12).all() and (exact <= up + 1e-12).all()
    assert (field_lower_bound(field, points) <= exact + 1e-12).all()
    assert (sd >= lo).all() and (sd <= up).all()  # far values stay within the certified bounds


@pytest.fixture(scope="module")
def meshes():
    return fixtures()


@pytest.mark.parametrize("name", NAMES)
def test_exact_near_the_surface_and_certified_everywhere(meshes, name):
    mesh = meshes[name]
    _check(_field(mesh), mesh, sample_points(mesh, 1500, seed=NAMES.index(name)))


def test_graspit_flask_thin_shell(graspit_ref):
    """The flask's shell is thinner than a grid cell: the trilinear value was 3.7 mm off there
    and fingers stopped on collisions that were not there."""
    mesh = fixtures(str(graspit_ref))["graspit flask"]
    _check(_field(mesh), mesh, sample_points(mesh, 1500, seed=7))


def test_graspit_cylinder_palm_points_are_never_culled_wrongly(graspit_ref):
    """The palm lattice posed around GraspIt!'s cylinder: the culling's lower bound was above the
    exact distance at 45 % of such points (by up to 8.2 mm)."""
    from scipy.spatial.transform import Rotation

    from ddgc_bench.sim.hand_points import hand_points

    mesh = trimesh.load(graspit_ref / "cylinder.obj", force="mesh")
    field = _field(mesh)
    palm = hand_points().trees["palm"].points[::7]
    rng = np.random.default_rng(3)
    R = Rotation.random(6, random_state=4).as_matrix()
    centres = rng.uniform(-0.06, 0.06, (6, 3)) * [0.6, 1.0, 0.6]
    pts = np.concatenate([palm @ r.T + c for r, c in zip(R, centres)])
    exact = exact_signed_distance(mesh, pts)
    assert (exact < 0.01).sum() > 100
    assert (field_lower_bound(field, pts) <= exact + 1e-12).all()
    near = np.abs(exact) < 0.01
    assert np.abs(field.signed_distance(pts) - exact)[near].max() <= TOL


def test_bounds_compiled_equal_numpy_bitwise(meshes, rng):
    from ddgc_bench.jit import AVAILABLE

    if not AVAILABLE:
        pytest.skip("numba is not installed")
    field = _field(meshes["wedge (15 deg edge)"], res=24)
    p = rng.uniform(-0.06, 0.1, (5000, 3))  # inside and outside the grid box
    for a, b in zip(field.bounds(p), field.bounds_numpy(p)):
        np.testing.assert_array_equal(a, b)


def test_union_of_thin_walls_is_the_memberwise_minimum(meshes, rng):
    tube = _field(meshes["thin tube (1 mm wall)"])
    T = np.eye(4)
    T[:3, 3] = (0.0605, 0.0, 0.0)  # a second tube 0.5 mm beside the first
    from ddgc_bench.geometry.fields import TransformedField

    members = [tube, TransformedField(tube, T)]
    u, ref = UnionField(members), UnionField(members)
    ref._pack = None
    p = np.concatenate([sample_points(tube.mesh, 1500, seed=11),
                        sample_points(tube.mesh, 1500, seed=12) + T[:3, 3]])
    np.testing.assert_allclose(u.signed_distance(p), ref.signed_distance(p), rtol=0, atol=1e-15)
    np.testing.assert_allclose(u.lower_bound(p), ref.lower_bound(p), rtol=0, atol=1e-15)
    exact = np.minimum(exact_signed_distance(tube.mesh, p), exact_signed_distance(tube.mesh, p - T[:3, 3]))
    near = np.abs(exact) < 0.01
    assert np.abs(u.signed_distance(p) - exact)[near].max() <= TOL
    assert (u.lower_bound(p) <= exact + 1e-12).all()
