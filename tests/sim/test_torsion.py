"""Soft-contact torsion (mattress model, curvature fits) and the GraspIt! contact model."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ddgc_bench.config import DEFAULT_TOLERANCES
from ddgc_bench.errors import InputError
from ddgc_bench.sim.contacts import Contacts, graspit_contacts, select_contacts
from ddgc_bench.sim.torsion import (contact_torsion_from_vertices, fit_hessians,
                                        mattress_torsion, relative_radii)

MM = 1e-3


def test_mattress_at_the_default_radius_is_graspits_default_torsion():
    # GraspIt!'s value for its degenerate contacts (golden files): 11.98074311957096 mm
    assert mattress_torsion(20 * MM, 20 * MM) == pytest.approx(11.98074311957096 * MM, rel=1e-12)


def test_mattress_grows_as_the_fourth_root_of_the_mean_radius():
    t = mattress_torsion(np.array([5, 80, 10]) * MM, np.array([5, 80, 40]) * MM)
    assert t[1] / t[0] == pytest.approx(2.0, rel=1e-12)  # (80/5)^(1/4)
    assert t[2] == pytest.approx(mattress_torsion(20 * MM, 20 * MM), rel=1e-12)


def test_mattress_torsion_is_the_friction_moment_of_the_patch_pressure():
    """Integrate the mattress pressure (E/h)(δ − r²/2R) over its circular patch: the friction
    moment per unit normal force is the torsion, and the force is the nominal 5 N."""
    t = DEFAULT_TOLERANCES
    R = 15 * MM
    r = np.linspace(0.0, 0.2, 400001)
    # find the depth that carries the force, by bisection on the integrated pressure
    lo, hi = 0.0, 1.0
    for _ in range(80):
        d = 0.5 * (lo + hi)
        p = np.clip(t.torsion_youngs / t.torsion_thickness * (d - r * r / (2 * R)), 0, None)
        force = np.trapezoid(p * 2 * np.pi * r, r)
        lo, hi = (d, hi) if force < t.torsion_force else (lo, d)
    moment = np.trapezoid(p * r * 2 * np.pi * r, r)
    assert moment / force == pytest.approx(mattress_torsion(R, R), rel=1e-4)


def _sphere(radius):
    return trimesh.creation.icosphere(subdivisions=5, radius=radius)


def test_curvature_fit_of_a_sphere_and_a_plane():
    R = 30 * MM
    s = _sphere(R)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(20, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    H, ok = fit_hessians(s.vertices, s.vertex_normals, R * u, u, 5 * MM, +1.0)
    assert ok.all()
    # a convex body seen along its outward normal: Hessian −I/R
    np.testing.assert_allclose(H, np.broadcast_to(-np.eye(2) / R, H.shape), atol=0.05 / R)
    plane = trimesh.creation.box((0.1, 0.1, 0.01))
    plane = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(plane.vertices, plane.faces, 2 * MM))
    top = np.array([[0.0, 0.0, 0.005], [0.01, -0.02, 0.005]])
    H, ok = fit_hessians(plane.vertices, plane.vertex_normals, top, np.tile([0, 0, 1.0], (2, 1)),
                         5 * MM, +1.0)
    assert ok.all() and np.abs(H).max() < 1e-6


def test_a_coarse_mesh_has_no_fit_and_gives_the_default_torsion():
    box = trimesh.creation.box((0.1, 0.1, 0.1))  # 8 vertices: nothing within the fit radius
    p = np.array([[0.0, 0.0, 0.05]])
    n = np.array([[0.0, 0.0, 1.0]])
    _, ok = fit_hessians(box.vertices, box.vertex_normals, p, n, 3 * MM, +1.0)
    assert not ok.any()
    hand = _sphere(10 * MM).apply_translation([0, 0, 0.06])
    tau = contact_torsion_from_vertices(p, n, box.vertices, box.vertex_normals, p,
                                        [hand.vertices], [hand.vertex_normals])
    assert tau[0] == pytest.approx(mattress_torsion(20 * MM, 20 * MM), rel=1e-12)


def test_sphere_on_a_finely_meshed_plane_gives_the_sphere_radius():
    """Object: a sphere of radius R; hand: a flat, finely meshed pad touching it. The relative
    radii are R and R (the pad is flat), so the torsion is the mattress value at R."""
    R = 12 * MM
    s = _sphere(R)
    pad = trimesh.creation.box((0.03, 0.03, 0.004))
    pad = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(pad.vertices, pad.faces, 1 * MM))
    pad.apply_translation([0, 0, R + 0.002])  # its lower face touches the sphere's top
    p = np.array([[0.0, 0.0, R]])
    n = np.array([[0.0, 0.0, 1.0]])
    tau = contact_torsion_from_vertices(p, n, s.vertices, s.vertex_normals, p,
                                        [pad.vertices], [pad.vertex_normals])
    assert tau[0] == pytest.approx(mattress_torsion(R, R), rel=0.02)
    assert tau[0] < mattress_torsion(20 * MM, 20 * MM)


def test_relative_radii_add_curvatures_and_default_where_flat():
    h_obj = np.array([[[-1 / 0.02, 0], [0, 0.0]]])  # a cylinder of radius 20 mm along v
    h_hand = np.array([[[1 / 0.02, 0], [0, 0.0]]])  # the same seen from the hand
    r1, r2 = relative_radii(h_obj, h_hand, default=0.5)
    assert sorted([r1[0], r2[0]]) == pytest.approx([0.01, 0.5])


def _contacts(link, dist):
    n = len(link)
    pts = np.column_stack([np.arange(n) * MM, np.zeros(n), np.zeros(n)])
    return Contacts(np.zeros(n, np.int64), np.asarray(link), pts, np.tile([0, 0, 1.0], (n, 1)),
                    np.asarray(dist, dtype=np.float64), pts)


def test_graspit_model_keeps_one_contact_per_link_the_nearest():
    c = _contacts([3, 3, 3, 6, 6], [1e-4, -2e-5, 5e-5, 1.5e-4, 1e-4])
    g = graspit_contacts(c)
    assert g.link.tolist() == [3, 6]
    assert g.distance.tolist() == [-2e-5, 1e-4]
    assert np.isnan(g.torsion).all()
    m = select_contacts(c, "merged", merge_cell=0.0, max_per_link=2)
    assert np.bincount(m.link).max() == 2
    with pytest.raises(InputError, match="contact model"):
        select_contacts(c, "grasp-it")
    t = g.with_torsion([0.01, 0.02])
    assert t.select(np.array([1])).torsion.tolist() == [0.02]
    assert Contacts.concat([t, t], [0, 1]).torsion.tolist() == [0.01, 0.02, 0.01, 0.02]
    with pytest.raises(InputError, match="torsion"):
        g.with_torsion([0.01])


def test_graspit_model_agrees_with_graspit_on_the_flask(graspit_golden, graspit_ref):
    """At GraspIt!'s own final hand poses on its flask: one contact per link matches GraspIt!'s
    contact counts far more often than the merged model; torsion is GraspIt!'s for most."""
    from benchmarks.fidelity_contacts import compare

    new = compare("flask", graspit_golden, graspit_ref, "graspit", 2e-4, False)
    old = compare("flask", graspit_golden, graspit_ref, "merged", 2e-4, False)
    assert new["count"] >= 0.7 and old["count"] <= 0.2
    assert new["link_set"] >= 0.7
    assert new["torsion_within_5pct"] >= 0.85
    assert new["eps_fc"] >= old["eps_fc"] - 0.02
