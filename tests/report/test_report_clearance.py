"""The report of clear folders: the simulated Table II, success against ε and the render strips,
from a real clearance (random method, real physics, a tiny dataset) and a relabelled copy,
checked against a direct computation from the episodes."""

from __future__ import annotations

import json
import shlex
import shutil

import numpy as np
import pytest
from PIL import Image

from ddgc_bench.data import GenConfig, generate_dataset
from ddgc_bench.report import write_report
from ddgc_bench.report.clearance import epsilon_bin, split_folders
from ddgc_bench.runner.clearance import ClearConfig, clear_benchmark, load_episodes
from ddgc_bench.runner.run import RunConfig, run_benchmark


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("report-clear")
    data = root / "ds"
    generate_dataset(data, GenConfig(object_set="household", levels=(1, 2), scenes_per_level=1, seed=2,
                                     image_size=48, scenes_per_shard=1, grasps=False))
    results = root / "results"
    clear = results / "clear-random"
    clear_benchmark(clear, ClearConfig(method="random", data=str(data), n_grasps=6, levels=(1, 2)))
    run_benchmark(results / "random", RunConfig(method="random", data=str(data), n_grasps=4, n_timing=2, top_k=2))
    # a copy relabelled as DDGC's, so the table has the paper's method beside another one
    ddgc = root / "clear-ddgc"
    shutil.copytree(clear, ddgc)
    doc = json.loads((ddgc / "clear.json").read_text())
    doc["config"]["method"] = "ddgc"
    (ddgc / "clear.json").write_text(json.dumps(doc))
    return {"root": root, "data": data, "results": results, "clear": clear, "ddgc": ddgc}


@pytest.fixture(scope="module")
def built(folders):
    out = folders["root"] / "report"
    return out, write_report([folders["results"], folders["ddgc"]], out, seed=1, n_boot=300, renders=1)


def test_folders_of_both_kinds_are_told_apart(folders):
    runs, clears = split_folders([folders["results"], folders["ddgc"]])
    assert runs == [folders["results"] / "random"] and clears == [folders["clear"], folders["ddgc"]]


def test_table2_matches_a_direct_computation(folders, built):
    out, rep = built
    assert json.loads((out / "report.json").read_text()) == json.loads(json.dumps(rep))
    cells = rep["table2"]["cells"]
    assert [(c["method"], c["object_set"]) for c in cells] == [("ddgc", "household"), ("random", "household")]
    episodes = load_episodes(folders["clear"])
    attempts = [a for e in episodes for a in e["attempts"]]
    for c in cells:
        assert c["scenes"] == 2 and c["objects"] == 3 and c["errors"] == 0 and c["attempts"] == len(attempts)
        st = c["clearance_rate"]
        clearance = [e["successes"] / e["objects"] for e in episodes]
        assert st["mean"] == pytest.approx(np.mean(clearance)) and st["n"] == 2
        assert min(clearance) - 1e-12 <= st["ci"][0] <= st["mean"] <= st["ci"][1] <= max(clearance) + 1e-12
        st = c["grasp_success_rate"]  # pooled over attempts, resampled by scene
        assert st["mean"] == pytest.approx(sum(a["success"] for a in attempts) / len(attempts))
        assert st["n_attempts"] == len(attempts) and st["n"] == 2
        assert c["time_per_attempt_s"]["mean"] == pytest.approx(np.mean([a["attempt_s"] for a in attempts]))
        assert c["time_n_timing_s"]["n"] == len(attempts)
        assert sum(c["outcomes"].values()) == len(attempts)
        assert c["outcomes"].get("success", 0) == c["successes"] == c["removed"]
        assert c["budget_factor"] == [2.0] and c["n_grasps"] == [6] and c["n_timing"] == [10]
    assert rep["table1"]["cells"] and any(c["status"] == "ok" for c in rep["table1"]["cells"])  # the run too


def test_success_against_epsilon_bins_every_executed_attempt(folders, built):
    out, rep = built
    executed = [a for e in load_episodes(folders["clear"]) for a in e["attempts"] if a["executed"]]
    sve = rep["success_vs_epsilon"]
    assert sve["file"] == "clear_success_vs_epsilon.png" and sve["skipped"] is None
    for s in sve["series"]:
        assert s["attempts"] == len(executed) == sum(b["attempts"] for b in s["bins"])
        for b in s["bins"]:
            mine = [a for a in executed if epsilon_bin(a["epsilon"]) == b["bin"]]
            assert b["attempts"] == len(mine) and b["successes"] == sum(a["success"] for a in mine)
            assert (b["mean"] is None) == (not mine)
    assert epsilon_bin(-1.0) == 0 and epsilon_bin(0.0) == 0 and epsilon_bin(0.05) == 1
    assert epsilon_bin(0.07) == 2 and epsilon_bin(0.9) == 6
    with Image.open(out / sve["file"]) as im:
        im.verify()


def test_render_strips_show_one_episode_per_method(folders, built):
    out, rep = built
    items = rep["clear_strips"]["items"]
    assert [it["method"] for it in items] == ["ddgc", "random"] and not rep["clear_strips"]["skipped"]
    assert items[0]["scene"] == items[1]["scene"] == 0  # the same scene for both
    with Image.open(out / items[0]["file"]) as im:
        strip = np.asarray(im.convert("RGB"))
    assert strip.shape[0] > 160 and strip.shape[1] >= items[0]["attempts"] * 160 and strip.std() > 10
    md = (out / "report.md").read_text()
    assert f"![ddgc clearance of scene 0]({items[0]['file']})" in md


def test_markdown_puts_the_paper_beside_ours_and_the_command_resumes(folders, built, capsys):
    from tests.cli._util import run

    out, rep = built
    md = (out / "report.md").read_text()
    section = md.split("## Table II in simulation (clearance), beside the paper's real robot")[1]
    row = next(line for line in section.splitlines() if line.startswith("| ddgc · household |"))
    c = rep["table2"]["cells"][0]
    assert f"| {100 * c['clearance_rate']['mean']:.1f} [" in row and "| 71.43 |" in row and "| 40.00 |" in row
    assert "| graspit (GraspIt!; not run here) | not run | 60.71 |" in section
    assert "| 60.71 | 57.15 | 71.43 |" in section  # the paper's own table
    assert "no counterpart here" not in md
    (prov,) = [p for p in rep["clearances"] if p["label"] == "random"]
    assert prov["complete"] and prov["command_note"] is None and prov["command"].startswith("ddgc-bench clear --method random --data ")
    assert prov["command"] in md
    code, stdout, stderr = run(shlex.split(prov["command"])[1:], capsys)
    assert code == 0, stderr
    assert "0 scenes run now, 2 kept from before" in stdout


def test_an_unfinished_clearance_is_said_so_and_renders_zero_draws_no_strip(folders, tmp_path):
    part = tmp_path / "part"
    shutil.copytree(folders["clear"], part)
    doc = json.loads((part / "clear.json").read_text())
    doc["scenes"][1]["sha256"] = None
    (part / "clear.json").write_text(json.dumps(doc))
    rep = write_report([part], tmp_path / "r", n_boot=50, renders=0)
    assert rep["table2"]["cells"][0]["scenes"] == 1 and rep["clear_strips"]["items"] == []
    md = (tmp_path / "r" / "report.md").read_text()
    assert "only 1 of 2 scenes cleared" in md and "No strips drawn" in md
    assert not (tmp_path / "r" / "renders").exists()
