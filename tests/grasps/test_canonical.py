"""Canonical grasps: sizes, stored parameters, geometry of the start poses, cache hit / miss."""

import numpy as np
import pytest
import trimesh

from ddgc_bench.grasps.canonical import (CanonicalParams, canonical_cache_path, fibonacci_sphere,
                                         load_or_generate)
from ddgc_bench.geometry.fields import MeshDistanceField

PARAMS = CanonicalParams(n_directions=8, n_rolls=2, sdf_resolution=32)


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box((0.05, 0.07, 0.09))


@pytest.fixture(scope="module")
def generated(box):
    return load_or_generate(box, PARAMS)


def test_fibonacci_sphere_is_uniform():
    u = fibonacci_sphere(64)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
    assert np.linalg.norm(u.mean(axis=0)) < 0.02


def test_sizes_and_params(generated, box):
    gs, hit = generated
    assert not hit
    assert len(gs) == PARAMS.n_candidates == 8 * 2 * 2 * 3
    assert CanonicalParams().n_candidates == 3072
    assert gs.frame == "object"
    assert sorted(set(gs.standoff.round(6))) == [0.02, 0.08]
    np.testing.assert_allclose(sorted(set(gs.spread.round(6))), [0, 0.785398, 1.570796], atol=1e-6)
    assert len(set(gs.roll.round(6))) == 2
    np.testing.assert_array_equal(gs.dofs[:, 0], gs.spread)
    assert gs.meta["params"]["n_directions"] == 8 and gs.meta["content_key"]
    # palm +z is the stored approach and points at the centre of mass
    np.testing.assert_allclose(gs.poses[:, :3, 2], gs.approach, atol=1e-12)
    to_c = box.center_mass - gs.poses[:, :3, 3]
    assert (np.einsum("ij,ij->i", to_c / np.linalg.norm(to_c, axis=1, keepdims=True), gs.approach) > 0.999).all()
    # the palm origin is `standoff` from the surface along the approach (first hit of the ray)
    sd = MeshDistanceField(box).signed_distance(gs.poses[:, :3, 3])
    assert (sd <= gs.standoff + 1e-9).all() and (sd > 0).all()
    assert gs.extra["n_contacts"].shape == (len(gs),)
    assert (gs.epsilon > 0).any()  # some force-closure grasps on a box
    assert np.all((gs.epsilon == -1) | (gs.epsilon > 0))
    np.testing.assert_array_equal(gs.collision_free, ~gs.extra["start_collision"])


def test_cache_hit_then_miss_after_mesh_change(generated, box):
    gs, _ = generated
    path = canonical_cache_path(box, PARAMS)
    assert path.is_file()
    again, hit = load_or_generate(box, PARAMS)
    assert hit
    np.testing.assert_array_equal(again.epsilon, gs.epsilon)
    np.testing.assert_array_equal(again.joints, gs.joints)
    changed = box.copy()
    changed.vertices[0] += [0.0, 0.0, 0.001]
    assert canonical_cache_path(changed, PARAMS) != path
    small = CanonicalParams(n_directions=2, n_rolls=1, standoffs=(0.02,), spreads=(0.0,), sdf_resolution=32)
    _, hit1 = load_or_generate(changed, small)
    _, hit2 = load_or_generate(changed, small)
    assert (hit1, hit2) == (False, True)
    assert canonical_cache_path(changed, small) != canonical_cache_path(box, small)


def test_start_collision_candidates_score_minus_one():
    """A cup's opening lets the ray reach the inner bottom, so some palms start inside the walls."""
    outer = trimesh.creation.cylinder(radius=0.04, height=0.08, sections=32)
    inner = trimesh.creation.cylinder(radius=0.034, height=0.08, sections=32)
    inner.apply_translation((0, 0, 0.01))
    cup = outer.difference(inner, engine="manifold")
    cup.apply_translation(-cup.center_mass)
    gs, _ = load_or_generate(cup, CanonicalParams(n_directions=16, n_rolls=2, sdf_resolution=40))
    start = gs.extra["start_collision"]
    assert start.any()
    assert (gs.epsilon[start] == -1).all() and (gs.volume[start] == 0).all()
    assert set(gs.extra["reason"][start]) == {"start_collision"}
    assert (gs.epsilon[~start] > 0).any()
