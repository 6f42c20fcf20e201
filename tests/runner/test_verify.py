"""``ddgc-bench verify`` on a results folder: its units' checksums and its dataset."""

from __future__ import annotations

import json
import shutil

from ddgc_bench.runner.verify import verify_results
from tests.cli._util import run


def _copy(made, tmp_path):
    root, _ = made
    shutil.copytree(root / "ds", tmp_path / "ds")
    shutil.copytree(root / "run", tmp_path / "run")
    doc = json.loads((tmp_path / "run" / "run.json").read_text())
    doc["config"]["data"] = doc["dataset"]["path"] = str(tmp_path / "ds")
    (tmp_path / "run" / "run.json").write_text(json.dumps(doc))
    return tmp_path / "run"


def test_an_intact_folder_on_its_dataset_is_ok(made, tmp_path, capsys):
    out = _copy(made, tmp_path)
    rep = verify_results(out)
    assert rep.ok and (rep.kind, rep.method, rep.object_set) == ("run", "random", "household")
    assert (rep.units, rep.finished, rep.intact) == (2, 2, 2) and rep.dataset == str(tmp_path / "ds")
    code, stdout, _ = run(["verify", str(out)], capsys)
    assert code == 0 and stdout.startswith(f"OK {out}: run of random on household, 2/2 shards finished")


def test_corrupt_missing_and_unfinished_units_are_named(made, tmp_path, capsys):
    out = _copy(made, tmp_path)
    (out / "targets-00000.json").write_text("{garbage")
    doc = json.loads((out / "run.json").read_text())
    doc["shards"].append({**doc["shards"][1], "index": 2, "file": "targets-00002.json", "sha256": None})
    (out / "run.json").write_text(json.dumps(doc))
    rep = verify_results(out)
    assert rep.problems == [f"{out / 'targets-00000.json'}: corrupt (sha256 differs from run.json)"]
    assert rep.intact == 1 and any("1 of 3 shards not finished" in n for n in rep.notes)
    (out / "targets-00001.json").unlink()
    code, stdout, stderr = run(["verify", str(out)], capsys)
    assert code == 4 and "targets-00001.json: missing" in stdout and "2 problem(s)" in stderr


def test_another_dataset_under_its_name_fails_and_a_missing_one_is_a_note(made, tmp_path):
    out = _copy(made, tmp_path)
    shutil.rmtree(tmp_path / "ds")
    rep = verify_results(out)
    assert rep.ok and rep.dataset is None and any("is not here" in n for n in rep.notes)
    shutil.copytree(made[0] / "other", tmp_path / "ds")
    rep = verify_results(out)
    assert not rep.ok and "not the dataset this folder was made on (identity" in rep.problems[0]


def test_a_foreign_document_is_one_error_line(tmp_path, capsys):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "run.json").write_text(json.dumps({"schema": "something-else"}))
    code, _, stderr = run(["verify", str(tmp_path / "r")], capsys)
    assert code == 4 and "not a ddgc-bench run file" in stderr and "Traceback" not in stderr
