"""Sphere-tree queries of the hand point lattices against a two-stage (refined grid) field."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.metrics.fields import RefinedGridField
from ddgc_bench.metrics.hand_points import hand_points
from ddgc_bench.objects.sdf import compute_sdf_grid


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
    # exact below the field's refinement band less its grid error (0.5 mm), a lower bound above
    near = ref < min(band, field.band - field.coarse_error)
    assert near.sum() >= 10  # the poses do reach the surface
    np.testing.assert_allclose(lower[near], ref[near], rtol=0, atol=1e-12)
    assert (lower[~near] <= ref[~near] + 1e-12).all()
    ri, _, d = hits
    expect = np.sort(full[full < 2e-4])
    np.testing.assert_allclose(np.sort(d), expect, atol=1e-12)
    assert len(ri) == (full < 2e-4).sum()
