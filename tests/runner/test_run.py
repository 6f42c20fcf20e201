"""The benchmark runner and the harness scoring, on a tiny real dataset with the random method."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ddgc_bench.data import GenConfig, generate_dataset
from ddgc_bench.errors import DataError, InputError
from ddgc_bench.methods import MethodOutput, register, unregister
from ddgc_bench.methods.random_approach import RandomApproach
from ddgc_bench.runner.run import RunConfig, aggregate, load_records, run_benchmark


def _content(records):
    """Records without the wall-clock timings (they differ between equal runs)."""
    return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in records]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    path = tmp_path_factory.mktemp("runner") / "ds"
    cfg = GenConfig(object_set="household", levels=(1, 2), scenes_per_level=1, seed=2,
                    image_size=48, scenes_per_shard=1, grasps=False)
    generate_dataset(path, cfg)
    return path


@pytest.fixture(scope="module")
def finished(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("runner") / "run"
    cfg = RunConfig(method="random", data=str(dataset), n_grasps=12, n_timing=3, top_k=4,
                    targets_per_shard=2)
    return out, cfg, run_benchmark(out, cfg)


def test_records_cover_every_target_and_match_a_direct_computation(finished):
    out, cfg, summary = finished
    assert summary.n_targets == 3 and summary.shards_done_now == 2 and not summary.failures
    records = load_records(out)
    assert [(r["scene"], r["target"]) for r in records] == [(0, 0), (1, 0), (1, 1)]
    for r in records:
        eps, free = np.array(r["epsilon"]), np.array(r["collision_free"])
        assert len(eps) == len(free) == len(r["spread"]) == 12
        score = np.where(free & (eps > 0), eps, 0.0)
        best = np.sort(score)[::-1][:4]
        assert r["top_k_epsilon"] == pytest.approx(best.mean())
        assert r["fraction_collision_free"] == pytest.approx(free.mean())
        assert r["time_n_grasps_s"] >= 0 and r["top_k_interpenetration_all_cm3"] >= 0
        pen = r["top_k_interpenetration_cm3"]  # over the usable grasps of the top k only
        assert (pen is None) == (best.max() <= 0) and (pen is None or pen >= 0)
        assert np.all((eps == -1) | (eps > 0))
        assert all(0 <= s <= np.pi / 2 + 1e-9 for s in r["spread"])
    agg = aggregate(records)
    assert agg["ok"] == 3 and agg["top_k_epsilon"] == pytest.approx(np.mean([r["top_k_epsilon"] for r in records]))
    doc = json.loads((out / "run.json").read_text())
    assert doc["config"]["method"] == "random" and doc["versions"]["numpy"]
    assert doc["dataset"]["object_set"] == "household" and "git_commit" in doc
    (sitting,) = doc["sittings"]  # its wall time, the shards it made, where they ran
    assert sitting["units"] == 2 and sitting["on"] == "1 process (this one)" and sitting["seconds"] >= 0


def test_resume_redoes_nothing_and_mismatch_is_refused(finished):
    out, cfg, _ = finished
    before = {p.name: p.read_bytes() for p in out.glob("targets-*.json")}
    again = run_benchmark(out, cfg)
    assert again.shards_done_now == 0 and again.shards_done_before == 2
    assert {p.name: p.read_bytes() for p in out.glob("targets-*.json")} == before
    assert len(json.loads((out / "run.json").read_text())["sittings"]) == 1  # nothing to do: none added
    with pytest.raises(InputError, match="another configuration"):
        run_benchmark(out, RunConfig(method="random", data=cfg.data, n_grasps=5))


def test_corrupt_shard_is_recomputed(finished, tmp_path):
    out, cfg, _ = finished
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    (copy / "targets-00001.json").write_text("{garbage")
    again = run_benchmark(copy, cfg)
    assert again.shards_done_now == 1
    assert _content(load_records(copy)) == _content(load_records(out))


class _Failing(RandomApproach):
    name = "failing"

    def sample(self, scene, n, rng):
        if scene.target == 1:
            raise RuntimeError("boom")
        if scene.scene_index == 0:
            return MethodOutput(np.zeros((n, 4, 4)), np.zeros((n, 4)))  # malformed: not rigid
        return super().sample(scene, n, rng)


def test_failing_method_is_recorded_and_the_run_goes_on(dataset, tmp_path):
    register("failing", f"{__name__}:_Failing")
    try:
        s = run_benchmark(tmp_path / "r", RunConfig(method="failing", data=str(dataset), n_grasps=4))
    finally:
        unregister("failing")
    assert s.n_targets == 3 and len(s.failures) == 2
    reasons = sorted(f["failure"] for f in s.failures)
    assert "RuntimeError: boom" in reasons[0] and "non-rigid" in reasons[1]
    assert sum(r["ok"] for r in load_records(tmp_path / "r")) == 1


_PASSING_CAUSE = {"present": True}


class _FailsWhileTheCauseLasts(RandomApproach):
    name = "fails-for-a-while"

    def sample(self, scene, n, rng):
        if _PASSING_CAUSE["present"] and scene.target == 1:
            raise RuntimeError("no compiled object yet")
        return super().sample(scene, n, rng)


def test_retry_failed_runs_again_only_the_shards_with_a_failed_target(dataset, finished, tmp_path):
    out, cfg, _ = finished
    cfg = dataclasses.replace(cfg, method="fails-for-a-while")
    register("fails-for-a-while", f"{__name__}:_FailsWhileTheCauseLasts")
    _PASSING_CAUSE["present"] = True
    try:
        first = run_benchmark(tmp_path / "r", cfg)
        _PASSING_CAUSE["present"] = False
        kept = {f.name: f.read_bytes() for f in (tmp_path / "r").glob("targets-*.json")}
        plain = run_benchmark(tmp_path / "r", cfg)  # a plain resume keeps the failure
        retried = run_benchmark(tmp_path / "r", cfg, retry_failed=True)
    finally:
        unregister("fails-for-a-while")
    assert [(f["scene"], f["target"]) for f in first.failures] == [(1, 1)]
    assert plain.shards_done_now == 0 and len(plain.failures) == 1
    assert retried.shards_done_now == 1 and retried.failures == []
    failed_shard = "targets-00001.json"  # target (1, 1)
    for name, data in kept.items():
        assert ((tmp_path / "r" / name).read_bytes() == data) == (name != failed_shard)
    assert _content(load_records(tmp_path / "r")) == _content(load_records(out))


def test_bad_input(dataset, tmp_path):
    with pytest.raises(InputError, match="did you mean 'random'"):
        run_benchmark(tmp_path / "x", RunConfig(method="randon", data=str(dataset)))
    with pytest.raises(DataError):
        run_benchmark(tmp_path / "y", RunConfig(method="random", data=str(tmp_path / "nothing")))
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "run.json").write_text('{"schema": "something-else"}')
    with pytest.raises(DataError, match="not a ddgc-bench run"):
        run_benchmark(tmp_path / "foreign", RunConfig(method="random", data=str(dataset)))


@pytest.mark.slow
def test_sigkill_mid_run_then_rerun_redoes_only_unfinished_targets(dataset, finished, tmp_path):
    """kill -9 a `ddgc-bench run` after its first shard, rerun: shard 0 is kept, the rest made."""
    import signal
    import time

    from tests.cli._util import WAIT_S, cli_process

    out = tmp_path / "killed"
    argv = ["run", "--method", "random", "--data", str(dataset), "--grasps", "12", "--top-k", "4",
            "--targets-per-shard", "1", "--out", str(out)]
    proc = cli_process(argv)
    deadline = time.monotonic() + WAIT_S
    first = None
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            shards = json.loads((out / "run.json").read_text())["shards"]
        except (OSError, ValueError, KeyError):
            shards = []
        if shards and shards[0].get("sha256") and not all(s.get("sha256") for s in shards):
            proc.send_signal(signal.SIGKILL)
            first = (out / "targets-00000.json").read_bytes()
            break
        time.sleep(0.01)
    proc.wait(timeout=WAIT_S)
    if first is None:
        pytest.skip("the run finished before it could be killed part-way")
    done_before = [s for s in json.loads((out / "run.json").read_text())["shards"] if s.get("sha256")]
    assert 1 <= len(done_before) < 3
    again = cli_process(argv)
    stdout, stderr = again.communicate(timeout=2 * WAIT_S)
    assert again.returncode == 0, stderr
    assert (out / "targets-00000.json").read_bytes() == first  # finished work kept, not redone
    assert f"{3 - len(done_before)} shards run now, {len(done_before)} kept" in stdout
    # the killed sitting kept its time up to its last finished shard; the second made the rest
    sittings = json.loads((out / "run.json").read_text())["sittings"]
    assert [s["units"] for s in sittings] == [len(done_before), 3 - len(done_before)]
    assert _content(load_records(out)) == _content(load_records(finished[0]))


def test_plan_targets_scenes_per_level_takes_the_first_scenes_of_every_level():
    from types import SimpleNamespace

    from ddgc_bench.runner.run import plan_targets

    ds = SimpleNamespace(config=GenConfig(object_set="household", levels=(1, 2, 3), scenes_per_level=3),
                         indices=list(range(9)))
    assert plan_targets(ds, None, 1) == [(0, 0), (3, 0), (3, 1), (6, 0), (6, 1), (6, 2)]
    assert len(plan_targets(ds)) == 3 * (1 + 2 + 3)
    assert plan_targets(ds, 2, 2) == [(0, 0), (1, 0)]


def test_a_locked_run_folder_is_refused_and_the_lock_released_after_a_run(dataset, finished,
                                                                          tmp_path):
    from ddgc_bench.errors import LockError
    from ddgc_bench.lock import FOLDER_LOCK, folder_lock

    out, cfg, _ = finished
    assert not (out / FOLDER_LOCK).exists()  # released when the run ended
    with folder_lock(out, "run"), pytest.raises(LockError, match=r"in use by `ddgc-bench run`"):
        run_benchmark(out, cfg)


def _scene_and_geometry(dataset, scene_index: int = 0, target: int = 0):
    """The SceneInput of one dataset target and the harness geometry of its objects."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.methods.conformance import scene_input_from
    from ddgc_bench.objects import get_object_set
    from ddgc_bench.metrics.scene import object_geometry

    with open_dataset(dataset) as ds:
        scene = ds.scene(scene_index, grasps=False)
    objset = get_object_set(scene.object_set)
    geometry = [object_geometry(objset.get(i).mesh(), objset.get(i).content_key) for i in scene.object_ids]
    return scene_input_from(scene, [g.mesh for g in geometry], target), geometry


def test_flexion_a_float32_step_past_its_limit_scores_as_at_the_limit(dataset):
    from ddgc_bench.hand.model import BARRETT
    from ddgc_bench.methods import MethodError, check_output
    from ddgc_bench.runner.evaluate import score_grasps

    inp, geometry = _scene_and_geometry(dataset)
    out = RandomApproach().sample(inp, 3, np.random.default_rng(0))
    upper = BARRETT.dof_upper[1]
    at_limit = out.dofs.copy()
    at_limit[:, 1:] = 0.5
    at_limit[0, 1] = upper
    past = at_limit.copy()
    past[0, 1] = upper + 2.3e-7  # what a float32 refinement returns
    a = score_grasps(inp, MethodOutput(out.world_T_hand, past, closing="from_dofs"), geometry, top_k=2)
    b = score_grasps(inp, MethodOutput(out.world_T_hand, at_limit, closing="from_dofs"), geometry, top_k=2)
    assert a.summary() == b.summary() and not a.failures
    assert check_output(MethodOutput(out.world_T_hand, past + [0, 5e-6, 0, 0]), 3, "m").dofs[0, 1] == upper
    past[0, 1] = upper + 1e-3  # far outside: the method's error
    with pytest.raises(MethodError, match="outside the BH8-280 limits"):
        score_grasps(inp, MethodOutput(out.world_T_hand, past, closing="from_dofs"), geometry)
    with pytest.raises(MethodError, match="outside the BH8-280 limits"):
        check_output(MethodOutput(out.world_T_hand, past), 3, "m")


_FLAKY_SPREAD = 0.4321  # a grasp with this spread makes the (patched) autograsp raise


class _OneFlakyGrasp(RandomApproach):
    name = "one-flaky-grasp"

    def sample(self, scene, n, rng):
        out = super().sample(scene, n, rng)
        out.dofs[min(1, n - 1), 0] = _FLAKY_SPREAD
        return out


def _make_autograsp_flaky(monkeypatch) -> None:
    """From now on autograsp raises for any batch holding a grasp of spread ``_FLAKY_SPREAD``."""
    import ddgc_bench.metrics.evaluator as ev  # the evaluator is where the harness closes

    real = ev.autograsp

    def flaky(world_T_hand, spread, *args, **kw):
        if np.any(np.asarray(spread) == _FLAKY_SPREAD):
            raise RuntimeError("flaky grasp")
        return real(world_T_hand, spread, *args, **kw)

    monkeypatch.setattr(ev, "autograsp", flaky)


def test_a_grasp_the_harness_cannot_score_fails_alone(dataset, monkeypatch):
    from ddgc_bench.runner.evaluate import HARNESS_ERROR, score_grasps

    inp, geometry = _scene_and_geometry(dataset)
    out = _OneFlakyGrasp().sample(inp, 4, np.random.default_rng(1))
    whole = score_grasps(inp, out, geometry, top_k=2)
    _make_autograsp_flaky(monkeypatch)
    one_failed = score_grasps(inp, out, geometry, top_k=2)
    others = [0, 2, 3]
    assert one_failed.failures == {1: "closing: RuntimeError: flaky grasp"}
    assert one_failed.reasons[HARNESS_ERROR] == 1
    assert one_failed.epsilon[1] == -1 and one_failed.score[1] == 0 and not one_failed.collision_free[1]
    assert int(one_failed.rank[-1]) == 1
    assert np.array_equal(one_failed.epsilon[others], whole.epsilon[others])
    assert np.array_equal(one_failed.collision_free[others], whole.collision_free[others])
    assert np.array_equal(one_failed.below_table[others], whole.below_table[others])


def test_a_grasp_the_harness_cannot_score_leaves_the_target_and_the_run_going(dataset, tmp_path, monkeypatch):
    _make_autograsp_flaky(monkeypatch)
    register("one-flaky-grasp", f"{__name__}:_OneFlakyGrasp")
    try:
        s = run_benchmark(tmp_path / "r", RunConfig(method="one-flaky-grasp", data=str(dataset), n_grasps=4,
                                                     n_timing=2, top_k=2, limit=2, targets_per_shard=1))
    finally:
        unregister("one-flaky-grasp")
    assert s.shards_done_now == 2 and not s.failures
    for r in load_records(tmp_path / "r"):
        assert r["ok"] and r["reasons"]["harness_error"] == 1 and r["epsilon"][1] == -1
        assert r["grasp_failures"] == [{"grasp": 1, "reason": "closing: RuntimeError: flaky grasp"}]
