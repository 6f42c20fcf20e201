"""A results folder follows its dataset when it moves, and refuses another one in its place."""

from __future__ import annotations

import json
import shutil

import pytest

from ddgc_bench.data import generate_dataset
from ddgc_bench.data.reader import open_dataset
from ddgc_bench.errors import InputError
from ddgc_bench.runner.dataset_ref import dataset_identity, dataset_path
from ddgc_bench.runner.run import RunConfig, load_records, record_placements, run_benchmark
from tests.runner._util import GEN


def _content(records):
    return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in records]


def _half_done(made, tmp_path):
    """A copy of the run with its second shard lost (as after kill -9), and a copy of its dataset."""
    root, cfg = made
    shutil.copytree(root / "ds", tmp_path / "ds")
    shutil.copytree(root / "run", tmp_path / "run")
    (tmp_path / "run" / "targets-00001.json").unlink()
    doc = json.loads((tmp_path / "run" / "run.json").read_text())
    doc["config"]["data"] = str(tmp_path / "ds")
    doc["dataset"]["path"] = str(tmp_path / "ds")
    (tmp_path / "run" / "run.json").write_text(json.dumps(doc))
    return tmp_path / "run", RunConfig(**{**cfg.__dict__, "data": str(tmp_path / "ds")})


def test_the_run_records_its_dataset_identity_and_path(made):
    root, cfg = made
    doc = json.loads((root / "run" / "run.json").read_text())
    with open_dataset(root / "ds") as ds:
        assert doc["dataset"]["identity"] == dataset_identity(ds)
    assert doc["dataset"]["path"] == dataset_path(root / "ds") and "moves" not in doc["dataset"]


def test_a_folder_made_before_identities_resumes_in_place_and_gains_one(made, tmp_path):
    """A run.json of before: the dataset's resolved path (through a symlink here), no identity."""
    out, here = _half_done(made, tmp_path)
    (tmp_path / "link").symlink_to(tmp_path / "ds")
    doc = json.loads((out / "run.json").read_text())
    del doc["dataset"]["identity"]
    (out / "run.json").write_text(json.dumps(doc))
    linked = RunConfig(**{**here.__dict__, "data": str(tmp_path / "link")})
    assert run_benchmark(out, linked).shards_done_now == 1
    after = json.loads((out / "run.json").read_text())
    assert after["dataset"]["identity"] == json.loads((made[0] / "run" / "run.json").read_text())["dataset"]["identity"]
    assert after["dataset"]["path"] == str(tmp_path / "link") and "moves" not in after["dataset"]  # same folder


def test_a_moved_dataset_resumes_and_the_move_is_recorded(made, tmp_path):
    root, cfg = made
    out, here = _half_done(made, tmp_path)
    shutil.move(tmp_path / "ds", tmp_path / "elsewhere")
    moved = RunConfig(**{**here.__dict__, "data": str(tmp_path / "elsewhere")})
    summary = run_benchmark(out, moved)
    assert (summary.shards_done_before, summary.shards_done_now) == (1, 1)
    assert _content(load_records(out)) == _content(load_records(root / "run"))
    doc = json.loads((out / "run.json").read_text())
    assert doc["config"]["data"] == str(tmp_path / "elsewhere")
    assert doc["dataset"]["path"] == str(tmp_path / "elsewhere")
    (move,) = doc["dataset"]["moves"]
    assert move["from"] == str(tmp_path / "ds") and move["to"] == str(tmp_path / "elsewhere")
    assert run_benchmark(out, moved).shards_done_now == 0  # and from there on it is its place


def test_the_same_dataset_regenerated_elsewhere_is_accepted(made, tmp_path):
    out, here = _half_done(made, tmp_path)
    generate_dataset(tmp_path / "again", GEN)  # same config and seed: the same scenes
    assert run_benchmark(out, RunConfig(**{**here.__dict__, "data": str(tmp_path / "again")})).shards_done_now == 1
    assert _content(load_records(out)) == _content(load_records(made[0] / "run"))  # the same records


def test_another_dataset_at_the_new_path_is_refused_and_nothing_changes(made, tmp_path):
    out, here = _half_done(made, tmp_path)
    shutil.copytree(made[0] / "other", tmp_path / "other")
    before = (out / "run.json").read_bytes()
    with pytest.raises(InputError, match=r"was made on the dataset .*ds; .*other is another dataset \(identity"):
        run_benchmark(out, RunConfig(**{**here.__dict__, "data": str(tmp_path / "other")}))
    assert (out / "run.json").read_bytes() == before and not (out / "targets-00001.json").exists()


def test_a_dataset_replaced_at_its_path_is_refused(made, tmp_path):
    out, here = _half_done(made, tmp_path)
    shutil.rmtree(tmp_path / "ds")
    shutil.copytree(made[0] / "other", tmp_path / "ds")
    with pytest.raises(InputError, match="and the dataset there has changed"):
        run_benchmark(out, here)


def test_a_folder_without_identity_is_checked_on_its_records(made, tmp_path, monkeypatch):
    """Folders made before identities were recorded: a move is accepted when the finished records'
    objects are where the dataset has them, and refused when they are not."""
    out, here = _half_done(made, tmp_path)
    doc = json.loads((out / "run.json").read_text())
    del doc["dataset"]["identity"]
    (out / "run.json").write_text(json.dumps(doc))
    first = [(r["scene"], r["target"], r["object_id"]) for r in load_records(made[0] / "run")[:2]]
    assert record_placements(out, doc["shards"]) == first  # the intact shard's records only
    shutil.copytree(tmp_path / "ds", tmp_path / "copy")

    import ddgc_bench.runner.dataset_ref as ref

    monkeypatch.setattr(ref, "record_difference", lambda there, now: None)  # only the records can tell
    wrong = [(0, 0, "household:not-this-one")]
    with pytest.raises(InputError, match="scene 0 object 0 is .* here, household:not-this-one in the results"):
        ref.follow_dataset(out, json.loads((out / "run.json").read_text()), {**doc["config"], "data": "x"},
                           {"path": str(tmp_path / "copy"), "identity": "i"}, lambda: wrong)
    monkeypatch.undo()
    run_benchmark(out, RunConfig(**{**here.__dict__, "data": str(tmp_path / "copy")}))
    after = json.loads((out / "run.json").read_text())["dataset"]
    assert after["path"] == str(tmp_path / "copy") and after["identity"]  # checked, so now recorded


def test_another_configuration_besides_the_move_is_still_refused(made, tmp_path):
    out, here = _half_done(made, tmp_path)
    shutil.move(tmp_path / "ds", tmp_path / "elsewhere")
    with pytest.raises(InputError, match="another configuration.*data: .*n_grasps"):
        run_benchmark(out, RunConfig(**{**here.__dict__, "data": str(tmp_path / "elsewhere"), "n_grasps": 5}))


def test_the_report_finds_a_moved_dataset_and_shows_paths_from_the_working_directory(made, tmp_path, monkeypatch):
    from ddgc_bench.report.provenance import run_provenance, shown_path
    from ddgc_bench.report.tables import load_results

    root, cfg = made
    monkeypatch.chdir(tmp_path)
    shutil.copytree(root / "ds", tmp_path / "datasets" / "ds")
    shutil.copytree(root / "run", tmp_path / "run")
    doc = json.loads((tmp_path / "run" / "run.json").read_text())
    doc["config"]["data"] = "datasets/ds"  # as typed, relative; the recorded path is gone
    doc["dataset"]["path"] = str(tmp_path / "gone")
    (tmp_path / "run" / "run.json").write_text(json.dumps(doc))
    (r,) = load_results([tmp_path / "run"])
    assert r.dataset_path == str(tmp_path / "datasets" / "ds")
    prov = run_provenance(r)
    assert prov["dataset"]["path"] == "datasets/ds"
    assert prov["dataset"]["gen_command"].endswith("--out datasets/ds") and prov["dataset"]["seed"] == GEN.seed
    assert shown_path("/elsewhere/x") == "/elsewhere/x" and shown_path("rel/x") == "rel/x"

    doc["dataset"]["identity"] = "0" * 64  # another dataset there: not taken for it
    (tmp_path / "run" / "run.json").write_text(json.dumps(doc))
    assert load_results([tmp_path / "run"])[0].dataset_path == str(tmp_path / "gone")


def test_each_recorded_difference_is_named():
    from ddgc_bench.runner.dataset_ref import record_difference

    objs = [{"id": "s:a", "real": False}, {"id": "s:b", "real": False}]
    base = {"identity": "1" * 64, "object_set": "s", "object_set_manifest": objs, "meshes": {"s:a": "x"}}
    assert record_difference(base, dict(base)) is None
    assert "identity 111111111111 there, 222222222222 here" in record_difference(base, {**base, "identity": "2" * 64})
    old = {k: v for k, v in base.items() if k != "identity"}  # made before identities: the rest decides
    assert record_difference(old, {**base, "identity": "2" * 64}) is None
    assert "object set 's' there, 't' here" in record_difference(old, {**base, "object_set": "t"})
    assert "objects differ (s:b)" in record_difference(old, {**base, "object_set_manifest": objs[:1]})
    assert "other stored meshes (s:a)" in record_difference(old, {**base, "meshes": {"s:a": "y"}})
