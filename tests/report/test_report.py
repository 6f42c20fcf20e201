"""The report from real run folders (random method on a tiny dataset, plus a relabelled copy),
checked against a direct computation from the records."""

from __future__ import annotations

import json
import shlex
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from ddgc_bench.data import GenConfig, generate_dataset
from ddgc_bench.data.reader import open_dataset
from ddgc_bench.errors import InputError
from ddgc_bench.report import load_results, update_benchmark_md, write_report
from ddgc_bench.report.renders import NO_POSES
from ddgc_bench.runner.run import RunConfig, load_records, run_benchmark

PAPER_METHODS = ("graspit", "multifingan", "ddgc")
PAPER_SETS = ("egad-val", "kit", "egad-val+kit")


def _rewrite(run, edit) -> None:
    """Apply ``edit(records)`` to every shard of ``run`` and re-enter the sha256s in run.json."""
    import hashlib

    doc = json.loads((run / "run.json").read_text())
    for s in doc["shards"]:
        path = run / s["file"]
        shard = json.loads(path.read_text())
        edit(shard["records"])
        path.write_text(json.dumps(shard, sort_keys=True))
        s["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    (run / "run.json").write_text(json.dumps(doc, indent=1, sort_keys=True))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    data = root / "ds"
    generate_dataset(data, GenConfig(object_set="household", levels=(1, 2), scenes_per_level=1, seed=2,
                                     image_size=48, scenes_per_shard=1, grasps=False))
    base = dict(method="random", data=str(data), n_grasps=12, n_timing=3, top_k=4, targets_per_shard=2)
    a, b, g = root / "results" / "random", root / "results" / "random-wide", root / "graspit-egad"
    run_benchmark(a, RunConfig(**base))
    run_benchmark(b, RunConfig(**{**base, "n_timing": 10}, method_options={"standoff": 0.04}, seed=1))

    # a copy relabelled as a graspit run on egad-val, with one failed target: the other cells
    shutil.copytree(a, g)
    doc = json.loads((g / "run.json").read_text())
    doc["config"]["method"], doc["dataset"]["object_set"] = "graspit", "egad-val"
    doc.pop("sittings")  # as a run made before runs recorded their wall time
    (g / "run.json").write_text(json.dumps(doc, indent=1, sort_keys=True))

    def fail_one(records):
        for i, r in enumerate(records):
            if (r["scene"], r["target"]) == (1, 1):
                records[i] = {k: r[k] for k in ("scene", "target", "level", "object_id", "object_real")}
                records[i].update(ok=False, failure="RuntimeError: boom")

    _rewrite(g, fail_one)

    # the top grasps the runner is asked to store: a hand 15 cm above the target, palm down
    with open_dataset(data) as ds:
        poses = {i: ds.scene(i, images=False, grasps=False).world_T_object for i in ds.indices}

    def add_top(records):
        for r in records:
            T = np.diag([1.0, -1.0, -1.0, 1.0])
            T[:3, 3] = poses[r["scene"]][r["target"]][:3, 3] + [0.0, 0.0, 0.15]
            r["top_grasps"] = [{"world_T_hand": T.tolist(), "dofs": [0.3, 1.2, 1.2, 1.2], "epsilon": 0.05}]

    _rewrite(a, add_top)

    def strip_top(records):  # results written before the runner stored poses
        for r in records:
            r.pop("top_grasps", None)

    _rewrite(b, strip_top)
    _rewrite(g, strip_top)
    return {"data": data, "a": a, "b": b, "g": g, "root": root}


@pytest.fixture(scope="module")
def built(runs):
    out = runs["root"] / "report"
    rep = write_report([runs["root"] / "results", runs["g"]], out, seed=3, n_boot=400, renders=2,
                       render_size=96)
    return out, rep


def _cell(rep, method, object_set):
    (c,) = [c for c in rep["table1"]["cells"] if c["method"] == method and c["object_set"] == object_set]
    return c


def test_cells_match_a_direct_computation(runs, built):
    out, rep = built
    assert json.loads((out / "report.json").read_text()) == json.loads(json.dumps(rep))
    assert rep["methods"] == ["graspit", "multifingan", "ddgc", "random", "random (standoff=0.04)"]
    assert rep["object_sets"] == [*PAPER_SETS, "household"]
    cases = [("random", "household", runs["a"]), ("random (standoff=0.04)", "household", runs["b"]),
             ("graspit", "egad-val", runs["g"])]
    for method, object_set, folder in cases:
        records = load_records(folder)
        ok = [r for r in records if r["ok"]]
        c = _cell(rep, method, object_set)
        assert c["status"] == "ok" and c["targets"] == len(ok) and c["failures"] == len(records) - len(ok)
        assert c["scenes"] == 2 and c["grasps"] == 12 * len(ok) and c["n_grasps"] == [12]
        for key in ("top_k_epsilon", "top_k_interpenetration_cm3", "time_n_timing_s", "time_n_grasps_s"):
            # a target without a usable grasp has no interpenetration (None) and is left out
            vals = [r[key] for r in ok if r[key] is not None]
            want = np.mean(vals) if vals else None
            assert c[key]["n"] == len(vals)
            if not vals:
                assert c[key]["mean"] is None
                continue
            assert c[key]["mean"] == pytest.approx(want, rel=1e-12)
            lo, hi = c[key]["ci"]
            assert min(vals) - 1e-12 <= lo <= want <= hi <= max(vals) + 1e-12
        free = sum(sum(r["collision_free"]) for r in ok) / sum(len(r["collision_free"]) for r in ok)
        assert c["fraction_collision_free"]["mean"] == pytest.approx(free)
        below = np.average([r["fraction_below_table"] for r in ok], weights=[r["n_grasps"] for r in ok])
        assert c["fraction_below_table"]["mean"] == pytest.approx(below)
    assert _cell(rep, "graspit", "egad-val")["failures"] == 1


def test_missing_methods_and_sets_are_not_run_never_zero(built):
    out, rep = built
    for m in ("multifingan", "ddgc"):
        for s in (*PAPER_SETS, "household"):
            c = _cell(rep, m, s)
            assert c["status"] == "not run" and c["top_k_epsilon"] is None and c["targets"] == 0
    assert _cell(rep, "graspit", "kit")["status"] == "not run"
    assert _cell(rep, "random", "egad-val")["status"] == "not run"
    md = (out / "report.md").read_text()
    table = md.split("## Table I (our runs)")[1].split("## Table I (paper)")[0]
    eps_row = next(line for line in table.splitlines() if line.startswith("| Avg. ε-quality"))
    cols = [x.strip() for x in eps_row.strip("|").split("|")][1:]
    header = [x.strip() for x in table.splitlines()[2].strip("|").split("|")][1:]
    # the paper's 3 methods × 3 sets, run or not, then the cells with results
    shown = [c for c in rep["table1"]["cells"] if c["status"] != "not run"
             or (c["method"] in PAPER_METHODS and c["object_set"] in PAPER_SETS)]
    assert len(shown) == 11 and len(cols) == len(header) == 11
    assert header[0] == "graspit · EGAD! val" and header[-1] == "random (standoff=0.04) · household"
    for c, text in zip(shown, cols):
        assert (text == "not run") == (c["status"] == "not run")
        if c["status"] == "ok":
            assert text.startswith(f"{c['top_k_epsilon']['mean']:.3g} [")
    paper = md.split("## Table I (paper)")[1]
    assert "| 0.21 | 0.20 | 0.20 | 0.32 | 0.38 | 0.35 | 0.74 | 0.73 | 0.72 |" in paper
    assert "| 2.92 | 4.76 | 3.63 | 4.12 | 5.92 | 5.05 | 4.00 | 3.30 | 3.64 |" in paper
    assert "| 44.09 | 39.97 | 35.75 | 9.10 | 8.80 | 9.00 | 9.60 | 9.40 | 9.40 |" in paper
    assert "| 60.71 | 57.15 | 71.43 |" in md and "timed on 3 grasps" in table


def test_levels_and_spread_histogram(runs, built):
    _, rep = built
    records = load_records(runs["a"])
    (s,) = [s for s in rep["fig4a"]["series"] if s["method"] == "random"]
    for p in s["levels"]:
        vals = [r["top_k_epsilon"] for r in records if r["level"] == p["level"]]
        assert p["targets"] == len(vals) and p["mean"] == pytest.approx(np.mean(vals))
    assert [p["level"] for p in s["levels"]] == [1, 2]
    (h,) = [h for h in rep["fig4b"]["series"] if h["method"] == "random"]
    deg = np.degrees([x for r in records for x in r["spread"]])
    counts, _ = np.histogram(deg, bins=h["bin_edges_deg"])
    assert h["grasps"] == 36 and h["fraction"] == pytest.approx(counts / 36)
    assert sum(h["fraction"]) == pytest.approx(1.0)


def test_pngs_are_valid_and_renders_skip_without_poses(built):
    out, rep = built
    files = [rep["fig4a"]["file"], rep["fig4b"]["file"]] + [it["file"] for it in rep["renders"]["items"]]
    assert files[:2] == ["fig4a_epsilon_vs_objects.png", "fig4b_spread_histogram.png"]
    for f in files:
        with Image.open(out / f) as im:
            im.verify()
        with Image.open(out / f) as im:
            assert im.format == "PNG" and im.size[0] > 50 and im.size[1] > 50
    items = rep["renders"]["items"]
    assert [it["method"] for it in items] == ["random", "random"]
    assert {(it["scene"], it["level"]) for it in items} == {(1, 2), (0, 1)}  # one per level
    render = np.asarray(Image.open(out / items[0]["file"]).convert("RGB"))
    assert render.shape[0] == 96 and render.std() > 10  # a picture, not a blank
    skipped = {s["method"]: s["reason"] for s in rep["renders"]["skipped"]}
    assert skipped == {"graspit": NO_POSES, "random (standoff=0.04)": NO_POSES}
    assert f"![random scene {items[0]['scene']}]({items[0]['file']})" in (out / "report.md").read_text()


def test_provenance_command_resumes_the_same_run(runs, built):
    from ddgc_bench.cli.run import run as run_command

    _, rep = built
    (prov,) = [r for r in rep["runs"] if r["label"] == "random (standoff=0.04)"]
    assert prov["seed"] == 1 and prov["complete"] and prov["dataset"]["seed"] == 2
    assert prov["objects"]["targets_real"] + prov["objects"]["targets_stand_in"] == 3
    assert prov["dataset"]["gen_command"].startswith("ddgc-bench gen --set household --levels 1,2 ")
    argv = shlex.split(prov["command"])
    assert argv[:2] == ["ddgc-bench", "run"] and "--option" in argv and "standoff=0.04" in argv
    result = CliRunner().invoke(run_command, argv[2:])
    assert result.exit_code == 0, result.output
    assert "0 shards run now, 2 kept" in result.output  # the exact configuration: nothing redone


def test_provenance_gives_the_wall_time_the_compute_and_the_datasets_time(runs, built):
    out, rep = built
    (prov,) = [r for r in rep["runs"] if r["label"] == "random"]
    t = prov["time"]
    assert t["wall"]["sittings"] == 1 and t["wall"]["on"] == ["1 process (this one)"]
    assert t["wall"]["seconds"] == json.loads((runs["a"] / "run.json").read_text())["sittings"][0]["seconds"]
    records = load_records(runs["a"])
    assert t["compute"]["targets"] == 3
    assert t["compute"]["scoring"] == pytest.approx(sum(r["harness_s"] for r in records))
    assert t["compute"]["method"] == pytest.approx(sum(r["time_n_timing_s"] + r["time_n_grasps_s"] for r in records))
    assert t["gen_wall"]["sittings"] == 1  # generate_dataset recorded its own
    (old,) = [r for r in rep["runs"] if r["label"] == "graspit"]
    assert old["time"]["wall"]["seconds"] is None and old["time"]["compute"]["targets"] == 2
    md = (out / "report.md").read_text()
    assert "wall in 1 sitting (1 process (this one)); compute " in md and "over 3 targets (method " in md
    assert "* time: wall time not recorded (made before ddgc-bench recorded it); compute " in md
    assert t["wall"]["units"] == t["wall"]["finished"] == 2 and "units (the others" not in md


def test_a_run_partly_made_before_sittings_were_recorded_says_so(runs, tmp_path):
    from ddgc_bench.report.markdown import _wall_line
    from ddgc_bench.report.provenance import wall_time

    sittings = json.loads((runs["a"] / "run.json").read_text())["sittings"]
    wall = wall_time(sittings, finished=5)
    assert wall["units"] == 2 and wall["seconds"] == sittings[0]["seconds"]
    assert _wall_line(wall).endswith(", which made 2 of its 5 finished units (the others before "
                                     "ddgc-bench recorded its time)")
    assert wall_time(None)["seconds"] is None and wall_time([{"on": "x"}])["sittings"] == 0


def test_bootstrap_is_seeded(runs, built):
    from ddgc_bench.report import bootstrap_mean

    rng = np.random.default_rng(0)
    st = bootstrap_mean([2.0, 2.0, 2.0], rng, 100)
    assert st == {"mean": 2.0, "ci": [2.0, 2.0], "n": 3}
    st = bootstrap_mean([0.0, 1.0], rng, 100, weights=[1, 3])
    assert st["mean"] == pytest.approx(0.75) and st["ci"][0] == 0.0 and st["ci"][1] == 1.0
    assert bootstrap_mean([], rng)["mean"] is None
    x = np.random.default_rng(1).normal(5.0, 1.0, 400)
    lo, hi = bootstrap_mean(x, rng, 4000)["ci"]
    half = 1.96 * x.std(ddof=1) / np.sqrt(len(x))
    assert lo == pytest.approx(x.mean() - half, abs=0.02) and hi == pytest.approx(x.mean() + half, abs=0.02)
    _, rep = built
    from ddgc_bench.report.tables import cell_table

    results = load_results([runs["a"]])
    again = cell_table(results, seed=3, n_boot=400)
    assert [c for c in again if c["method"] == "random" and c["object_set"] == "household"][0]["top_k_epsilon"] \
        == _cell(rep, "random", "household")["top_k_epsilon"]


def test_benchmark_md_section(tmp_path):
    md = tmp_path / "BENCHMARK.md"
    md.write_text("# Bench\n\nintro\n\n<!-- report:begin -->\nold\n<!-- report:end -->\n\ntail\n")
    assert update_benchmark_md(md, "## new\n")
    assert md.read_text() == "# Bench\n\nintro\n\n<!-- report:begin -->\n## new\n<!-- report:end -->\n\ntail\n"
    assert not update_benchmark_md(md, "## new\n")
    plain = tmp_path / "plain.md"
    plain.write_text("# Plain\n")
    update_benchmark_md(plain, "x")
    assert plain.read_text() == "# Plain\n\n<!-- report:begin -->\nx\n<!-- report:end -->\n"
    bad = tmp_path / "bad.md"
    bad.write_text("<!-- report:end -->\n<!-- report:begin -->\n")
    with pytest.raises(InputError, match="markers"):
        update_benchmark_md(bad, "x")


def test_cli_writes_report_and_benchmark_md(runs, tmp_path):
    from ddgc_bench.cli.report import report

    bench = tmp_path / "BENCHMARK.md"
    bench.write_text("# B\n\nregenerate: ...\n\n<!-- report:begin -->\n<!-- report:end -->\n")
    out = tmp_path / "rep"
    result = CliRunner().invoke(report, [str(runs["a"]), "--out", str(out), "--bootstrap", "50",
                                         "--renders", "0", "--benchmark-md", str(bench)])
    assert result.exit_code == 0, result.output
    assert "random on household: 3 targets" in result.output
    assert {p.name for p in out.iterdir()} == {"report.md", "report.json", "fig4a_epsilon_vs_objects.png",
                                              "fig4b_spread_histogram.png"}
    text = bench.read_text()
    assert text.startswith("# B\n\nregenerate: ...\n\n<!-- report:begin -->\n## ddgc-bench report")
    assert "![top-10 epsilon vs objects in the scene](rep/fig4a_epsilon_vs_objects.png)" in text
    assert "### Table I (our runs)" in text and text.rstrip().endswith("<!-- report:end -->")
    help_text = CliRunner().invoke(report, ["--help"]).output
    assert "default: 2000" in help_text and "results/report" in help_text


def test_bad_inputs(runs, tmp_path):
    with pytest.raises(InputError, match="no such results folder"):
        write_report([tmp_path / "nothing"], tmp_path / "o")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no run.json"):
        write_report([tmp_path / "empty"], tmp_path / "o")
    copy = tmp_path / "copy"
    shutil.copytree(runs["a"], copy)
    with pytest.raises(InputError, match="give only one of them"):
        load_results([runs["a"], copy])
    assert len(load_results([runs["a"], runs["a"]])) == 1


def test_without_matplotlib_the_plots_are_said_missing(runs, tmp_path, monkeypatch):
    import ddgc_bench.report.plots as plots

    monkeypatch.setattr(plots, "_pyplot", lambda: None)
    rep = write_report([runs["b"]], tmp_path / "r", n_boot=20, renders=1)
    assert rep["fig4a"]["file"] is None and rep["fig4b"]["skipped"] == plots.MISSING
    md = (tmp_path / "r" / "report.md").read_text()
    assert "not drawn — matplotlib is not installed" in md
    assert not list((tmp_path / "r").glob("*.png"))
    assert rep["renders"]["items"] == [] and rep["renders"]["skipped"][0]["reason"] == NO_POSES
