"""Content-keyed cache, stable poses, SDF grid and surface samples."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ddgc_bench.geometry.sdf import compute_sdf_grid
from ddgc_bench.objects import cache
from ddgc_bench.objects.record import ObjectRecord
from ddgc_bench.objects.sources import household_record
from tests.objects._fixtures import box

HALF = np.array([0.04, 0.025, 0.015])


def _record(mesh: trimesh.Trimesh, rid: str = "test:box") -> ObjectRecord:
    return ObjectRecord(id=rid, source="test", real=False, provenance={}, loader=lambda: mesh)


def _box_sdf(points: np.ndarray) -> np.ndarray:
    d = np.abs(points) - HALF
    return np.linalg.norm(np.maximum(d, 0.0), axis=1) + np.minimum(d.max(axis=1), 0.0)


def test_content_key_changes_with_one_vertex():
    m = box()
    k0 = cache.mesh_content_key(m)
    assert cache.mesh_content_key(box()) == k0
    m2 = m.copy()
    m2.vertices[0] += [1e-7, 0.0, 0.0]
    assert cache.mesh_content_key(m2) != k0


def test_changed_mesh_never_gets_stale_derived_data():
    small = box()
    big = box(extents=(0.16, 0.10, 0.06))
    g_small = cache.sdf_grid(small)
    g_big = cache.sdf_grid(big)
    assert not np.allclose(g_small.bounds, g_big.bounds)
    # the same content again is served from the cache (same values, no recomputation needed)
    again = cache.sdf_grid(box())
    np.testing.assert_array_equal(again.values, g_small.values)
    p_small = cache.surface_samples(small, 50)[0]
    p_big = cache.surface_samples(big, 50)[0]
    assert np.abs(p_big).max() > 1.5 * np.abs(p_small).max()


def test_corrupt_cache_entry_is_recomputed():
    m = box(extents=(0.07, 0.05, 0.04))
    key = cache.derived_key(cache.mesh_content_key(m), "samples", n=10, seed=0)
    path = cache.entry_path("samples", key)
    pts, _ = cache.surface_samples(m, 10)
    path.write_bytes(b"garbage")
    pts2, _ = cache.surface_samples(m, 10)
    np.testing.assert_array_equal(pts, pts2)


def test_stable_poses_are_rigid_and_probabilities_sum_to_one():
    rec = _record(box())
    poses, probs = rec.stable_poses()
    assert poses.shape == (len(probs), 4, 4) and len(probs) >= 3
    np.testing.assert_allclose(probs.sum(), 1.0, atol=1e-9)
    assert np.all(np.diff(probs) <= 1e-12)  # most probable first
    R = poses[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    np.testing.assert_allclose(poses[:, 3], np.broadcast_to([0, 0, 0, 1], (len(probs), 4)))
    # resting on the table: lowest vertex at z = 0
    v = rec.mesh().vertices
    for T in poses:
        z = (v @ T[:3, :3].T + T[:3, 3])[:, 2]
        assert abs(z.min()) < 1e-9
    # the box rests most likely on its largest face (0.08 × 0.05): height 0.03
    z0 = (v @ poses[0, :3, :3].T)[:, 2]
    np.testing.assert_allclose(np.ptp(z0), 0.03, atol=1e-9)


def test_sdf_box_sign_and_accuracy(rng):
    grid = _record(box()).sdf()
    lo, hi = grid.bounds
    pts = rng.uniform(lo, hi, size=(4000, 3))
    values = grid.query(pts)
    exact = _box_sdf(pts)
    far = np.abs(exact) > 0.003
    assert np.all(np.sign(values[far]) == np.sign(exact[far]))
    # trilinear interpolation of a piecewise-smooth field: error within one node spacing
    assert np.abs(values - exact).max() < grid.spacing.max()
    assert np.median(np.abs(values - exact)) < 2e-4
    # at the nodes the distances are exact up to rare nearest-face misses (~1 µm)
    nodes = np.stack(np.meshgrid(*[lo[a] + grid.spacing[a] * np.arange(grid.shape[a])
                                   for a in range(3)], indexing="ij"), -1).reshape(-1, 3)
    np.testing.assert_allclose(grid.values.reshape(-1), _box_sdf(nodes), atol=1e-5)
    assert grid.query(np.zeros((1, 3)))[0] == pytest.approx(-0.015, abs=grid.spacing.max())
    # outside the grid: positive and growing
    out = grid.query(np.array([[0.5, 0, 0], [1.0, 0, 0]]))
    assert 0.4 < out[0] < out[1]
    np.testing.assert_array_equal(grid.contains(np.array([[0, 0, 0], [0.1, 0, 0]])),
                                  [True, False])


def test_sdf_of_nonconvex_object_matches_surface():
    rec = household_record("duck")
    mesh = rec.mesh()
    grid = compute_sdf_grid(mesh)
    pts, normals = rec.surface_samples(500)
    assert np.abs(grid.query(pts)).max() < grid.spacing.max()
    h = 0.002  # a step in along the normal is inside, out is outside (thin parts aside)
    assert np.mean(grid.query(pts - h * normals) < 0) > 0.97
    assert np.mean(grid.query(pts + h * normals) > 0) > 0.97
    probe = np.random.default_rng(1).uniform(mesh.bounds[0], mesh.bounds[1], (300, 3))
    truth = mesh.contains(probe)
    assert np.mean((grid.query(probe) < 0) == truth) > 0.97


def test_surface_samples_on_surface_with_unit_normals():
    rec = _record(box(), "test:box2")
    pts, normals = rec.surface_samples(200, seed=3)
    assert pts.shape == (200, 3) and normals.shape == (200, 3)
    np.testing.assert_allclose(np.abs(_box_sdf(pts)), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    np.testing.assert_array_equal(pts, rec.surface_samples(200, seed=3)[0])


def test_record_geometry_properties():
    rec = _record(box())
    np.testing.assert_allclose(rec.extents, [0.08, 0.05, 0.03], atol=1e-12)
    np.testing.assert_allclose(rec.max_radius, np.linalg.norm(HALF))
    m = rec.mesh()
    m.vertices += 1.0  # a copy: the record is unaffected
    np.testing.assert_allclose(rec.mesh().center_mass, 0.0, atol=1e-12)
