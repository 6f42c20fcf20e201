"""``run --quality`` and ``report --quality`` end to end on a tiny dataset: the quality is in
run.json and every record, each record holds the paper-code column and its ranking, the report
shows the column and labels the quality; an unknown quality is a one-line did-you-mean."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.cli._util import run, run_random
from tests.data._util import household_dataset


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return household_dataset(tmp_path_factory.mktemp("run-quality") / "ds", levels=(2,))


def _records(out):
    from ddgc_bench.runner.run import load_records

    return load_records(out)


def test_quality_is_recorded_with_the_paper_code_column_and_reported(dataset, tmp_path, capsys):
    exact, pc = tmp_path / "exact", tmp_path / "pc"
    code, stdout, stderr = run_random(dataset, exact, capsys)
    assert code == 0, stderr
    assert "paper-code value" in stdout
    code, _, stderr = run_random(dataset, pc, capsys, "--quality", "paper-code")
    assert code == 0, stderr

    doc = json.loads((pc / "run.json").read_text())
    assert doc["config"]["quality"] == "paper-code" and doc["quality"]["name"] == "paper-code"
    assert doc["quality"]["epsilon"]["hull"] == "exact"
    assert doc["quality"]["paper_code"]["refine_distance"] == 0.004
    old = json.loads((exact / "run.json").read_text())
    assert "quality" not in old["config"] and old["quality"]["name"] == "exact"  # default: old key

    for out, quality in ((exact, "exact"), (pc, "paper-code")):
        recs = [r for r in _records(out) if r["ok"]]
        assert len(recs) == 2
        for r in recs:
            assert r["quality"] == quality
            assert r["ranked_by"] == ("paper-code" if quality == "paper-code" else "epsilon")
            v, parts = np.array(r["paper_code"], float), np.array(r["paper_code_parts"])
            assert len(v) == len(parts) == r["n_grasps"] == 12
            assert np.isfinite(v).all() and (v >= 0).all() and (v[parts < 3] == 0).all()
            pc_score = np.where(r["collision_free"], v, 0.0)
            assert r["top_k_paper_code"] == pytest.approx(np.sort(pc_score)[::-1][:3].mean())
            if quality == "paper-code":  # ranked by the paper code's score, descending
                assert (np.diff(pc_score[r["rank"]]) <= 0).all()
                assert [g["paper_code"] for g in r["top_grasps"]] == pytest.approx(list(v[r["rank"][:3]]))
    # the same grasps (same seed): the same ε and paper-code values whatever the quality
    a, b = _records(exact), _records(pc)
    assert [r["epsilon"] for r in a] == [r["epsilon"] for r in b]
    assert [r["paper_code"] for r in a] == [r["paper_code"] for r in b]

    rep = tmp_path / "rep"
    code, stdout, stderr = run(["report", str(exact), str(pc), "--out", str(rep), "--bootstrap", "20",
                                "--renders", "0"], capsys)
    assert code == 0, stderr
    assert "random (quality=paper-code) on household" in stdout and "paper-code value" in stdout
    md = (rep / "report.md").read_text()
    assert "Paper code's 'ε'" in md and "quality (ε, ranking)" in md
    report = json.loads((rep / "report.json").read_text())
    assert report["qualities"] == ["exact", "paper-code"]
    cells = {c["method"]: c for c in report["table1"]["cells"] if c["status"] == "ok"}
    assert cells["random"]["quality"] == ["exact"] and cells["random (quality=paper-code)"]["quality"] == ["paper-code"]
    want = np.mean([r["top_k_paper_code"] for r in a if r["ok"]])
    assert cells["random"]["top_k_paper_code"]["mean"] == pytest.approx(want)

    code, _, stderr = run(["report", str(exact), str(pc), "--out", str(rep), "--quality", "exact"], capsys)
    lines = stderr.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "scored with --quality paper-code, not exact" in lines[0]


def test_unknown_quality_is_a_one_line_did_you_mean(dataset, tmp_path, capsys):
    for argv in (["run", "--method", "random", "--data", str(dataset), "--out", str(tmp_path / "o"),
                  "--quality", "grapsit"],
                 ["report", str(tmp_path), "--quality", "grapsit"]):
        code, _, stderr = run(argv, capsys)
        lines = stderr.strip().splitlines()
        assert code == 2 and len(lines) == 1, stderr
        assert "unknown quality 'grapsit' (did you mean 'graspit'?)" in lines[0]
    assert not (tmp_path / "o").exists()
