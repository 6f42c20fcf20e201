"""The clearance protocol (``ddgc-bench clear``) on a tiny real dataset with the random method and
the real physics: the rules of an episode, resume, refusal of another configuration, the same
results whatever the worker count; and the protocol's pieces on their own."""

from __future__ import annotations

import hashlib
import json
from types import SimpleNamespace

import numpy as np
import pytest

from ddgc_bench.data import GenConfig, generate_dataset
from ddgc_bench.errors import DataError, InputError
from ddgc_bench.methods import register, unregister
from ddgc_bench.methods.random_approach import RandomApproach
from ddgc_bench.runner.clearance import (METHOD_ERROR, NO_FEASIBLE_GRASP, ClearConfig, attempt_budget,
                                         attempt_streams, choose_grasp, clear_benchmark, load_clear,
                                         load_episodes, plan_scenes, summarise_episodes)

N_GRASPS = 6


def _content(value):
    """``value`` without its wall-clock timings (keys ending in ``_s``): what equal runs share."""
    if isinstance(value, dict):
        return {k: _content(v) for k, v in value.items() if not k.endswith("_s")}
    if isinstance(value, list):
        return [_content(v) for v in value]
    return value


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    path = tmp_path_factory.mktemp("clear") / "ds"
    generate_dataset(path, GenConfig(object_set="household", levels=(1, 2), scenes_per_level=1, seed=2,
                                     image_size=48, scenes_per_shard=1, grasps=False))
    return path


def _config(dataset, **kw) -> ClearConfig:
    return ClearConfig(**{"method": "random", "data": str(dataset), "n_grasps": N_GRASPS, "n_timing": 2,
                          "levels": (1, 2), **kw})


@pytest.fixture(scope="module")
def finished(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("clear") / "c"
    cfg = _config(dataset)
    return out, cfg, clear_benchmark(out, cfg)


# --------------------------------------------------------------------------- the pieces

def test_budget_is_the_factor_times_the_objects_rounded_up():
    assert attempt_budget(2, 4) == 8 and attempt_budget(2.0, 1) == 2
    assert attempt_budget(1.5, 3) == 5 and attempt_budget(0.1, 1) == 1
    assert attempt_budget(0.7, 10) == 7  # 0.7 × 10 is 7.000000000000001 in floating point


def test_attempt_streams_depend_on_seed_scene_and_attempt_only():
    def draws(*key):
        return [np.random.default_rng(s).integers(1 << 30) for s in attempt_streams(*key)]

    assert draws(0, 3, 1, 4) == draws(0, 3, 1, 4) and len(draws(0, 3, 1, 4)) == 6
    assert len({tuple(draws(*k)) for k in [(0, 3, 1, 4), (1, 3, 1, 4), (0, 4, 1, 4), (0, 3, 2, 4)]}) == 4
    assert len(set(draws(0, 3, 1, 4))) == 6


def _scored(eps, free, rank=None):
    eps = np.asarray(eps, float)
    return {"scores": SimpleNamespace(epsilon=eps, collision_free=np.asarray(free, bool),
                                      rank=np.asarray(rank if rank is not None else np.argsort(-eps, kind="stable")))}


def test_the_chosen_grasp_is_the_collision_free_one_of_highest_epsilon():
    a = _scored([0.4, 0.1, -1.0], [False, True, True])
    b = _scored([0.2, 0.05], [True, True])
    assert choose_grasp([a, b]) == (1, 0)                      # 0.4 collides; 0.2 beats 0.1
    assert choose_grasp([a, {"failure": "boom"}]) == (0, 1)    # a failed request offers nothing
    assert choose_grasp([b, _scored([0.2], [True])]) == (0, 0)  # a tie: the earlier object
    assert choose_grasp([_scored([0.3, 0.3], [True, True], rank=[1, 0])]) == (0, 1)  # then the harness rank
    # without force closure, a collision-free grasp is still executed (ε −1 ranks last)
    assert choose_grasp([_scored([-1.0, 0.3], [True, False])]) == (0, 0)
    assert choose_grasp([_scored([0.3], [False]), {"failure": "x"}]) is None


def test_plan_scenes_takes_the_levels_asked_for():
    ds = SimpleNamespace(config=GenConfig(object_set="household", levels=(1, 2, 4), scenes_per_level=3),
                         indices=list(range(9)))
    assert plan_scenes(ds, (4,)) == [6, 7, 8]
    assert plan_scenes(ds, (1, 4), scenes_per_level=1) == [0, 6]
    assert plan_scenes(ds, (3,)) == []


def test_bad_configurations_are_one_line_errors(dataset, tmp_path):
    for kw, needle in [({"quality": "paper-code"}, "ranks grasps by ε"), ({"quality": "exactt"}, "did you mean"),
                       ({"budget_factor": 0}, "--budget-factor"), ({"levels": (0,)}, "--levels"),
                       ({"n_grasps": 0}, "--grasps"), ({"method": "randon"}, "did you mean 'random'")]:
        with pytest.raises(InputError, match=needle):
            clear_benchmark(tmp_path / "x", _config(dataset, **kw))
    with pytest.raises(DataError, match="no scenes of 4 objects"):
        clear_benchmark(tmp_path / "y", _config(dataset, levels=(4,)))
    with pytest.raises(DataError, match="no dataset there"):
        clear_benchmark(tmp_path / "z", _config(tmp_path / "nothing"))
    with pytest.raises(InputError, match="execution settings nosuch"):
        clear_benchmark(tmp_path / "w", _config(dataset, execution={"nosuch": 1}))
    assert not any((tmp_path / d).exists() for d in "xyzw")  # refused before anything was written


def test_re_rendering_reproduces_the_stored_images_and_drops_removed_objects(dataset):
    from ddgc_bench.data.build import scene_config_for
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.objects import get_object_set
    from ddgc_bench.scenes.generate import render_view, scene_view

    with open_dataset(dataset) as ds:
        scenes = [ds.scene(i, grasps=False) for i in ds.indices]
        cfg = scene_config_for(ds.config)
    objset = get_object_set("household")
    for sc in scenes:
        view = scene_view(objset, sc, cfg)
        assert view.looks_recovered
        rgb, depth, masks = render_view(view, range(len(sc.object_ids)), sc.world_T_object)
        assert np.array_equal(rgb, sc.rgb) and np.array_equal(depth, sc.depth) and np.array_equal(masks, sc.masks)
    sc = scenes[1]  # 2 objects: remove object 0
    _, _, masks = render_view(scene_view(objset, sc, cfg), [1], sc.world_T_object[1:])
    assert set(np.unique(masks)) <= {-2, -1, 0}
    assert np.all(masks[sc.masks == 1] == 0)  # object 1 is now object 0, seen at least where it was


# --------------------------------------------------------------------------- episodes (real physics)

def test_episodes_follow_the_protocol(finished, dataset):
    from ddgc_bench.sim.execution import FAILURES

    out, cfg, summary = finished
    assert summary.scenes_total == 2 and summary.scenes_done_now == 2
    doc = load_clear(out)
    assert doc["config"]["method"] == "random" and doc["config"]["execution"]["table_thickness"] > 0
    assert doc["dataset"]["object_set"] == "household" and doc["versions"]["numpy"]
    episodes = load_episodes(out)
    assert [(e["scene"], e["objects"], e["budget"]) for e in episodes] == [(0, 1, 2), (1, 2, 4)]
    for e in episodes:
        assert e["ok"] and 1 <= e["n_attempts"] <= e["budget"]
        remaining = list(range(e["objects"]))
        for i, a in enumerate(e["attempts"]):
            assert a["attempt"] == i and a["remaining"] == remaining
            assert a["observation"] == ("dataset" if len(remaining) == e["objects"] else "rendered")
            assert [r["object"] for r in a["requests"]] == remaining
            assert all(r["ok"] and r["n_grasps"] == N_GRASPS for r in a["requests"])
            assert a["success"] == (a["failure"] == "")
            assert a["failure"] in (*FAILURES, NO_FEASIBLE_GRASP, METHOD_ERROR)
            if a["executed"]:
                assert a["target"] in remaining and a["collision_free"]
                # the highest ε among the collision-free grasps of every remaining object
                assert a["epsilon"] == max(r["best_epsilon"] for r in a["requests"] if r["collision_free"])
                assert set(a["disturbed"]) <= set(remaining) - {a["target"]}
                assert len(a["execution"]["final_world_T_object"]) == len(remaining)
            else:
                assert a["failure"] == NO_FEASIBLE_GRASP and not any(r["collision_free"] for r in a["requests"])
            if a["success"]:
                remaining = [k for k in remaining if k != a["target"]]
        assert e["removed"] == [a["target"] for a in e["attempts"] if a["success"]]
        assert e["successes"] == len(e["removed"]) and e["cleared"] == (not remaining)
        assert e["clearance"] == pytest.approx(len(e["removed"]) / e["objects"])
        assert e["cleared"] or e["n_attempts"] == e["budget"]  # it stops only when empty or spent
    fig = summarise_episodes(episodes)
    attempts = [a for e in episodes for a in e["attempts"]]
    assert fig["attempts"] == len(attempts) and fig["objects"] == 3
    assert fig["clearance_rate"] == pytest.approx(np.mean([e["clearance"] for e in episodes]))
    assert fig["grasp_success_rate"] == pytest.approx(sum(a["success"] for a in attempts) / len(attempts))


def test_an_executed_attempt_is_the_physics_of_its_recorded_grasp(finished, dataset):
    """Replaying one recorded attempt with execute_grasp gives the recorded result: the protocol
    hands the physics the remaining objects, their poses, the target and the grasp it records."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.objects import get_object_set
    from ddgc_bench.runner.clearance import execution_config
    from ddgc_bench.sim.execution import execute_grasp

    out, cfg, _ = finished
    e = load_episodes(out)[1]
    a = next(a for a in e["attempts"] if a["executed"])
    with open_dataset(dataset) as ds:
        scene = ds.scene(e["scene"], grasps=False)
    objset = get_object_set("household")
    remaining = a["remaining"]
    seed = int(attempt_streams(cfg.seed, e["scene"], a["attempt"], e["objects"])[-1]
               .generate_state(1, dtype=np.uint32)[0])
    result = execute_grasp([objset.get(scene.object_ids[k]).mesh() for k in remaining],
                           scene.world_T_object[remaining], scene.table.height, a["target_index"],
                           np.asarray(a["grasp"]["world_T_hand"]), np.asarray(a["grasp"]["method_dofs"]),
                           config=execution_config(load_clear(out)["config"]["execution"]), seed=seed)
    assert (result.success, result.failure) == (a["success"], a["failure"])
    assert result.sim_steps == a["execution"]["sim_steps"]


def test_resume_keeps_finished_scenes_and_another_configuration_is_refused(finished, tmp_path):
    import shutil

    out, cfg, _ = finished
    before = {p.name: p.read_bytes() for p in out.glob("scene-*.json")}
    again = clear_benchmark(out, cfg)
    assert again.scenes_done_now == 0 and again.scenes_done_before == 2
    assert {p.name: p.read_bytes() for p in out.glob("scene-*.json")} == before
    with pytest.raises(InputError, match="another configuration.*n_grasps"):
        clear_benchmark(out, _config(cfg.data, n_grasps=N_GRASPS + 1))
    with pytest.raises(InputError, match="another configuration.*budget_factor"):
        clear_benchmark(out, _config(cfg.data, budget_factor=1.0))

    # interrupted after the first scene: clear.json lists only it as finished, the second file absent
    copy = tmp_path / "c"
    shutil.copytree(out, copy)
    doc = json.loads((copy / "clear.json").read_text())
    doc["scenes"][1]["sha256"] = None
    (copy / "clear.json").write_text(json.dumps(doc))
    (copy / doc["scenes"][1]["file"]).unlink()
    (copy / doc["scenes"][0]["file"]).write_bytes(before[doc["scenes"][0]["file"]])
    resumed = clear_benchmark(copy, cfg)
    assert resumed.scenes_done_now == 1 and resumed.scenes_done_before == 1
    assert (copy / doc["scenes"][0]["file"]).read_bytes() == before[doc["scenes"][0]["file"]]
    assert _content(load_episodes(copy)) == _content(load_episodes(out))

    # a corrupt scene file is redone, to the same episode
    (copy / doc["scenes"][0]["file"]).write_text("{garbage")
    assert clear_benchmark(copy, cfg).scenes_done_now == 1
    assert _content(load_episodes(copy)) == _content(load_episodes(out))
    sha = hashlib.sha256((copy / doc["scenes"][0]["file"]).read_bytes()).hexdigest()
    assert json.loads((copy / "clear.json").read_text())["scenes"][0]["sha256"] == sha


def test_a_moved_dataset_resumes_the_clearance_and_another_is_refused(finished, dataset, tmp_path):
    import shutil

    from ddgc_bench.runner.clearance import episode_placements

    out, cfg, _ = finished
    shutil.copytree(out, tmp_path / "c")
    shutil.copytree(dataset, tmp_path / "moved")
    doc = load_clear(tmp_path / "c")
    placed = episode_placements(tmp_path / "c", doc["scenes"])
    assert [(s, k) for s, k, _ in placed] == [(0, 0), (1, 0), (1, 1)]  # each scene's objects at the start
    again = clear_benchmark(tmp_path / "c", _config(tmp_path / "moved"))
    assert again.scenes_done_now == 0 and again.scenes_done_before == 2
    ds = load_clear(tmp_path / "c")["dataset"]
    assert ds["path"] == str(tmp_path / "moved") and ds["moves"][0]["from"] == str(dataset)
    from ddgc_bench.runner.verify import verify_results

    rep = verify_results(tmp_path / "c")  # ddgc-bench verify on the clear folder
    assert rep.ok and rep.kind == "clearance" and (rep.intact, rep.units) == (2, 2)
    assert rep.dataset == str(tmp_path / "moved")
    generate_dataset(tmp_path / "other", GenConfig(object_set="household", levels=(1, 2), scenes_per_level=1,
                                                   seed=3, image_size=48, scenes_per_shard=1, grasps=False))
    with pytest.raises(InputError, match="is another dataset"):
        clear_benchmark(tmp_path / "c", _config(tmp_path / "other"))


def test_the_same_seed_gives_the_same_episodes_with_two_workers(finished, tmp_path):
    from ddgc_bench.jobs.executors import make_executor

    out, cfg, _ = finished
    two = clear_benchmark(tmp_path / "w2", cfg, make_executor(2))
    assert two.scenes_done_now == 2
    assert _content(load_episodes(tmp_path / "w2")) == _content(load_episodes(out))


def test_a_locked_folder_is_refused(finished):
    from ddgc_bench.errors import LockError
    from ddgc_bench.lock import folder_lock

    out, cfg, _ = finished
    with folder_lock(out, "clear"), pytest.raises(LockError, match="in use by `ddgc-bench clear`"):
        clear_benchmark(out, cfg)


class _FailsOnFirst(RandomApproach):
    """Raises for the scene's first object; object-0-less scenes get random grasps."""

    name = "fails-first"

    def sample(self, scene, n, rng):
        if scene.object_ids[scene.target] == scene.object_ids[0] and len(scene.object_ids) > 1:
            raise RuntimeError("boom")
        return super().sample(scene, n, rng)


class _AlwaysFails(RandomApproach):
    name = "always-fails"

    def sample(self, scene, n, rng):
        raise RuntimeError("broken")


def test_a_failing_method_fails_its_requests_not_the_run(dataset, tmp_path):
    register("fails-first", f"{__name__}:_FailsOnFirst")
    register("always-fails", f"{__name__}:_AlwaysFails")
    try:
        clear_benchmark(tmp_path / "a", _config(dataset, method="fails-first", levels=(2,)))
        clear_benchmark(tmp_path / "b", _config(dataset, method="always-fails", levels=(1,)))
    finally:
        unregister("fails-first")
        unregister("always-fails")
    (e,) = load_episodes(tmp_path / "a")
    first = e["attempts"][0]
    assert not first["requests"][0]["ok"] and "RuntimeError: boom" in first["requests"][0]["failure"]
    assert first["requests"][1]["ok"] and (not first["executed"] or first["target"] == 1)
    (e,) = load_episodes(tmp_path / "b")
    assert e["ok"] and e["n_attempts"] == e["budget"] == 2 and e["clearance"] == 0
    assert all(a["failure"] == METHOD_ERROR and not a["executed"] for a in e["attempts"])
    assert all(a["time_n_timing_s"] is None for a in e["attempts"])


class _CountsCalls(RandomApproach):
    """Random grasps, counting the calls per grasp count asked for."""

    name = "counts-calls"
    calls: dict = {}

    def sample(self, scene, n, rng):
        _CountsCalls.calls[n] = _CountsCalls.calls.get(n, 0) + 1
        return super().sample(scene, n, rng)


def test_the_first_request_is_the_timed_one_when_it_asks_for_n_timing_grasps(dataset, tmp_path):
    register("counts-calls", f"{__name__}:_CountsCalls")
    try:
        _CountsCalls.calls = {}
        clear_benchmark(tmp_path / "same", _config(dataset, method="counts-calls", levels=(2,),
                                                   n_timing=N_GRASPS))
        same = dict(_CountsCalls.calls)
        _CountsCalls.calls = {}
        clear_benchmark(tmp_path / "other", _config(dataset, method="counts-calls", levels=(2,)))
        other = dict(_CountsCalls.calls)
    finally:
        unregister("counts-calls")
    (e,) = load_episodes(tmp_path / "same")
    requests = sum(len(a["requests"]) for a in e["attempts"])
    # one call per request (besides an untimed warm-up of 1 grasp once per process): no extra
    same.pop(1, None), other.pop(1, None)
    assert same == {N_GRASPS: requests}
    assert all(a["time_n_timing_s"] == a["requests"][0]["method_s"] for a in e["attempts"])
    (e,) = load_episodes(tmp_path / "other")
    assert other == {2: e["n_attempts"], N_GRASPS: sum(len(a["requests"]) for a in e["attempts"])}
    assert all(a["time_n_timing_s"] > 0 for a in e["attempts"])
