"""BucketGrid finds the same nearest points as scipy's cKDTree."""

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from ddgc_bench.geometry.nearest import BucketGrid


@pytest.mark.parametrize("k", [1, 2, 5])
def test_knn_matches_kdtree_near_and_far(rng, k):
    mesh = trimesh.creation.capsule(height=0.05, radius=0.02)
    samples, _ = trimesh.sample.sample_surface(mesh, 5000, seed=2)
    grid = BucketGrid(samples, area=float(mesh.area))
    kd = cKDTree(samples)
    near = samples[:2000] + rng.normal(scale=0.002, size=(2000, 3))
    far = rng.uniform(-0.3, 0.3, (500, 3))  # also outside the grid box
    for q in (near, far, mesh.vertices):
        d_ref, i_ref = kd.query(q, k=k)
        d, i = grid.query(q, k=k)
        np.testing.assert_array_equal(i, np.asarray(i_ref).reshape(len(q), k))
        np.testing.assert_allclose(d, np.asarray(d_ref).reshape(len(q), k), rtol=1e-12, atol=1e-15)


def test_knn_edge_cases():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    grid = BucketGrid(pts)
    d, i = grid.query([[0.9, 0, 0], [-5, 0, 0]], k=2)
    np.testing.assert_array_equal(i, [[1, 0], [0, 1]])
    np.testing.assert_allclose(d, [[0.1, 0.9], [5.0, 6.0]])
    assert grid.query(np.zeros((0, 3)), k=1)[1].shape == (0, 1)
    with pytest.raises(ValueError):
        grid.query([[0, 0, 0]], k=3)
    with pytest.raises(ValueError):
        BucketGrid(np.zeros((0, 3)))
