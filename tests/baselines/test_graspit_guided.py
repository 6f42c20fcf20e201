"""GraspIt!'s GuidedPlanner stage (the ``graspit`` method's strong configuration)."""

from dataclasses import replace

import numpy as np
import pytest
import trimesh

from ddgc_baselines.graspit.eigengrasps import dofs_to_amplitudes
from ddgc_baselines.graspit.energy import Evaluator, SceneGeometry
from ddgc_baselines.graspit.guided import ChildConfig, StrictAutoGraspEnergy, child_seeds, refine_children
from ddgc_baselines.graspit.method import GraspItMethod
from ddgc_baselines.graspit.schedule import ANNEAL_STRICT, biased_neighbours, ingber_w, ingber_y
from ddgc_baselines.graspit.state import AXIS_ANGLE, state_to_dofs, state_to_transform, transform_to_state
from ddgc_bench.geometry.fields import GridDistanceField, PlaneField, TransformedField
from ddgc_bench.hand.kinematics import forward_kinematics
from ddgc_bench.methods.conformance import check_method
from ddgc_bench.metrics import evaluate_grasps
from ddgc_bench.metrics.scene import object_geometry
from ddgc_bench.sim.autograsp import link_min_distance
from ddgc_bench.sim.hand_points import hand_points

BOX = (0.06, 0.08, 0.10)


def test_ingber_w_inverts_ingber_y(rng):
    u = rng.random(200)
    for T in (10.0, 0.3, 1e-3):
        np.testing.assert_allclose(ingber_w(ingber_y(u, T), T), 2 * u - 1, atol=1e-9)


def test_biased_neighbours_certain_reach_the_target(rng):
    sp = AXIS_ANGLE
    x = (sp.lower + sp.upper) / 2 + 0.0
    target = x + 0.5 * sp.jump * np.array([1, -1, 0.3, -0.2, 0.9, 0.1, -0.7, 0.4])
    out = biased_neighbours(x[None], target[None], np.array([0.05]), 1.0, rng)
    np.testing.assert_allclose(out[0], target, atol=1e-9)


def test_biased_neighbours_lean_toward_the_target_and_stay_in_range(rng):
    sp = AXIS_ANGLE
    x = np.tile((sp.lower + sp.upper) / 2, (4000, 1))
    target = x + np.array([1, -1, 1, -1, 1, -1, 1, -1]) * 0.8 * sp.jump
    out = biased_neighbours(x, target, np.full(len(x), 0.5), np.array([0.65] * 6 + [0.5] * 2), rng)
    step = (out - x).mean(axis=0) * np.sign(target[0] - x[0])
    assert (step > 0).all()
    assert ((out >= sp.lower) & (out <= sp.upper)).all()
    wide = biased_neighbours(x, target, np.full(len(x), 0.5), 0.0, rng)
    assert (np.abs(wide - target).mean(axis=0) > np.abs(out - target).mean(axis=0)).all()


def test_child_seeds_threshold_and_uniqueness():
    s = np.zeros((5, 8))
    s[:, 2] = [0.10, 0.101, 0.30, 0.50, 0.70]  # state 1 lies within 0.3 of state 0
    energy = np.array([-0.5, -0.45, -0.4, -0.05, -0.3])
    keep = child_seeds(s, energy, max_radius=0.1)
    assert keep.tolist() == [0, 2, 4]  # -0.05 is not below -0.1; 1 is a near copy of 0
    assert child_seeds(s, energy, 0.1, limit=2).tolist() == [0, 2]
    assert len(child_seeds(s, np.full(5, 3.0), 0.1)) == 0


@pytest.fixture(scope="module")
def box_scene():
    """A box held in the air (no table: the open fingers would reach it before the box's sides)."""
    mesh = trimesh.creation.box(BOX)
    W = np.eye(4)
    W[2, 3] = BOX[2] / 2
    geo = object_geometry(mesh)
    scene = SceneGeometry(GridDistanceField.from_mesh(mesh, 40), None, W)
    ev = Evaluator(scene, "contact")
    obstacles = []
    strict = StrictAutoGraspEnergy(lambda x: ev.evaluate(x)[0], np.eye(4), geo, obstacles)
    return mesh, W, geo, obstacles, strict


def _above(gap: float, spread: float = 0.0) -> np.ndarray:
    """A state with the open hand's palm ``gap`` above the box top, approaching straight down."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # palm +z points down
    T[2, 3] = BOX[2] / 2 + gap
    return transform_to_state(T[None], dofs_to_amplitudes(np.array([[spread, 0.0, 0.0, 0.0]])))


def test_strict_energy_approaches_closes_and_matches_the_harness(box_scene):
    _, _, geo, obstacles, strict = box_scene
    x = np.concatenate([_above(0.015), _above(0.060)])
    energy, moved, eps = strict(x)
    links = state_to_transform(moved)[:, None] @ forward_kinematics(state_to_dofs(moved))
    palm = link_min_distance(links, geo.field, hand_points(), band=0.1, links=[0])[:, 0]
    assert moved[0, 2] < x[0, 2] - 0.002 and 0 < palm[0] <= 0.0025  # slid down to palm contact
    np.testing.assert_array_equal(moved[1], x[1])  # nothing within 30 mm: pose restored
    ev = evaluate_grasps(state_to_transform(moved), state_to_dofs(moved), geo, obstacles,
                         closing="from_dofs", volume=True)
    e2, vol = ev.epsilon, ev.volume
    expect = -(30 * vol + 100 * np.maximum(e2, 0))
    np.testing.assert_allclose(energy, np.where(expect == 0, 1e8, expect))
    np.testing.assert_array_equal(eps, e2)
    assert energy[0] < 0 < eps[0]  # the palm on the top and fingers closed around the box: force closure


def test_refine_children_keeps_each_childs_best(box_scene, rng):
    _, _, geo, obstacles, strict = box_scene
    seeds = np.concatenate([_above(0.02), _above(0.03, spread=1.0)])
    out = refine_children(seeds, strict, rng, ChildConfig(steps=12))
    assert out["states"].shape == (2, 8) and out["energy"].shape == (2,)
    assert out["stats"]["evaluations"] >= 2 * 12 and out["stats"]["final_step"] == [12, 12]
    assert (out["energy"] < 0).any()
    # each best state is kept as evaluated (after its approach): closing it again gives its energy
    x = out["states"]
    ev = evaluate_grasps(state_to_transform(x), state_to_dofs(x), geo, obstacles, closing="from_dofs",
                         volume=True)
    eps, vol = ev.epsilon, ev.volume
    expect = -(30 * vol + 100 * np.maximum(eps, 0))
    np.testing.assert_allclose(out["energy"], np.where(expect == 0, 1e8, expect))


def test_children_start_their_counter_at_k0(box_scene, rng):
    *_, strict = box_scene
    cfg = ChildConfig(steps=73, params=replace(ANNEAL_STRICT, k0=70))
    out = refine_children(np.concatenate([_above(0.02), _above(0.02, spread=0.5)]), strict, rng, cfg)
    assert out["stats"]["evaluations"] == 2 * 3 and out["stats"]["final_step"] == [73, 73]


def test_strong_method_returns_child_grasps_the_harness_scores_alike():
    mesh = trimesh.creation.box(BOX)
    W = np.eye(4)
    W[2, 3] = BOX[2] / 2
    m = GraspItMethod(steps=32000, chains=2, strong=True, child_steps=4)
    out = m.plan_grasps({"objects": [mesh], "world_T_object": W[None], "table_height": 0.0}, 0, 4,
                        np.random.default_rng(2))
    k = out["info"]["stats"]["children"]
    assert 1 <= k <= 4 and len(out["dofs"]) <= 4
    assert out["info"]["stats"]["child_start"] == 70 and out["info"]["stats"]["child_evaluations"] == 4 * k
    geo = object_geometry(mesh)
    obstacles = [TransformedField(PlaneField(0.0), np.linalg.inv(W))]
    ev = evaluate_grasps(np.linalg.inv(W)[None] @ out["world_T_hand"][:k], out["dofs"][:k], geo, obstacles,
                         closing="from_dofs", volume=True)
    eps, vol = ev.epsilon, ev.volume
    expect = -(30 * vol + 100 * np.maximum(eps, 0))
    np.testing.assert_allclose(out["info"]["energy"][:k], np.where(expect == 0, 1e8, expect), rtol=1e-9)


def test_strong_configuration_passes_conformance():
    opts = dict(GraspItMethod.conformance_options, strong=True)
    assert check_method("graspit", options=opts) == []

