"""The compiled (numba) planner kernels against the numpy reference path."""

import math

import numpy as np
import pytest
import trimesh
from scipy import stats
from scipy.spatial import ConvexHull

pytest.importorskip("numba")

from ddgc_baselines.graspit import kernel_chain as KC  # noqa: E402
from ddgc_baselines.graspit import kernel_eval as KE  # noqa: E402
from ddgc_baselines.graspit.energy import Evaluator, SceneGeometry, force_points, hand_collider  # noqa: E402
from ddgc_baselines.graspit.planner import PlannerConfig, plan  # noqa: E402
from ddgc_baselines.graspit.schedule import ANNEAL_DEFAULT, ingber_cdf  # noqa: E402
from ddgc_baselines.graspit.state import AXIS_ANGLE  # noqa: E402
from ddgc_bench.hand.virtual_contacts import MU  # noqa: E402
from ddgc_bench.geometry.fields import GridDistanceField, PlaneField, TransformedField
from ddgc_bench.geometry.fields import UnionField  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    """A box target, a second box beside it and the table; the search frame is turned 0.3 rad
    about z (non-identity grid transforms)."""
    mesh = trimesh.creation.box((0.06, 0.08, 0.10))
    field = GridDistanceField.from_mesh(mesh, 40)
    W = np.eye(4)
    W[2, 3] = 0.05
    W2 = np.eye(4)
    W2[:3, 3] = [0.10, 0.03, 0.05]
    obst = UnionField([PlaneField(0.0), TransformedField(field, W2)])
    ref = trimesh.transformations.rotation_matrix(0.3, [0, 0, 1])
    ref[:3, 3] = W[:3, 3]
    return mesh, field, obst, W, SceneGeometry(field, obst, W, ref)


def _packed(scene_geo):
    ev = Evaluator(scene_geo, "guided_potential_quality", hand_collider())
    return ev, KE.pack(scene_geo, ev.collider, ev.vc_link, ev.vc_loc, ev.vc_normal, MU)


def test_kernel_evaluation_equals_reference(scene):
    mesh, field, obst, W, sg = scene
    ev, (fk, col, geo, vc) = _packed(sg)
    rng = np.random.default_rng(3)
    sp = AXIS_ANGLE
    x = sp.lower + rng.random((600, 8)) * (sp.upper - sp.lower)
    x[:, :3] *= 0.4
    # near-grasp states: perturbations of a short run's best states (force closure likely)
    r = plan(field, obst, W, n_chains=2, steps=31500, rng=np.random.default_rng(1),
             world_T_reference=sg.world_T_object, max_radius=0.07)
    near = np.repeat(r.states, 30, axis=0)
    near = near + rng.normal(size=near.shape) * np.array([1e-3] * 3 + [1e-2] * 3 + [3e-2] * 2)
    near = np.clip(near, sp.lower, sp.upper)
    X = np.concatenate([x, near])
    ws = KE.workspace()
    for energy in KE.ENERGY_CODES:
        ev.energy = energy
        L, E, G = ev.evaluate(X)
        legal, en, gq = KC.evaluate_batch(X, KE.ENERGY_CODES[energy], fk, col, geo, vc, ws)
        assert (legal == L).all()
        assert 0.2 < L.mean() < 0.9
        np.testing.assert_allclose(en[L], E[L], rtol=1e-9, atol=1e-7)
        assert np.isnan(en[~L]).all()
        np.testing.assert_allclose(gq, G, atol=1e-7)
        if energy != "contact":
            assert (G > 0).sum() >= 50  # the hull path is exercised


def test_hull_kernel_matches_qhull():
    rng = np.random.default_rng(0)
    ws = KE.workspace()
    P = ws[2]
    checked = 0
    for trial in range(300):
        k = int(rng.integers(3, 17))
        n = rng.normal(size=(1, k, 3))
        if trial % 3 == 0:  # nearly planar sets of contacts (degenerate-ish)
            n[..., 2] *= 0.05
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        sf = np.where(rng.random((1, k)) < 0.8, rng.uniform(0.25, 2.0, (1, k)), 0.0)
        F = force_points(n, sf)[0].reshape(k, 8, 3)[sf[0] > 0].reshape(-1, 3)
        if len(F) < 4:
            continue
        P[:len(F)] = F
        eps, ok = KE.hull_epsilon_robust(P, len(F), ws)
        assert ok
        try:
            h = ConvexHull(F, qhull_options="Qt")
            ref = float((-h.equations[:, 3]).min())
            ref = ref if ref > 1e-9 else -1.0
        except Exception:  # noqa: BLE001 - flat input
            ref = -1.0
        assert eps == pytest.approx(ref, abs=1e-9)
        checked += ref > 0
    assert checked > 30


def test_rng_and_neighbour_distribution():
    s = np.random.SeedSequence(5).generate_state(4, np.uint64)
    a = KC.uniforms(s.copy(), 50_000)
    assert (a >= 0).all() and (a < 1).all()
    assert stats.kstest(a, "uniform").pvalue > 0.01
    np.testing.assert_array_equal(a, KC.uniforms(s.copy(), 50_000))  # deterministic
    T = float(ANNEAL_DEFAULT.neighbour_temperature(30000))
    sp = AXIS_ANGLE
    x = np.array([0.0, 0.0, 0.05, 1.5, 0.0, 1.5, 0.0, 0.0])
    out = np.empty(8)
    ys = np.empty((4000, 8))
    st = s.copy()
    for i in range(len(ys)):
        KC.neighbour(x, T, sp.lower, sp.upper, sp.jump, sp.circular, st, out)
        ys[i] = (out - x) / sp.jump
    assert stats.kstest(ys.ravel(), lambda v: ingber_cdf(v, T)).pvalue > 0.01
    # at a bound: never outside (redraws), phi wraps
    x2 = np.array([0.24, 0.0, 0.34, 0.01, 3.1, 3.1, 3.9, -3.9])
    T2 = 0.5
    outs = np.empty((2000, 8))
    for i in range(len(outs)):
        KC.neighbour(x2, T2, sp.lower, sp.upper, sp.jump, sp.circular, st, out)
        outs[i] = out
    assert ((outs >= sp.lower) & (outs <= sp.upper)).all()
    assert (outs[:, 4] < 0).any()


def test_kernel_run_schedule_statistics_match_reference(scene):
    mesh, field, obst, W, sg = scene
    kw = dict(n_chains=3, steps=32000, max_radius=0.07)
    k = plan(field, obst, W, rng=np.random.default_rng(2), config=PlannerConfig(backend="numba"), **kw)
    r = plan(field, obst, W, rng=np.random.default_rng(2), config=PlannerConfig(backend="numpy", block=1), **kw)
    for res in (k, r):
        assert res.stats["steps_counted"] == 3 * 2000 and res.stats["stuck_chains"] == 0
    jump_k = k.stats["jumps"] / k.stats["steps_counted"]
    jump_r = r.stats["jumps"] / r.stats["steps_counted"]
    ill_k = k.stats["illegal"] / k.stats["tries"]
    ill_r = r.stats["illegal"] / r.stats["tries"]
    assert abs(jump_k - jump_r) < 0.15 and abs(ill_k - ill_r) < 0.15
    assert k.stats["hull_failures"] == 0 and k.stats["backend"] == "numba"
    # every listed state is legal with the reported energy under the reference evaluator
    legal, E, _ = Evaluator(SceneGeometry(field, obst, W), "guided_potential_quality").evaluate(k.states)
    assert legal.all()
    np.testing.assert_allclose(E, k.energy, rtol=1e-9, atol=1e-7)
    assert k.energy[0] < 0 and r.energy[0] < 5.0


def test_kernel_chains_independent_of_batch(scene):
    mesh, field, obst, W, _ = scene
    kw = dict(steps=31000, max_radius=0.07, energy="contact")
    a = plan(field, obst, W, n_chains=2, rng=np.random.default_rng(4), **kw)
    b = plan(field, obst, W, n_chains=3, rng=np.random.default_rng(4), config=PlannerConfig(threads=1), **kw)
    for c in (0, 1):
        np.testing.assert_array_equal(a.states[a.chain == c], b.states[b.chain == c])
    assert math.isfinite(b.energy[b.chain == 2][0])


def test_chains_take_one_thread_inside_a_work_unit(scene, monkeypatch):
    """The one-thread rule: inside a harness work unit the chains run on one thread (0 =
    thread_budget()), outside on one per CPU, and an explicit ``threads`` still wins; the
    planned states are the same whatever the count."""
    from ddgc_bench.jobs import executors

    monkeypatch.setattr(executors.os, "sched_getaffinity", lambda pid: {0, 1, 2}, raising=False)
    mesh, field, obst, W, _ = scene
    kw = dict(steps=30500, max_radius=0.07, energy="contact", n_chains=3)
    outside = plan(field, obst, W, rng=np.random.default_rng(2), **kw)
    inside = executors.run_unit(lambda _: plan(field, obst, W, rng=np.random.default_rng(2), **kw), None)
    forced = executors.run_unit(lambda _: plan(field, obst, W, rng=np.random.default_rng(2),
                                               config=PlannerConfig(threads=2), **kw), None)
    assert (outside.stats["threads"], inside.stats["threads"], forced.stats["threads"]) == (3, 1, 2)
    for other in (inside, forced):
        np.testing.assert_array_equal(outside.states, other.states)
