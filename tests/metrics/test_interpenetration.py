"""Exact intersection volumes against analytic answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from ddgc_bench.errors import MeshError
from ddgc_bench.metrics.interpenetration import (
    hand_interpenetration,
    intersection_volume,
    volume_below_plane,
)


def box(extents, centre):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(centre)
    return m


def test_overlapping_boxes_analytic():
    a = box((0.02, 0.03, 0.04), (0, 0, 0))
    b = box((0.02, 0.02, 0.02), (0.015, 0.005, -0.012))
    # overlap: x [0.005, 0.01], y [-0.005, 0.015], z [-0.02, -0.002]
    expected = 0.005 * 0.020 * 0.018
    assert intersection_volume(a, b) == pytest.approx(expected, rel=1e-9)
    assert intersection_volume(b, a) == pytest.approx(expected, rel=1e-9)


def test_disjoint_and_contained_boxes():
    a = box((0.02, 0.02, 0.02), (0, 0, 0))
    assert intersection_volume(a, box((0.01, 0.01, 0.01), (0.5, 0, 0))) == 0.0
    inner = box((0.004, 0.006, 0.008), (0.001, -0.002, 0.003))
    assert intersection_volume(a, inner) == pytest.approx(0.004 * 0.006 * 0.008, rel=1e-9)


def test_sphere_box_cap_within_discretisation():
    """Box covering z >= 0.3 R of a sphere of radius R: the cap volume π h²(3R − h)/3, h = 0.7 R.
    An icosphere (5 subdivisions) is inscribed, so its volume is slightly low (< 0.5%)."""
    R = 0.05
    s = trimesh.creation.icosphere(subdivisions=5, radius=R)
    cap_box = box((1.0, 1.0, 1.0), (0, 0, 0.3 * R + 0.5))
    h = 0.7 * R
    cap = math.pi * h * h * (3 * R - h) / 3
    assert intersection_volume(s, cap_box) == pytest.approx(cap, rel=5e-3)
    assert volume_below_plane(s, -0.3 * R) == pytest.approx(cap, rel=5e-3)


def test_hand_interpenetration_unions_links_and_clips_table():
    # two overlapping "links": their union, not their sum, is intersected
    l1 = box((0.02, 0.02, 0.02), (0, 0, 0.01))
    l2 = box((0.02, 0.02, 0.02), (0.01, 0, 0.01))  # overlaps l1 on x [0, 0.01]
    obj = box((0.1, 0.1, 0.1), (0, 0, 0.06))  # covers z >= 0.01 of both links
    far = box((0.01, 0.01, 0.01), (1, 1, 1))
    res = hand_interpenetration([l1, l2], [obj, far], table_height=0.005)
    union_above = 0.03 * 0.02 * 0.01  # union spans x [-0.01, 0.02], z [0.01, 0.02]
    np.testing.assert_allclose(res.objects, [union_above, 0.0], rtol=1e-9, atol=0)
    assert res.table == pytest.approx(0.03 * 0.02 * 0.005, rel=1e-9)  # z [0, 0.005]
    assert hand_interpenetration([l1], [obj], table_height=None).table == 0.0
    assert hand_interpenetration([], [obj]).objects.tolist() == [0.0]


def test_open_mesh_is_a_mesh_error():
    m = box((0.02, 0.02, 0.02), (0, 0, 0))
    open_mesh = trimesh.Trimesh(m.vertices, m.faces[:-2], process=False)
    with pytest.raises(MeshError, match="mesh_b"):
        intersection_volume(m, open_mesh)


def test_hand_interpenetration_unites_only_the_links_near_each_object():
    """Per object only the links whose boxes reach it are united: the volumes equal those of the
    whole hand united (to rounding), the object solids may be passed made already, and a link
    that reaches nothing is never converted (so a broken one there is no error)."""
    import manifold3d

    from ddgc_bench.metrics.interpenetration import to_manifold

    rng = np.random.default_rng(3)
    links = [box((0.02, 0.02, 0.05), (0.015 * i, 0.0, 0.02 + 0.01 * i)) for i in range(4)]
    objs = [trimesh.creation.icosphere(3, 0.02).apply_translation(c)
            for c in ((0.0, 0.0, 0.03), (0.05, 0.01, 0.06), (0.4, 0.0, 0.0))]
    for _ in range(5):
        shift = rng.normal(0.0, 0.004, 3)
        posed = [m.copy().apply_translation(shift) for m in links]
        res = hand_interpenetration(posed, [to_manifold(o) for o in objs], table_height=0.0)
        whole = manifold3d.Manifold.batch_boolean([to_manifold(m) for m in posed], manifold3d.OpType.Add)
        want = [max(float((whole ^ to_manifold(o)).volume()), 0.0) for o in objs]
        np.testing.assert_allclose(res.objects, want, rtol=1e-12, atol=1e-18)
        assert res.objects[0] > 0 and res.objects[2] == 0.0
        below = whole.trim_by_plane((0.0, 0.0, -1.0), 0.0)
        assert res.table == pytest.approx(max(float(below.volume()), 0.0), rel=1e-12, abs=1e-18)
    broken = box((0.01, 0.01, 0.01), (2.0, 2.0, 2.0))
    broken = trimesh.Trimesh(broken.vertices, broken.faces[:-2], process=False)  # open, far away
    assert hand_interpenetration([links[0], broken], objs[:1], 0.0).objects[0] > 0
