"""Best list, legality and short planning runs of the GraspIt! SA planner."""

import numpy as np
import pytest
import trimesh

from ddgc_baselines.graspit.energy import Evaluator, SceneGeometry, hand_collider
from ddgc_baselines.graspit.method import GraspItMethod
from ddgc_baselines.graspit.planner import BestList, PlannerConfig, plan
from ddgc_baselines.graspit.state import AXIS_ANGLE, state_to_dofs, state_to_world
from ddgc_bench.geometry.fields import GridDistanceField, PlaneField
from ddgc_bench.hand.kinematics import posed_points
from ddgc_bench.sim.hand_points import hand_points


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.06, 0.08, 0.10))
    W = np.eye(4)
    W[2, 3] = 0.05
    return mesh, GridDistanceField.from_mesh(mesh, 40), W


def test_best_list_uniqueness():
    bl = BestList(1, 3, max_radius=0.1, unique_distance=0.2)
    s = lambda x: np.array([[x, 0, 0.1, 0, 0, 0, 0, 0]])  # noqa: E731
    c = np.array([0])
    bl.offer(c, s(0.0), np.array([5.0]), np.array([-1.0]))
    bl.offer(c, s(0.01), np.array([6.0]), np.array([-1.0]))  # within 0.2 and worse: dropped
    assert np.isfinite(bl.energy).sum() == 1
    bl.offer(c, s(0.01), np.array([4.0]), np.array([-1.0]))  # within 0.2 and better: replaces
    assert np.isfinite(bl.energy).sum() == 1 and bl.energy.min() == 4.0
    for x, e in ((0.05, 3.0), (0.1, 2.0), (0.15, 1.0), (0.2, 7.0)):
        bl.offer(c, s(x), np.array([e]), np.array([-1.0]))
    st, en, _, _ = bl.sorted()
    assert en.tolist() == [1.0, 2.0, 3.0]  # full list of 3; 4.0 pushed out, 7.0 never entered
    bl.offer(c, s(0.3), np.array([1e6]), np.array([-1.0]))
    assert bl.sorted()[1].tolist() == [1.0, 2.0, 3.0]


def _box_sd(p, half):
    q = np.abs(p) - half
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)


def test_collider_agrees_with_exact_points(box, rng):
    _, field, W = box
    scene = SceneGeometry(field, PlaneField(0.0), W)
    ev = Evaluator(scene, "contact", hand_collider(3e-3))
    sp = AXIS_ANGLE
    x = sp.lower + rng.random((150, 8)) * (sp.upper - sp.lower)
    x[:, :3] *= 0.5
    got = ev.collider.collides(ev.link_poses(x), scene)
    pts, _ = posed_points(state_to_world(x, W), state_to_dofs(x), hand_points(3e-3).link_points(),
                          validate=False)
    sd = np.minimum(_box_sd(pts - W[:3, 3], np.array([0.03, 0.04, 0.05])), pts[..., 2])
    truth = (sd < 0).any(axis=1)
    assert 0.1 < truth.mean() < 0.9
    bad = got != truth  # the grid rounds edges by < 1/3 cell: only grazing cases may differ
    assert bad.mean() < 0.05
    assert (sd.min(axis=1)[bad] > -3e-3).all()


def test_short_run_finds_legal_improving_states(box):
    mesh, field, W = box
    r = plan(field, PlaneField(0.0), W, n_chains=3, steps=32000, rng=np.random.default_rng(5),
             config=PlannerConfig(block=8), max_radius=float(np.linalg.norm(mesh.vertices, axis=1).max()))
    assert r.stats["steps_counted"] == 3 * 2000 and r.stats["stuck_chains"] == 0
    assert len(r.energy) >= 10 and np.all(np.diff(r.energy) >= 0)
    assert r.energy[0] < 0  # potential force closure reached (guided energy = -epsilon)
    scene = SceneGeometry(field, PlaneField(0.0), W)
    legal, E, _ = Evaluator(scene, "guided_potential_quality").evaluate(r.states)
    assert legal.all()
    np.testing.assert_allclose(E, r.energy)
    assert r.world_T_hand.shape == (len(r.energy), 4, 4) and r.dofs.shape == (len(r.energy), 4)


def test_contact_energy_decreases_and_determinism(box):
    _, field, W = box
    kw = dict(n_chains=2, steps=31000, energy="contact")
    a = plan(field, PlaneField(0.0), W, rng=np.random.default_rng(11), **kw)
    b = plan(field, PlaneField(0.0), W, rng=np.random.default_rng(11), **kw)
    np.testing.assert_array_equal(a.states, b.states)
    assert a.energy[0] < 60.0  # from ~350 mm away at the reset state to near the surface


def test_method_sample_contract(box):
    mesh, _, W = box
    m = GraspItMethod(steps=31000, chains=2)
    out = m.plan_grasps({"objects": [mesh], "world_T_object": W[None], "table_height": 0.0}, 0, 5,
                   np.random.default_rng(0))
    assert m.name == "graspit"
    assert out["world_T_hand"].shape[1:] == (4, 4) and out["dofs"].shape[1] == 4
    assert 1 <= len(out["dofs"]) <= 5 and np.all(np.diff(out["info"]["energy"]) >= 0)
    with pytest.raises(Exception, match="target_index"):
        m.plan_grasps({"objects": [mesh], "world_T_object": W[None]}, 3, 5)
