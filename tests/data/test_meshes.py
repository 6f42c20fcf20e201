"""The object meshes as a dataset artifact: every used mesh stored (exact, deterministic,
content-addressed) with its sha256, scale and provenance in the manifest; a dataset copied to a
clean machine runs, reports and exports without making any object; ``verify`` names a tampered
or missing mesh and the same ``gen`` restores it; a dataset made before datasets carried their
meshes still reads, and the same ``gen`` adds them."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest

from ddgc_bench.data import GenConfig, generate_dataset, open_dataset
from ddgc_bench.data import manifest as manifest_mod
from ddgc_bench.data import meshes as meshes_mod
from ddgc_bench.data.meshes import mesh_bytes, mesh_from_bytes
from ddgc_bench.data.verify import require_intact, verify_dataset
from ddgc_bench.errors import DataError
from ddgc_bench.objects import get_object_set, household_record
from ddgc_bench.objects.sources import mesh_origin, pybullet_data_dir, pybullet_data_texture
from ddgc_bench.runner import run as run_mod
from ddgc_bench.runner.run import RunConfig, load_records, run_benchmark
from tests.data._util import dataset_content, write_manifest

CFG = GenConfig(object_set="household", levels=(1, 2), scenes_per_level=1, seed=2,
                image_size=48, scenes_per_shard=1, grasps=False)
RUN = dict(method="random", n_grasps=6, n_timing=2, top_k=3, targets_per_shard=2)


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _used(path) -> set[str]:
    with open_dataset(path) as ds:
        return {oid for i in ds.indices for oid in ds.scene(i, images=False, grasps=False).object_ids}


def _content(records):
    return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in records]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    path = tmp_path_factory.mktemp("meshes") / "ds"
    generate_dataset(path, CFG)
    return path


@pytest.fixture(scope="module")
def here(made, tmp_path_factory):
    """The run on the dataset where it was made (this machine's object library)."""
    out = tmp_path_factory.mktemp("meshes") / "run"
    run_benchmark(out, RunConfig(data=str(made), **RUN))
    return load_records(out)


def test_a_mesh_file_is_exact_and_deterministic():
    rec = household_record("duck")
    mesh = rec.mesh()
    data = mesh_bytes(mesh.vertices, mesh.faces)
    assert mesh_bytes(mesh.vertices.copy(), mesh.faces.astype(np.int32)) == data
    back = mesh_from_bytes(data, "test", rec.content_key)
    assert back.vertices.dtype == np.float64 and back.faces.dtype == np.int64
    assert back.vertices.tobytes() == mesh.vertices.tobytes()
    assert back.faces.tobytes() == np.asarray(mesh.faces, np.int64).tobytes()
    with pytest.raises(DataError, match="content key"):
        mesh_from_bytes(data, "test", "0" * 64)
    with pytest.raises(DataError, match="not a readable object mesh file"):
        mesh_from_bytes(data[:100], "test")


def test_the_manifest_records_each_used_mesh_with_sha256_scale_and_provenance(made):
    doc = json.loads((made / "manifest.json").read_text())
    assert doc["schema_version"] == 2 and set(doc["meshes"]) == _used(made)
    library = get_object_set("household")
    for oid, e in doc["meshes"].items():
        path = made / e["file"]
        assert e["file"] == f"meshes/{e['sha256']}.npz" and _sha(path) == e["sha256"]
        assert e["bytes"] == path.stat().st_size
        rec = library.get(oid)
        assert e["content_key"] == rec.content_key and (e["source"], e["real"]) == ("pyb-household", False)
        assert (e["vertices"], e["faces"]) == (len(rec.mesh().vertices), len(rec.mesh().faces))
        assert len(e["scale"]) == 3 and all(s > 0 for s in e["scale"])
        prov = e["provenance"]
        assert prov["kind"] == "pybullet_data" and prov["original_file"].startswith("pybullet_data/")
        source = pybullet_data_dir() / prov["original_file"].removeprefix("pybullet_data/")
        assert prov["original_sha256"] == _sha(source)
    assert sorted(p.name for p in (made / "meshes").iterdir()) == sorted(
        {e["file"].split("/")[1] for e in doc["meshes"].values()})
    assert verify_dataset(made).ok and not verify_dataset(made).notes
    with open_dataset(made) as ds:
        objects = ds.summary()["objects"]
    assert objects["meshes_stored"] == objects["used"] == len(doc["meshes"])
    assert objects["mesh_bytes"] == sum(p.stat().st_size for p in (made / "meshes").iterdir())


def test_the_provenance_of_a_generated_mesh_and_of_a_texture():
    from ddgc_bench.objects.sources import egad_gen_record

    rec = egad_gen_record("val", "X", 12)
    prov = mesh_origin(rec, rec.mesh())
    assert prov["kind"] == "generated" and prov["scale"] is None and prov["seed"] == 12
    assert len(prov["generator_sha256"]) == 64 and prov["max_extent_m"] == pytest.approx(0.10)
    duck = household_record("duck")
    texture = mesh_origin(duck, duck.mesh())["texture"]
    assert texture["file"] == "pybullet_data/duckCM.png"
    assert pybullet_data_texture(texture) == duck.texture
    assert pybullet_data_texture({**texture, "sha256": "0" * 64}) is None


@pytest.fixture
def clean_machine(tmp_path, monkeypatch):
    """A fresh HOME, empty library and cache, nothing memoised, and no way to make an object: any
    use of an object set or of the mesh cache fails the test."""
    for var, sub in (("HOME", "home"), ("DDGC_BENCH_HOME", "home/library"), ("DDGC_BENCH_CACHE", "home/cache"),
                     ("XDG_DATA_HOME", "home/data"), ("XDG_CACHE_HOME", "home/xdg-cache")):
        monkeypatch.setenv(var, str(tmp_path / sub))
    (tmp_path / "home").mkdir()
    monkeypatch.setattr(manifest_mod, "_WORKER_SETS", {})
    monkeypatch.setattr(meshes_mod, "_SETS", {})
    monkeypatch.setattr(run_mod, "_worker_cache", {})

    def no_objects(*args, **kwargs):
        raise AssertionError("an object was made or looked up in the object library")

    import ddgc_bench.objects as objects_pkg
    from ddgc_bench.objects import cache, egad_gen, sets

    monkeypatch.setattr(sets, "get_object_set", no_objects)
    monkeypatch.setattr(objects_pkg, "get_object_set", no_objects, raising=False)
    monkeypatch.setattr(cache, "cached_mesh", no_objects)
    monkeypatch.setattr(egad_gen, "generate_mesh", no_objects)
    return tmp_path / "home"


def test_a_copied_dataset_runs_clears_reports_and_exports_on_a_clean_machine(made, here, tmp_path, clean_machine):
    from ddgc_bench.data.build import scene_config_for
    from ddgc_bench.report.build import write_report
    from ddgc_bench.report.exports.graspit import export_graspit_worlds
    from ddgc_bench.runner.clearance import ClearConfig, clear_benchmark, load_episodes
    from ddgc_bench.scenes.generate import render_view, scene_view

    copy = tmp_path / "elsewhere" / "ds"
    shutil.copytree(made, copy)
    out = tmp_path / "run"
    summary = run_benchmark(out, RunConfig(data=str(copy), **RUN))
    records = load_records(out)
    assert not summary.failures and _content(records) == _content(here)
    doc = json.loads((out / "run.json").read_text())
    assert doc["dataset"]["meshes"] == {k: e["sha256"] for k, e in
                                        json.loads((copy / "manifest.json").read_text())["meshes"].items()}
    report = write_report([out], tmp_path / "report", n_boot=20, renders=1, render_size=48)
    assert report["renders"]["items"] and not report["renders"]["skipped"]
    worlds = export_graspit_worlds(tmp_path / "worlds", data=copy)
    assert len(worlds["objects"]) == len(_used(copy))
    cleared = clear_benchmark(tmp_path / "clear", ClearConfig(method="random", data=str(copy), n_grasps=4,
                                                              n_timing=1, levels=(2,)))
    assert cleared.scenes_done_now == 1 and all(e["ok"] for e in load_episodes(tmp_path / "clear"))
    with open_dataset(copy) as ds:  # clear's re-rendering from the stored meshes is the scene's own
        for sc in (ds.scene(i, grasps=False) for i in ds.indices):
            view = scene_view(ds.objects(), sc, scene_config_for(ds.config))
            rgb, depth, masks = render_view(view, range(sc.level), sc.world_T_object)
            assert view.looks_recovered and np.array_equal(rgb, sc.rgb) and np.array_equal(depth, sc.depth)
    library, cache = clean_machine / "library", clean_machine / "cache"
    assert not library.exists() and not (cache / "objects" / "mesh").exists()
    assert not (cache / "grasps").exists()


def _tampered(made, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(made, bad)
    entries = json.loads((bad / "manifest.json").read_text())["meshes"]
    (flipped_id, flipped), (gone_id, gone) = sorted(entries.items())[:2]
    data = bytearray((bad / flipped["file"]).read_bytes())
    data[len(data) // 2] ^= 0x01
    (bad / flipped["file"]).write_bytes(bytes(data))
    (bad / gone["file"]).unlink()
    return bad, (bad / flipped["file"], flipped_id), (bad / gone["file"], gone_id)


def test_verify_names_a_tampered_and_a_missing_mesh_and_gen_restores_them(made, tmp_path):
    bad, (flipped, flipped_id), (gone, gone_id) = _tampered(made, tmp_path)
    report = verify_dataset(bad)
    assert len(report.problems) == 2 and not report.ok
    by_file = {p.split(":")[0]: p for p in report.problems}
    assert f"mesh of {flipped_id} corrupt (sha256 differs from the manifest)" in by_file[str(flipped)]
    assert f"mesh of {gone_id} missing" in by_file[str(gone)]
    for line in report.problems:
        assert "\n" not in line and "run the same `ddgc-bench gen` command again to restore it" in line
    with pytest.raises(DataError, match="corrupt|missing"):
        require_intact(bad)  # run, clear and score refuse it
    before = dataset_content(bad)
    summary = generate_dataset(bad, CFG)  # the same command restores them
    assert summary.made == [] and verify_dataset(bad).ok
    assert _sha(flipped) == _sha(made / flipped.relative_to(bad)) and gone.is_file()
    assert dataset_content(bad) == before


def test_a_worker_with_another_mesh_than_the_stored_one_is_refused(made, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(made, other)
    doc = json.loads((other / "manifest.json").read_text())
    doc.pop("digest")
    oid = next(iter(doc["meshes"]))
    doc["meshes"][oid]["content_key"] = "f" * 64  # as if made with another mesh of the object
    for s in doc["shards"]:
        s.update(sha256=None, bytes=None, stats=None, finished=None)  # all remade
    write_manifest(other, doc)
    assert any("content key" in p for p in verify_dataset(other, unfinished=False).problems)
    with pytest.raises(DataError) as exc:
        generate_dataset(other, CFG)
    assert "\n" not in str(exc.value) and f"object {oid}: the dataset stores its mesh" in str(exc.value)


def test_a_dataset_made_before_datasets_carried_meshes_reads_and_gen_adds_them(made, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(made, old)
    doc = json.loads((old / "manifest.json").read_text())
    meshes = doc.pop("meshes")
    doc.pop("digest")
    write_manifest(old, {**doc, "schema_version": 1})
    shutil.rmtree(old / "meshes")
    with open_dataset(old) as ds:
        assert ds.meshes == {} and ds.objects() is manifest_mod.worker_object_set("household")
        scene = ds.scene(ds.indices[-1], images=False)
        assert [ds.objects().get(o).content_key for o in scene.object_ids] == \
            [meshes[o]["content_key"] for o in scene.object_ids]
    report = verify_dataset(old)
    assert report.ok and any("no stored mesh" in n and "ddgc-bench gen" in n for n in report.notes)
    before = dataset_content(old)
    summary = generate_dataset(old, CFG)
    doc = json.loads((old / "manifest.json").read_text())
    assert summary.made == [] and doc["schema_version"] == 2 and doc["meshes"] == meshes
    assert dataset_content(old) == before and verify_dataset(old).ok and not verify_dataset(old).notes


def test_a_manifest_of_an_unknown_version_is_refused(made, tmp_path):
    future = tmp_path / "future"
    shutil.copytree(made, future)
    doc = json.loads((future / "manifest.json").read_text())
    doc.pop("digest")
    write_manifest(future, {**doc, "schema_version": 3})
    with pytest.raises(DataError, match="schema version 3, this ddgc-bench reads versions 1, 2"):
        open_dataset(future)
