"""``--friction MU``: the contacts' μ in ε, on every command that computes ε (run, score, clear,
gen's labels). ε grows with μ for a force-closure grasp; μ is part of each output's configuration
(a resume with another μ is refused; the harness's μ is left out, so older folders resume); the
report labels and records it; ``--help`` shows the default."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from ddgc_bench.config import DEFAULT_QUALITY, QUALITIES, quality_config
from ddgc_bench.errors import InputError
from tests.cli._util import run, run_random
from tests.data._util import household_dataset
from tests.sim._poses import palm_down

MU = 0.5  # another μ than the harness's


@pytest.fixture(scope="module")
def box():
    from ddgc_bench.geometry.fields import RefinedGridField
    from ddgc_bench.geometry.sdf import compute_sdf_grid
    from ddgc_bench.metrics import ObjectGeometry

    mesh = trimesh.creation.box((0.06, 0.06, 0.06))
    field = RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=40), mesh)
    return ObjectGeometry(mesh, field, float(np.linalg.norm(mesh.vertices, axis=1).max()))


@pytest.mark.parametrize("quality", ["exact", "graspit"])
def test_epsilon_grows_with_friction_on_force_closure_grasps(box, quality):
    from ddgc_bench.metrics import evaluate_grasps

    poses = np.stack([palm_down(0.05), palm_down(0.05, 0.7), palm_down(0.035, 1.3)])
    eps = {mu: evaluate_grasps(poses, np.full(3, 0.3), box, quality=quality_config(quality, friction=mu)).epsilon
           for mu in (0.3, 0.6, DEFAULT_QUALITY.mu, 1.5)}
    closed = eps[DEFAULT_QUALITY.mu] > 0  # force closure at the harness's μ
    assert closed.any()
    mus = sorted(eps)
    for lo, hi in zip(mus, mus[1:]):  # the smaller friction cones lie inside the larger
        assert np.all(eps[lo][closed] <= eps[hi][closed] + 1e-9), (lo, hi, eps)
    assert np.all(eps[0.3][closed] < eps[1.5][closed])  # and μ matters


def test_friction_is_checked_and_stated_once():
    assert quality_config("exact").mu == DEFAULT_QUALITY.mu == 1.0
    assert all(quality_config(q, friction=0.25).mu == 0.25 for q in QUALITIES)
    assert quality_config("exact", friction=0).mu == 0.0  # frictionless point contacts
    for bad in (-0.1, float("nan"), float("inf"), "x"):
        with pytest.raises(InputError, match="--friction"):
            quality_config("exact", friction=bad)


@pytest.mark.parametrize("command", ["run", "score", "clear", "gen"])
def test_help_shows_the_default_friction(command, capsys):
    code, out, _ = run([command, "--help"], capsys)
    assert code == 0 and "--friction MU" in out
    assert f"[default: {DEFAULT_QUALITY.mu}" in " ".join(out.split())


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return household_dataset(tmp_path_factory.mktemp("friction") / "ds", levels=(1,))


def _one_line(code, err) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    return lines[0]


def test_run_records_friction_refuses_another_on_resume_and_reports_it(dataset, tmp_path, capsys):
    from ddgc_bench.runner.run import load_records

    default, other = tmp_path / "default", tmp_path / "mu"
    assert run_random(dataset, default, capsys)[0] == 0
    code, _, err = run_random(dataset, other, capsys, "--friction", str(MU))
    assert code == 0, err
    doc = json.loads((other / "run.json").read_text())
    assert doc["config"]["friction"] == MU and doc["quality"]["epsilon"]["mu"] == MU
    old = json.loads((default / "run.json").read_text())
    assert "friction" not in old["config"] and old["quality"]["epsilon"]["mu"] == DEFAULT_QUALITY.mu

    # the same grasps (same seed): no ε above its value at the larger μ
    for a, b in zip(load_records(other), load_records(default)):
        assert np.all(np.array(a["epsilon"]) <= np.array(b["epsilon"]) + 1e-8)

    line = _one_line(*run_random(dataset, other, capsys)[::2])
    assert f"friction: {MU} there, {DEFAULT_QUALITY.mu} now" in line, line
    line = _one_line(*run_random(dataset, default, capsys, "--friction", str(MU))[::2])
    assert f"friction: {DEFAULT_QUALITY.mu} there, {MU} now" in line, line
    code, out, err = run_random(dataset, other, capsys, "--friction", str(MU))  # the same μ resumes
    assert code == 0 and "0 shards run now" in out, err

    code, out, err = run(["report", str(default), str(other), "--out", str(tmp_path / "report"),
                          "--renders", "0", "--bootstrap", "50"], capsys)
    assert code == 0, err
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    by_label = {r["label"]: r for r in report["runs"]}
    assert set(by_label) == {"random", f"random (friction={MU:g})"}  # never pooled into one cell
    assert by_label["random"]["friction"] == DEFAULT_QUALITY.mu and "--friction" not in by_label["random"]["command"]
    assert by_label[f"random (friction={MU:g})"]["friction"] == MU
    assert f"--friction {MU:g}" in by_label[f"random (friction={MU:g})"]["command"]
    assert f"friction μ = {MU:g}" in (tmp_path / "report" / "report.md").read_text()


def test_score_and_clear_record_friction_and_refuse_another(dataset, tmp_path, capsys):
    from ddgc_bench.runner.grasp_files import write_grasp_file
    from ddgc_bench.runner.run import load_records

    src = tmp_path / "src"
    assert run_random(dataset, src, capsys)[0] == 0
    rec = load_records(src)[0]
    top = rec["top_grasps"]
    grasps = write_grasp_file(tmp_path / "g.csv", [rec["scene"]] * len(top), [g["world_T_hand"] for g in top],
                              [g["dofs"] for g in top], target=[rec["target"]] * len(top), closing="none")
    argv = ["score", "--data", str(dataset), "--grasps", str(grasps), "--top-k", "2", "--out", str(tmp_path / "scored")]
    code, _, err = run([*argv, "--friction", str(MU)], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "scored" / "run.json").read_text())
    assert doc["config"]["friction"] == MU and doc["quality"]["epsilon"]["mu"] == MU
    assert f"friction: {MU} there, {DEFAULT_QUALITY.mu} now" in _one_line(*run(argv, capsys)[::2])

    argv = ["clear", "--method", "random", "--data", str(dataset), "--levels", "1", "--grasps", "2",
            "--out", str(tmp_path / "clear")]
    code, _, err = run([*argv, "--friction", str(MU)], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "clear" / "clear.json").read_text())
    assert doc["config"]["friction"] == MU and doc["config"]["execution"]["mu_hand"] == MU  # ε and physics
    assert doc["quality"]["epsilon"]["mu"] == MU
    assert f"friction: {MU} there, {DEFAULT_QUALITY.mu} now" in _one_line(*run(argv, capsys)[::2])
    code, _, err = run([*argv[:-1], str(tmp_path / "clear0"), "--friction", "0"], capsys)
    assert code == 2 and "--friction" in err  # the physics needs friction


@pytest.fixture(scope="module")
def cube_set(tmp_path_factory):
    d = tmp_path_factory.mktemp("set")
    (d / "cube.toml").write_text('name = "cube"\nobjects = ["pyb-household:cube"]\n')
    return d / "cube.toml"


def test_gen_labels_use_the_friction_and_a_resume_with_another_is_refused(cube_set, tmp_path):
    from dataclasses import replace

    from ddgc_bench.data import GenConfig, generate_dataset, open_dataset

    tiny = {"n_directions": 6, "n_rolls": 2, "standoffs": [0.02], "spreads": [0.0]}
    cfg = GenConfig(object_set=str(cube_set), levels=(1,), scenes_per_level=1, image_size=16,
                    scenes_per_shard=1, grasps=True, grasp_params=tiny)
    generate_dataset(tmp_path / "default", cfg)
    generate_dataset(tmp_path / "mu", replace(cfg, friction=MU))
    with open_dataset(tmp_path / "default") as a, open_dataset(tmp_path / "mu") as b:
        assert a.config.friction == DEFAULT_QUALITY.mu and b.config.friction == MU
        ga, gb = a.scene(0).grasps[0], b.scene(0).grasps[0]
    ea, eb = ga.extra["object_epsilon"], gb.extra["object_epsilon"]  # the canonical grasps' ε
    assert (ea > 0).any() and np.all(eb <= ea + 1e-9) and np.any(eb < ea)
    both = ~np.isnan(ga.epsilon) & ~np.isnan(gb.epsilon)  # the in-scene labels' ε
    assert both.any() and np.all(gb.epsilon[both] <= ga.epsilon[both] + 1e-9)
    manifests = [json.loads((tmp_path / d / "manifest.json").read_text()) for d in ("default", "mu")]
    assert manifests[1]["config"]["friction"] == MU
    keys = [{e["key"] for e in m["canonical"].values()} for m in manifests]
    assert keys[0].isdisjoint(keys[1])  # other canonical grasps, under another content key
    with pytest.raises(InputError, match=f"friction {MU} ≠ {DEFAULT_QUALITY.mu}"):
        generate_dataset(tmp_path / "mu", cfg)
