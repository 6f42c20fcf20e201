"""Exact point-triangle distances: the closest point, its distance, and the per-face tables."""

from __future__ import annotations

import numpy as np

from ddgc_bench.geometry.triangles import (closest_point_on_triangles, face_table, point_triangle_distance,
                                           triangle_distances)


def test_point_triangle_distance_regions():
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    pts = np.array([[0.2, 0.2, 0.5], [-1, -1, 0], [2, 0, 0], [0.5, -1, 0], [1, 1, 0]])
    expect = [0.5, np.sqrt(2), 1.0, 1.0, np.sqrt(2) / 2]
    got = point_triangle_distance(pts, np.broadcast_to(tri, (len(pts), 3, 3)))
    np.testing.assert_allclose(got, expect, atol=1e-12)


def test_triangle_distances_match_closest_points(rng):
    tri = rng.normal(size=(300, 3, 3)) * 0.01
    tri[0, 2] = tri[0, 1]  # a zero-length edge
    tri[1, 2] = 0.5 * (tri[1, 0] + tri[1, 1])  # collinear vertices: zero area
    tri[2, :] = tri[2, 0]  # a point
    faces = rng.integers(0, len(tri), size=4000)
    faces[:30] = np.arange(30) % 3  # the degenerate ones, several times
    pts = tri[faces].mean(axis=1) + rng.normal(size=(4000, 3)) * 0.01
    dd, s = triangle_distances(pts, face_table(tri), faces)
    c = closest_point_on_triangles(pts, tri[faces])
    np.testing.assert_allclose(np.sqrt(dd), np.linalg.norm(pts - c, axis=1), rtol=0, atol=1e-12)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ok = np.linalg.norm(n, axis=1)[faces] > 1e-12
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    np.testing.assert_allclose(s[ok], np.einsum("ij,ij->i", pts - tri[faces, 0], n[faces])[ok], atol=1e-12)
