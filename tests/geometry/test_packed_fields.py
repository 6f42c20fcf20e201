"""The packed (compiled) evaluation of grids, unions and nearest faces gives the numpy path's numbers."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.geometry.fields import (GridDistanceField, PlaneField, RefinedGridField, TransformedField,
                                        UnionField, pack_fields)
from ddgc_bench.geometry.packed_fields import coarse_values
from ddgc_bench.geometry.sdf import compute_sdf_grid
from ddgc_bench.geometry.se3 import axis_angle_to_matrix, make_pose
from ddgc_bench.jit import AVAILABLE

pytestmark = pytest.mark.skipif(not AVAILABLE, reason="numba is not installed")


def _refined(mesh, res=32):
    return RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=res), mesh)


def _pose(rotvec, t):
    return make_pose(axis_angle_to_matrix(np.asarray(rotvec, float)).reshape(3, 3), np.asarray(t, float))


@pytest.fixture(scope="module")
def scene():
    """A capsule target, a posed box and a posed sphere beside it, and a posed table plane."""
    cap = _refined(trimesh.creation.capsule(height=0.06, radius=0.025))
    box = _refined(trimesh.creation.box((0.04, 0.05, 0.06)))
    ball = _refined(trimesh.creation.icosphere(2, 0.03))
    return [cap, TransformedField(box, _pose([0.3, 0.2, 0.1], [0.065, 0.0, 0.0])),
            TransformedField(ball, _pose([0.0, 0.5, 0.1], [0.0, 0.065, 0.01])),
            TransformedField(PlaneField(-0.045), _pose([0.05, 0.0, 0.0], [0, 0, 0]))]


def _near_points(fields, rng, n=4000):
    """Points within a few mm of the members' surfaces (the refined band) and some far away."""
    pts = [rng.uniform(-0.12, 0.16, (n, 3))]
    for f in fields:
        base = f.field if isinstance(f, TransformedField) else f
        if isinstance(base, RefinedGridField):
            s, _ = trimesh.sample.sample_surface(base.mesh, n, seed=int(rng.integers(1 << 30)))
            s = s + rng.normal(scale=0.002, size=s.shape)
            if isinstance(f, TransformedField):
                s = s @ f.world_T_field[:3, :3].T + f.world_T_field[:3, 3]
            pts.append(s)
    return np.concatenate(pts)


def test_grid_kernel_is_bitwise_the_numpy_trilinear(rng):
    f = _refined(trimesh.creation.box((0.05, 0.03, 0.04)))
    p = rng.uniform(-0.1, 0.1, (20000, 3))  # inside and outside the grid box
    np.testing.assert_array_equal(GridDistanceField.signed_distance(f, p), f.trilinear(p))
    np.testing.assert_array_equal(coarse_values(pack_fields([f]), p)[:, 0], f.trilinear(p))


def test_union_equals_the_memberwise_minimum(scene, rng):
    packed = UnionField(scene)
    plain = UnionField(scene)
    plain._pack = None  # the member-by-member numpy path
    assert packed._pack is not None and len(packed._pack) == 4
    p = _near_points(scene, rng)
    sd_p, sd_r = packed.signed_distance(p), plain.signed_distance(p)
    lb_p, lb_r = packed.lower_bound(p), plain.lower_bound(p)
    # posed leaves differ only by the rounding of the rotation
    np.testing.assert_allclose(sd_p, sd_r, rtol=0, atol=1e-15)
    np.testing.assert_allclose(lb_p, lb_r, rtol=0, atol=1e-15)
    # the refinement did change values near the surfaces (the test exercises it)
    assert np.abs(plain.signed_distance(p) - coarse_values(packed._pack, p).min(axis=1)).max() > 1e-5
    assert (lb_p <= sd_p + 1e-15).all()


def test_union_of_unions_and_plain_grids_flattens(scene, rng):
    grid = GridDistanceField.from_mesh(trimesh.creation.box((0.02, 0.02, 0.02)), resolution=16)
    nested = UnionField([UnionField(scene[:2]), TransformedField(grid, _pose([0, 0, 0.4], [0, 0, 0.08])),
                         UnionField(scene[2:])])
    assert nested._pack is not None and len(nested._pack) == 5
    plain = UnionField([UnionField(scene[:2]), TransformedField(grid, _pose([0, 0, 0.4], [0, 0, 0.08])),
                        UnionField(scene[2:])])
    plain._pack = None
    for f in plain.fields:
        if isinstance(f, UnionField):
            f._pack = None
    p = _near_points(scene, rng, 2000)
    np.testing.assert_allclose(nested.signed_distance(p), plain.signed_distance(p), rtol=0, atol=1e-15)


def test_union_with_an_unknown_member_is_not_packed(scene):
    from ddgc_bench.geometry.fields import MeshDistanceField

    mesh_field = MeshDistanceField(trimesh.creation.box((0.02, 0.02, 0.02)))
    u = UnionField([mesh_field, scene[0]])
    assert u._pack is None
    p = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05]])
    np.testing.assert_array_equal(u.signed_distance(p), np.minimum(mesh_field.signed_distance(p),
                                                                   scene[0].signed_distance(p)))


def test_box_bound_skips_far_grids_without_changing_the_value(rng):
    # two objects 1 m apart: near one, the other's box bound alone rules it out
    a = _refined(trimesh.creation.box((0.04, 0.04, 0.04)))
    b = _refined(trimesh.creation.icosphere(2, 0.02))
    members = [a, TransformedField(b, _pose([0, 0, 0], [1.0, 0, 0]))]
    u, ref = UnionField(members), UnionField(members)
    ref._pack = None
    p = np.concatenate([rng.uniform(-0.05, 0.05, (3000, 3)), rng.uniform(0.95, 1.05, (3000, 3))])
    np.testing.assert_allclose(u.signed_distance(p), ref.signed_distance(p), rtol=0, atol=1e-15)
    np.testing.assert_allclose(u.lower_bound(p), ref.lower_bound(p), rtol=0, atol=1e-15)

