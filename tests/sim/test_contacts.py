"""Distance fields and contact detection on a box with known distances."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.config import DEFAULT_TOLERANCES
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.fields import (GridDistanceField,
    MeshDistanceField,
    PlaneField,
    RefinedGridField,
    TransformedField,
    UnionField)
from ddgc_bench.sim.contacts import Contacts, find_contacts, merge_contacts

HALF = 0.03


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box((2 * HALF, 2 * HALF, 2 * HALF))


@pytest.fixture(scope="module")
def fields(box):
    grid = GridDistanceField.from_mesh(box, resolution=32)
    refined = RefinedGridField(grid.origin, grid.spacing, grid.values, box)
    return {"grid": grid, "refined": refined, "exact": MeshDistanceField(box)}


@pytest.mark.parametrize("kind", ["grid", "refined", "exact"])
def test_known_distances_on_a_face(fields, kind):
    f = fields[kind]
    d = np.array([-0.01, -1e-3, 0.0, 1e-4, 1e-3, 0.01, 0.1])
    pts = np.column_stack([np.full(7, 0.004), np.full(7, -0.002), HALF + d])
    tol = 1e-6 if kind != "grid" else 5e-4
    np.testing.assert_allclose(f.signed_distance(pts)[:6], d[:6], atol=tol)
    assert f.signed_distance(pts)[6] >= 0.1 - 1e-6  # outside the grid box: still growing
    np.testing.assert_allclose(f.normals(pts[1:6]), np.tile([0, 0, 1.0], (5, 1)), atol=1e-3)


def test_refined_field_is_exact_at_edges(fields):
    # near a convex edge trilinear interpolation over-estimates; the refined field does not
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.02, 0.02, 200), np.full(200, HALF), np.full(200, HALF)])
    pts += rng.uniform(-1e-3, 1e-3, (200, 3))
    exact = fields["exact"].signed_distance(pts)
    # (trimesh's containment test can flip the sign of points within ~0.1 µm of a face)
    np.testing.assert_allclose(fields["refined"].signed_distance(pts), exact, atol=1e-6)


def test_find_contacts_threshold_projection_and_indices(fields):
    f = fields["refined"]
    d = np.array([1e-4, 3e-4, -1e-4, 5e-3])
    p = np.column_stack([np.linspace(-0.01, 0.01, 4), np.zeros(4), HALF + d])
    pts = np.stack([p, p + [0, 0, 1.0]])  # grasp 1 is far away
    c = find_contacts(pts, np.array([2, 3, 5, 8]), f)
    assert DEFAULT_TOLERANCES.contact_distance == 2e-4
    np.testing.assert_array_equal(c.grasp, [0, 0])
    np.testing.assert_array_equal(c.link, [2, 5])  # 0.1 mm and -0.1 mm; not 0.3 mm, not 5 mm
    np.testing.assert_allclose(c.point[:, 2], HALF, atol=1e-9)
    np.testing.assert_allclose(c.normal, [[0, 0, 1.0]] * 2, atol=1e-9)
    np.testing.assert_allclose(c.distance, [1e-4, -1e-4], atol=1e-9)
    assert c.counts(2).tolist() == [2, 0]
    pts_, nrm, mask = c.padded(2)
    assert mask.sum() == 2 and np.allclose(nrm[0, :2], [0, 0, -1.0])  # inward for epsilon
    c2 = find_contacts(pts, np.array([2, 3, 5, 8]), f, threshold=4e-4)
    assert len(c2) == 3


def test_find_contacts_rejects_bad_input(fields):
    with pytest.raises(InputError, match="link_points_world"):
        find_contacts(np.full((1, 2, 3), np.nan), [0, 1], fields["grid"])
    with pytest.raises(InputError, match="link_index"):
        find_contacts(np.zeros((1, 2, 3)), [0], fields["grid"])


def test_merge_keeps_nearest_and_extremes():
    n = 200
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-0.02, 0.02, n), rng.uniform(-0.01, 0.01, n), np.zeros(n)])
    dist = rng.uniform(0, 2e-4, n)
    dist[17] = 0.0
    c = Contacts(np.zeros(n, np.int64), np.full(n, 3), pts, np.tile([0, 0, 1.0], (n, 1)), dist, pts)
    m = merge_contacts(c, cell=0.005, max_per_link=3)
    assert len(m) == 3 and m.distance.min() == 0.0
    span = np.ptp(m.point[:, 0])
    assert span > 0.025  # farthest-point selection keeps the ends of the patch
    assert len(merge_contacts(c, cell=0.005, max_per_link=0)) <= 8 * 4 + 8


def test_plane_transformed_union():
    plane = PlaneField(0.1)
    assert np.allclose(plane.signed_distance([[0, 0, 0.3]]), 0.2)
    sphere = trimesh.creation.icosphere(3, radius=0.05)
    T = np.eye(4)
    T[:3, 3] = [1.0, 0, 0]
    moved = TransformedField(MeshDistanceField(sphere), T)
    p = np.array([[1.0, 0, 0.08]])
    assert np.allclose(moved.signed_distance(p), 0.03, atol=1e-3)
    u = UnionField([plane, moved])
    assert np.allclose(u.signed_distance(p), -0.02)
    assert np.allclose(u.normals(p), [[0, 0, 1.0]])
    with pytest.raises(InputError, match="world_T_field"):
        TransformedField(plane, np.full((4, 4), np.nan))


def test_merge_is_insensitive_to_last_bit_rounding():
    # contacts on a box face at a round coordinate (x = -0.025 lies on a 5 mm cell boundary)
    pts = np.array([[-0.025, 0.035, 0.01208556], [-0.02469228, 0.035, 0.01312104]])
    base = Contacts(np.zeros(2, np.int64), np.full(2, 6), pts, np.tile([-1.0, 0, 0], (2, 1)),
                    np.array([1.7e-4, 9.6e-5]), pts.copy())
    kept = []
    for ulp in (-1, 0, 1):
        p = pts.copy()
        p[0, 0] = p[0, 0] + ulp * np.spacing(0.025)
        c = merge_contacts(Contacts(base.grasp, base.link, p, base.normal, base.distance, p),
                           cell=5e-3, max_per_link=2)
        kept.append(len(c))
    assert kept[0] == kept[1] == kept[2]
