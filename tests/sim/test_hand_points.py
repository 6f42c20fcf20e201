"""Sphere-tree queries of the hand point lattices against a two-stage (refined grid) field."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.geometry.fields import RefinedGridField
from ddgc_bench.geometry.sdf import compute_sdf_grid
from ddgc_bench.sim.hand_points import hand_points


@pytest.fixture(scope="module")
def field():
    mesh = trimesh.creation.capsule(height=0.06, radius=0.025, count=[16, 16])
    return RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=32), mesh)


def _poses(rng, n, radius):
    """Random link poses whose origins lie about ``radius`` from the capsule axis."""
    from scipy.spatial.transform import Rotation

    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=int(rng.integers(1 << 31))).as_matrix()
    d = rng.normal(size=(n, 3))
    d[:, 2] *= 0.3
    T[:, :3, 3] = radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    return T


@pytest.mark.parametrize("name", ["distal", "proximal"])
def test_query_minimum_equals_refining_every_point(field, rng, name):
    tree = hand_points().trees[name]
    poses = _poses(rng, 60, 0.035)
    band = 1e-3
    lower, hits = tree.query(poses, field, band, collect_below=2e-4)
    pts = tree.points[tree.real]
    world = np.einsum("nij,pj->npi", poses[:, :3, :3], pts) + poses[:, None, :3, 3]
    full = field.signed_distance(world.reshape(-1, 3)).reshape(len(poses), -1)
    ref = full.min(axis=1)
    # exact below the band (the field's bounds are certified), a lower bound above
    near = ref < band
    assert near.sum() >= 10  # the poses do reach the surface
    np.testing.assert_allclose(lower[near], ref[near], rtol=0, atol=1e-12)
    assert (lower[~near] <= ref[~near] + 1e-12).all()
    ri, _, d = hits
    expect = np.sort(full[full < 2e-4])
    np.testing.assert_allclose(np.sort(d), expect, atol=1e-12)
    assert len(ri) == (full < 2e-4).sum()


@pytest.fixture(scope="module")
def fine_field():
    mesh = trimesh.creation.capsule(height=0.05, radius=0.02, count=[16, 16])
    return RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=64), mesh)


@pytest.mark.parametrize("name", ["palm", "knuckle", "proximal", "distal"])
@pytest.mark.parametrize("scene", [False, True])
def test_compiled_node_walk_equals_the_numpy_levels(field, fine_field, rng, monkeypatch, name, scene):
    """The compiled walk over the node levels culls exactly as the numpy loop: bitwise the same
    minima and the same collected points, in the same order (target alone, and a union with
    a posed object and the table)."""
    import ddgc_bench.sim.hand_points as hp_mod
    from ddgc_bench.jit import AVAILABLE
    from ddgc_bench.geometry.fields import PlaneField, TransformedField, UnionField

    if not AVAILABLE:
        pytest.skip("numba is not installed")
    fld = field = fine_field
    if scene:
        T = np.eye(4)
        T[:3, 3] = (0.06, 0.0, 0.0)
        fld = UnionField([field, TransformedField(field, T), PlaneField(-0.03)])
    tree = hand_points().trees[name]
    poses = _poses(rng, 80, 0.045)
    assert hp_mod.pack_of(fld) is not None  # the compiled walk runs
    lo, (ri, pts, d) = tree.query(poses, fld, 1e-3, collect_below=2e-4)
    monkeypatch.setattr(hp_mod, "JIT", False)
    lo_np, (ri_np, pts_np, d_np) = tree.query(poses, fld, 1e-3, collect_below=2e-4)
    np.testing.assert_array_equal(lo, lo_np)
    np.testing.assert_array_equal(ri, ri_np)
    np.testing.assert_array_equal(pts, pts_np)
    np.testing.assert_array_equal(d, d_np)
    assert np.isfinite(lo).all() and (lo < 1e-3).any()  # some poses reach the leaves


def test_leaf_points_compiled_equals_numpy(rng, monkeypatch):
    """The posed leaf blocks: compiled and numpy paths bit for bit, and equal to R·p + t."""
    from scipy.spatial.transform import Rotation

    from ddgc_bench.sim import hand_points as hp

    tree = hand_points().trees["distal"]
    R = 40
    poses = np.tile(np.eye(4), (R, 1, 1))
    poses[:, :3, :3] = Rotation.random(R, random_state=3).as_matrix()
    poses[:, :3, 3] = rng.normal(scale=0.1, size=(R, 3))
    nodes = rng.integers(0, len(tree.points) // tree.leaf, 300)
    r_idx = rng.integers(0, R, 300)
    rot, tr = poses[:, :3, :3], poses[:, :3, 3]  # strided views, as the query passes them
    got = hp.leaf_points(tree.points, tree.leaf, nodes, r_idx, rot, tr)
    monkeypatch.setattr(hp, "JIT", False)
    ref = hp.leaf_points(tree.points, tree.leaf, nodes, r_idx, rot, tr)
    assert got.shape == (300, tree.leaf, 3) and np.array_equal(got, ref)
    blocks = tree.points.reshape(-1, tree.leaf, 3)[nodes]
    direct = np.einsum("nij,nkj->nki", rot[r_idx], blocks) + tr[r_idx, None, :]
    np.testing.assert_allclose(got, direct, rtol=0, atol=1e-15)
