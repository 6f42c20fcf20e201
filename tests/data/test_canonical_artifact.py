"""The canonical grasps as a dataset artifact: exact, deterministic files listed in the manifest,
checked by ``verify``, repaired and (for older datasets) added by the same ``gen`` command."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

pytest.importorskip("ddgc_bench.grasps.canonical")

from ddgc_bench.data import GenConfig, generate_dataset, open_dataset  # noqa: E402
from ddgc_bench.data.canonical import grasp_set_bytes, grasp_set_from_bytes  # noqa: E402
from ddgc_bench.data.grasping import canonical_for, canonical_key_for  # noqa: E402
from ddgc_bench.data.manifest import set_difference  # noqa: E402
from ddgc_bench.data.verify import verify_dataset  # noqa: E402
from ddgc_bench.errors import DataError  # noqa: E402
from ddgc_bench.objects import get_object_set  # noqa: E402
from tests.data._util import dataset_content, write_manifest  # noqa: E402

TINY = {"n_directions": 6, "n_rolls": 2, "standoffs": [0.02], "spreads": [0.0]}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    d = tmp_path_factory.mktemp("canon")
    (d / "two.toml").write_text('name = "two"\n'
                                'objects = ["pyb-household:cube", "pyb-household:toy_cylinder"]\n')
    cfg = GenConfig(object_set=str(d / "two.toml"), levels=(1, 2), scenes_per_level=1,
                    image_size=16, scenes_per_shard=1, grasps=True, grasp_params=TINY)
    generate_dataset(d / "ds", cfg)
    return d / "ds", cfg


def test_a_grasp_set_file_is_exact_and_deterministic(made):
    _, cfg = made
    rec = get_object_set(cfg.object_set)[0]
    gs = canonical_for(rec, TINY)
    key = canonical_key_for(rec, TINY)
    data = grasp_set_bytes(gs, rec.id, key)
    assert grasp_set_bytes(gs, rec.id, key) == data
    back = grasp_set_from_bytes(data, "test", key)
    assert back.meta == gs.meta and back.frame == gs.frame and set(back.extra) == set(gs.extra)
    for name in ("poses", "dofs", "joints", "epsilon", "volume", "collision_free", "approach",
                 "roll", "standoff", "spread"):
        a, b = getattr(gs, name), getattr(back, name)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    for name, a in gs.extra.items():
        assert a.dtype == back.extra[name].dtype and np.array_equal(a, back.extra[name])
    assert grasp_set_bytes(back, rec.id, key) == data
    with pytest.raises(DataError, match="expected other"):
        grasp_set_from_bytes(data, "test", "other")


def test_the_manifest_lists_the_used_objects_and_verify_checks_them(made, tmp_path):
    path, _ = made
    doc = json.loads((path / "manifest.json").read_text())
    with open_dataset(path) as ds:
        used = {oid for i in ds.indices for oid in ds.scene(i, images=False, grasps=False).object_ids}
    assert set(doc["canonical"]) == used
    for oid, entry in doc["canonical"].items():
        gs = grasp_set_from_bytes((path / entry["file"]).read_bytes(), entry["file"], entry["key"])
        assert len(gs) == entry["grasps"] == 12 and gs.meta["object_id"] == oid
    assert verify_dataset(path).ok and not verify_dataset(path).notes
    bad = tmp_path / "bad"
    shutil.copytree(path, bad)
    victim = bad / next(iter(doc["canonical"].values()))["file"]
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0x01
    victim.write_bytes(bytes(data))
    report = verify_dataset(bad)
    assert len(report.problems) == 1 and str(victim) in report.problems[0]
    assert "corrupt" in report.problems[0] and "ddgc-bench gen" in report.problems[0]
    before = dataset_content(bad)
    generate_dataset(bad, GenConfig.from_json(doc["config"]))  # the same command repairs it
    assert verify_dataset(bad).ok and victim.read_bytes() == (path / victim.relative_to(bad)).read_bytes()
    assert dataset_content(bad) == before


def test_a_dataset_made_before_the_artifact_reads_and_gets_it_from_gen(made, tmp_path):
    path, _ = made
    old = tmp_path / "old"
    shutil.copytree(path, old)
    shutil.rmtree(old / "canonical")
    doc = json.loads((old / "manifest.json").read_text())
    expected = doc.pop("canonical")
    doc.pop("digest")
    write_manifest(old, doc)
    report = verify_dataset(old)
    assert report.ok and len(report.notes) == 1 and "the same `ddgc-bench gen` command adds it" in report.notes[0]
    with open_dataset(old) as ds:
        assert len(ds) == 2 and ds.scene(1).grasps
    summary = generate_dataset(old, GenConfig.from_json(doc["config"]))
    assert summary.made == [] and summary.grasp_objects == len(expected)
    assert json.loads((old / "manifest.json").read_text())["canonical"] == expected
    assert verify_dataset(old).ok and dataset_content(old) == dataset_content(path)


def test_an_object_set_that_differs_on_a_worker_is_named():
    here = [{"id": "egad-gen:val:A0", "real": False, "stands_in_for": "egad:val:A0"},
            {"id": "egad-gen:val:A1", "real": False, "stands_in_for": "egad:val:A1"}]
    there = [{"id": "egad:val:A0", "real": True, "stands_in_for": None}, here[1]]
    line = set_difference(here, there)
    assert "1 objects imported there but not in this worker's object library" in line
    assert "egad:val:A0" in line and "\n" not in line


def test_local_workers_read_the_artifact_made_up_front(made, tmp_path, monkeypatch):
    """Every object's canonical grasps made first (one job per object, as for a dataset that uses
    most of its set), then read by path by two local worker processes: the same dataset and
    artifact as when the shard jobs made them on demand in this process."""
    from ddgc_bench.data import build
    from ddgc_bench.jobs.executors import ProcessExecutor

    path, cfg = made
    real = build._canonical_jobs
    monkeypatch.setattr(build, "_canonical_jobs",
                        lambda m, objset, todo, only=None: real(m, objset, 10**6 if only is None
                                                                else todo, only))
    summary = generate_dataset(tmp_path / "two", cfg, ProcessExecutor(2))
    assert summary.grasp_objects == 2 and sorted(summary.made) == [0, 1]
    assert dataset_content(tmp_path / "two") == dataset_content(path)
    files = lambda p: {f.name: f.read_bytes() for f in (p / "canonical").glob("*.npz")}  # noqa: E731
    assert files(tmp_path / "two") == files(path)
