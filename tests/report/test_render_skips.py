"""Why a method has no renders, said in the user's terms: what was skipped, why, what to do."""

from __future__ import annotations

from pathlib import Path

from ddgc_bench.report.renders import render_examples
from ddgc_bench.report.tables import RunResult


def _run(method: str, records: list[dict]) -> RunResult:
    doc = {"config": {"method": method, "method_options": {}}, "dataset": {"object_set": "egad-val"}}
    return RunResult(Path(f"/results/{method}"), doc, records)


def _record(scene: int, target: int, **kw) -> dict:
    return {"scene": scene, "target": target, "level": 1, "object_id": "egad-gen:val:A0", **kw}


def test_failed_run_names_the_failure_and_what_to_do(tmp_path):
    failed = _run("graspit", [_record(0, 0, ok=False, failure="RuntimeError: boom"),
                              _record(1, 0, ok=False, failure="RuntimeError: boom")])
    old = _run("ddgc", [_record(0, 0, ok=True)])  # scored, but made before poses were stored
    rep = render_examples([failed, old], tmp_path)
    reasons = {s["method"]: s["reason"] for s in rep["skipped"]}
    assert rep["items"] == [] and set(reasons) == {"graspit", "ddgc"}
    assert reasons["graspit"].startswith("none of its 2 targets was scored")
    assert "scene 0 target 0: RuntimeError: boom" in reasons["graspit"]
    assert "rerun `ddgc-bench run`" in reasons["graspit"]
    assert "older ddgc-bench" in reasons["ddgc"] and "`ddgc-bench run`" in reasons["ddgc"]
    for reason in reasons.values():  # no internals: record keys, runner duties
        assert "record[" not in reason and "top_grasps" not in reason and "world_T_hand" not in reason
