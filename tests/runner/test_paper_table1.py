"""The paper-size Table I driver (benchmarks/paper_table1.py): its plan, its log, and a tiny
table made, resumed and reported through the real ``ddgc-bench`` commands."""

from __future__ import annotations

import argparse
import json

import pytest

from benchmarks.paper_table1 import (LOG_NAME, SETS, TABLE_I, main, parse_args, progress, read_log, steps,
                                     summary)


def _plan(*overrides):
    """The driver's steps for its defaults, with ``name, value`` pairs changed."""
    ns = {"root": ".", "sets": list(SETS), "configs": list(TABLE_I), "levels": "1,2,3,4",
          "scenes_per_level": 100, "grasps": 100, "seed": 0, "workers": 1, "scheduler": None,
          "report": "docs/report-paper-size", "benchmark_md": None, "bootstrap": 2000, "renders": 3}
    for k, v in zip(overrides[::2], overrides[1::2]):
        ns[k] = v
    return steps(argparse.Namespace(**ns))


def test_the_default_plan_is_table_i_at_the_papers_size():
    plan = _plan()
    names = [n for n, _ in plan]
    assert names[0] == "gen egad-val" and names[-1] == "report" and len(plan) == 3 + 18 + 1
    gen = dict(plan)["gen kit"]
    assert gen[gen.index("--scenes-per-level") + 1] == "100" and gen[gen.index("--levels") + 1] == "1,2,3,4"
    assert gen[gen.index("--out") + 1] == "datasets/kit-400"
    strong = dict(plan)["run graspit-strong egad-val+kit"]
    assert strong[:5] == ["run", "--method", "graspit", "--option", "strong=true"]
    assert strong[strong.index("--data") + 1] == "datasets/egad-val+kit-400"
    assert strong[strong.index("--grasps") + 1] == "100"
    untrained = dict(plan)["run multifingan-untrained kit"]
    assert untrained[:5] == ["run", "--method", "multifingan", "--option", "untrained=true"]
    report = dict(plan)["report"]
    assert sum(a.startswith("results/") for a in report) == 18
    assert "results/graspit-egad-val-400" in report and "results/ddgc-untrained-kit-400" in report


def test_a_scheduler_replaces_the_local_workers_in_gen_and_run():
    plan = _plan("scheduler", "tcp://head:8786", "workers", 4)
    for name, args in plan[:-1]:
        assert args[args.index("--scheduler") + 1] == "tcp://head:8786" and "--workers" not in args, name


def test_an_unknown_configuration_is_one_clear_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--configs", "ddgc,grasp-it", "--dry-run"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "unknown grasp-it" in err and "graspit-strong" in err


def test_the_log_skips_a_torn_line_and_adds_up_each_command(tmp_path):
    path = tmp_path / LOG_NAME
    lines = [{"step": "run a", "command": "ddgc-bench run a", "rc": 130, "seconds": 10.0},
             {"step": "run a", "command": "ddgc-bench run a", "rc": 0, "seconds": 5.5},
             {"step": "gen", "command": "ddgc-bench gen", "rc": 0, "seconds": 2.0}]
    path.write_text("".join(json.dumps(x) + "\n" for x in lines) + '{"step": "rep', encoding="utf-8")
    entries = read_log(path)
    assert len(entries) == 3
    s = summary(entries)
    assert s["ddgc-bench run a"] == {"invocations": 2, "seconds": 15.5, "ok": True}
    assert s["ddgc-bench gen"]["invocations"] == 1


def test_a_failing_step_stops_the_table_with_one_line_and_is_logged(tmp_path, capsys):
    rc = main(["--root", str(tmp_path), "--sets", "egad-vale", "--configs", "random",
               "--report", str(tmp_path / "report")])
    assert rc == 1
    err = capsys.readouterr().err
    assert "step 'gen egad-vale' failed" in err and "the same command resumes" in err
    (entry,) = read_log(tmp_path / "results" / LOG_NAME)
    assert entry["step"] == "gen egad-vale" and entry["rc"] != 0
    assert not (tmp_path / "results" / "random-egad-vale-400").exists()


def test_the_status_of_a_table_not_begun_runs_nothing_and_counts_its_work(tmp_path, capsys):
    assert main(["--root", str(tmp_path), "--status"]) == 0
    out = capsys.readouterr().out
    assert "| run graspit-strong kit | 0/1000 | 0 | — | ? | — | 0 |" in out
    assert "| gen egad-val+kit | 0/400 | — |" in out and "| report | 0/1 | — | — | — | — | 0 |" in out
    assert "left: 0.00 core-hours in the steps begun, and 21 unfinished step(s) not begun" in out
    assert not (tmp_path / "results").exists() and not (tmp_path / "datasets").exists()


@pytest.mark.slow
def test_a_tiny_table_is_made_resumed_and_reported(tmp_path):
    argv = ["--root", str(tmp_path), "--sets", "egad-val", "--configs", "random", "--levels", "1",
            "--scenes-per-level", "1", "--grasps", "3", "--renders", "0", "--bootstrap", "20",
            "--report", str(tmp_path / "report")]
    assert main(argv) == 0
    run_doc = json.loads((tmp_path / "results" / "random-egad-val-1" / "run.json").read_text())
    shas = [s["sha256"] for s in run_doc["shards"]]
    assert shas and all(shas)
    assert (tmp_path / "datasets" / "egad-val-1" / "manifest.json").is_file()
    report = (tmp_path / "report" / "report.md").read_text()
    assert "random on egad-val" in report
    log = read_log(tmp_path / "results" / LOG_NAME)
    assert [e["step"] for e in log] == ["gen egad-val", "run random egad-val", "report"]
    assert all(e["rc"] == 0 and e["seconds"] > 0 for e in log)

    assert main(argv) == 0  # everything finished: each step resumes with nothing to redo
    again = json.loads((tmp_path / "results" / "random-egad-val-1" / "run.json").read_text())
    assert [s["sha256"] for s in again["shards"]] == shas
    s = summary(read_log(tmp_path / "results" / LOG_NAME))
    assert len(s) == 3 and all(v["invocations"] == 2 and v["ok"] for v in s.values())

    rows = {r["step"]: r for r in progress(steps(parse_args(argv)), planned_targets=1)}
    assert rows["gen egad-val"]["done"] == rows["gen egad-val"]["total"] == 1
    run = rows["run random egad-val"]
    assert run["done"] == run["total"] == 1 and run["s_per_target"] > 0 and run["left_s"] == 0
    assert run["failed"] == 0
    # each folder's own record of its time: one sitting made it, the rerun had nothing to do
    assert run["wall"]["sittings"] == 1 and run["wall"]["units"] == run["wall"]["finished"] == 1
    assert rows["gen egad-val"]["wall"]["sittings"] == 1
    assert rows["report"]["done"] == 1
