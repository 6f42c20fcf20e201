"""EGAD, KIT and YCB importers on tiny fixtures in the real layouts; bad objects are skipped."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from ddgc_bench import config
from ddgc_bench.errors import InputError, MeshError
from ddgc_bench.objects import (ImportProgress, NothingImportedError, get_object_set,
                                import_objects, library_records)
from tests.objects._fixtures import box, textured_box, write_obj, write_textured_obj


@pytest.fixture
def library(tmp_path, monkeypatch):
    """A private, empty object library for one test."""
    home = tmp_path / "home"
    monkeypatch.setenv("DDGC_BENCH_HOME", str(home))
    return home / "objects"


def _egad_tree(root):
    write_obj(root / "egad_train_set" / "0001.obj", box((0.1, 0.06, 0.05)))
    write_obj(root / "egad_train_set" / "0002.obj", trimesh.creation.icosphere(2, 0.04))
    write_obj(root / "egad_eval_set" / "A0.obj", box((0.05, 0.1, 0.07), offset=(0.2, 0, 0)))
    write_obj(root / "egad_eval_set" / "A0_simplified.obj", box((0.01, 0.01, 0.01)))
    write_obj(root / "egad_eval_set" / "G6.obj", trimesh.creation.capsule(0.06, 0.02))
    return root


def test_egad_import(tmp_path, library):
    summary = import_objects("egad", _egad_tree(tmp_path / "egad"))
    assert sorted(summary.imported) == ["egad:train:0001", "egad:train:0002", "egad:val:A0",
                                        "egad:val:G6"]
    assert summary.skipped == []
    recs = library_records("egad")
    a0 = recs["egad:val:A0"]
    assert a0.real and a0.source == "egad"
    np.testing.assert_allclose(sorted(a0.extents), [0.05, 0.07, 0.1], atol=1e-6)
    mesh = a0.mesh()
    assert mesh.is_watertight
    np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-7)
    prov = json.loads((library / "egad" / "val" / "A0" / "provenance.json").read_text())
    assert prov["original_file"].endswith("A0.obj") and prov["com_offset"][0] == pytest.approx(-0.2)


def test_kit_import_millimetres_and_preference(tmp_path, library):
    root = tmp_path / "kit"
    write_obj(root / "Amicelli" / "Amicelli_800.obj", box((100.0, 50.0, 30.0)))
    write_obj(root / "Amicelli" / "Amicelli_5k.obj", box((120.0, 50.0, 30.0)))
    write_obj(root / "Amicelli" / "Amicelli_Orig.obj", box((140.0, 50.0, 30.0)))
    write_obj(root / "BakingSoda" / "meshes" / "BakingSoda_25k.obj", box((90.0, 60.0, 40.0)))
    write_obj(root / "BakingSoda" / "meshes" / "BakingSoda_Orig.obj", box((10.0, 60.0, 40.0)))
    summary = import_objects("kit", root)
    assert sorted(summary.imported) == ["kit:Amicelli", "kit:BakingSoda"]
    recs = library_records("kit")
    np.testing.assert_allclose(recs["kit:Amicelli"].extents.max(), 0.12, atol=1e-6)  # 5k, mm→m
    np.testing.assert_allclose(recs["kit:BakingSoda"].extents.max(), 0.09, atol=1e-6)  # 25k
    assert recs["kit:Amicelli"].provenance["scale_applied"] == [0.001] * 3


def test_ycb_import_keeps_texture(tmp_path, library):
    root = tmp_path / "ycb"
    write_textured_obj(root / "025_mug" / "google_16k", textured_box())
    write_obj(root / "011_banana" / "google_16k" / "textured.obj", box((0.19, 0.04, 0.04)))
    summary = import_objects("ycb", root)
    assert sorted(summary.imported) == ["ycb:011_banana", "ycb:025_mug"]
    mug = library_records("ycb")["ycb:025_mug"]
    assert mug.texture is not None and mug.texture.is_file()
    assert mug.texture.name == "texture_map.png"
    assert mug.visual_path is not None and mug.visual_path.is_file()
    visual = trimesh.load(mug.visual_path, force="mesh", process=False)
    np.testing.assert_allclose(visual.bounds, mug.mesh().bounds, atol=1e-6)
    assert isinstance(visual.visual, trimesh.visual.TextureVisuals)


def test_bad_object_is_skipped_and_reported_rest_kept(tmp_path, library):
    root = _egad_tree(tmp_path / "egad")
    (root / "egad_train_set" / "0003.obj").write_text("not a mesh at all\n")
    write_obj(root / "egad_train_set" / "0004.obj", box((4.0, 3.0, 2.0)))  # absurd: 4 m
    summary = import_objects("egad", root)
    assert len(summary.imported) == 4
    skipped = dict(summary.skipped)
    assert set(skipped) == {"train:0003", "train:0004"}
    assert "0003.obj" in skipped["train:0003"] and "not a mesh" in skipped["train:0003"]
    assert "ambiguous" in skipped["train:0004"] or "absurd" in skipped["train:0004"]
    assert any("skipped train:0003" in line for line in summary.lines())
    assert len(library_records("egad")) == 4


def test_reimport_is_idempotent_and_sees_changes(tmp_path, library):
    root = _egad_tree(tmp_path / "egad")
    first = import_objects("egad", root)
    prov = library / "egad" / "train" / "0001" / "provenance.json"
    before = prov.read_bytes()
    second = import_objects("egad", root)
    assert second.imported == [] and sorted(second.unchanged) == sorted(first.imported)
    assert prov.read_bytes() == before
    write_obj(root / "egad_train_set" / "0001.obj", box((0.09, 0.06, 0.05)))
    third = import_objects("egad", root)
    assert third.imported == ["egad:train:0001"]
    np.testing.assert_allclose(library_records("egad")["egad:train:0001"].extents.max(), 0.09)


def test_import_input_errors(tmp_path, library):
    with pytest.raises(InputError, match="did you mean 'kit'"):
        import_objects("kitt", tmp_path)
    with pytest.raises(InputError, match="not a folder"):
        import_objects("ycb", tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no ycb objects"):
        import_objects("ycb", tmp_path / "empty")


def test_real_objects_replace_their_stand_ins(tmp_path, library):
    write_obj(tmp_path / "ycb" / "025_mug" / "google_16k" / "textured.obj", box((0.1, 0.08, 0.1)))
    import_objects("ycb", tmp_path / "ycb")
    write_obj(tmp_path / "kit" / "Amicelli" / "Amicelli_5k.obj", box((120.0, 50.0, 30.0)))
    import_objects("kit", tmp_path / "kit")
    write_obj(tmp_path / "egad" / "t" / "0001.obj", box((0.1, 0.06, 0.05)))
    import_objects("egad", tmp_path / "egad")

    train = get_object_set("train")
    assert len(train) == 138
    assert train.provenance_summary()["real"] == 2
    mug = train.get("ycb:025_mug")
    assert mug.real and mug.id == "ycb:025_mug"
    assert "pyb-household:mug" not in train.ids
    assert "egad:train:0001" in train.ids and "egad-gen:train:0119" not in train.ids

    kit = get_object_set("kit")
    assert len(kit) == 152 and kit[0].id == "kit:Amicelli" and kit[0].real
    assert sum(r.real for r in kit) == 1


def _open_box(extents=(0.08, 0.05, 0.03)) -> trimesh.Trimesh:
    """A box without its top face pair: a hole that sanitising must close."""
    m = box(extents)
    m.update_faces(np.where(m.face_normals[:, 2] < 0.9)[0])
    m.remove_unreferenced_vertices()
    return m


def test_nothing_imported_is_one_line_error_naming_folder_and_reason(tmp_path, library):
    root = tmp_path / "egad"
    (root / "A0.obj").parent.mkdir(parents=True)
    (root / "A0.obj").write_text("not a mesh at all\n")
    with pytest.raises(NothingImportedError) as exc:
        import_objects("egad", root)
    msg = str(exc.value)
    assert isinstance(exc.value, MeshError) and "\n" not in msg
    assert msg.startswith(f"{root}: nothing imported") and "A0.obj: not a mesh" in msg
    assert "fix or replace" in msg
    assert exc.value.summary.skipped[0][0] == "val:A0" and exc.value.summary.imported == []


def test_unchanged_objects_are_not_nothing_imported(tmp_path, library):
    root = tmp_path / "egad"
    write_obj(root / "A0.obj", box())
    import_objects("egad", root)
    again = import_objects("egad", root)  # nothing new, but the object is there: no error
    assert again.unchanged == ["egad:val:A0"] and again.imported == []


def test_every_repair_is_in_the_summary(tmp_path, library):
    root = tmp_path / "kit"
    write_obj(root / "Amicelli" / "Amicelli_5k.obj", box((120.0, 50.0, 30.0)))  # millimetres
    write_obj(root / "Cup" / "Cup_5k.obj", _open_box((80.0, 70.0, 90.0)))  # mm and a hole
    summary = import_objects("kit", root)
    assert any(a.startswith("rescaled mm → m (×0.001") for a in summary.repairs["kit:Amicelli"])
    cup = summary.repairs["kit:Cup"]
    assert any(a.startswith("rescaled mm → m") for a in cup) and "filled holes" in cup
    lines = summary.lines()
    assert any(line.startswith("  repaired kit:Cup: rescaled mm → m") and "filled holes" in line
               for line in lines)
    prov = library_records("kit")["kit:Cup"].provenance
    assert prov["sanitize"] == cup


def test_large_mesh_is_warned_about_with_a_line_per_stage(tmp_path, library, monkeypatch, caplog):
    monkeypatch.setattr(config, "DEFAULT_IMPORT", config.ImportConfig(large_mesh_faces=100))
    root = tmp_path / "egad"
    write_obj(root / "A0.obj", trimesh.creation.icosphere(2, 0.04))  # 320 faces: large here
    write_obj(root / "A1.obj", box())  # 12 faces: not large

    class Recorder(ImportProgress):
        def __init__(self):
            self.events = []

        def start(self, total):
            self.events.append(("start", total))

        def stage(self, line):
            self.events.append(("stage", line))

        def done(self, object_id):
            self.events.append(("done", object_id))

    rec = Recorder()
    with caplog.at_level("WARNING"):
        import_objects("egad", root, progress=rec)
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 1
    assert "A0.obj: 320 faces, over 100" in warnings[0] and "--max-faces" in warnings[0]
    assert rec.events[0] == ("start", 2) and rec.events[-1] == ("done", "egad:val:A1")
    stages = [line for kind, line in rec.events if kind == "stage"]
    assert len(stages) >= 3 and all("A0.obj: " in line and "faces)" in line for line in stages)
    assert any("closing holes" in line for line in stages)


def test_max_faces_decimates_into_a_valid_library_object(tmp_path, library):
    root = tmp_path / "egad"
    sphere = trimesh.creation.icosphere(4, 0.04)  # 5,120 faces
    write_obj(root / "A0.obj", sphere)
    summary = import_objects("egad", root, max_faces=500)
    assert any(a.startswith("decimated 5,120 → ") for a in summary.repairs["egad:val:A0"])
    rec = library_records("egad")["egad:val:A0"]
    mesh = rec.mesh()
    assert 100 < len(mesh.faces) <= 500
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    np.testing.assert_allclose(mesh.volume, sphere.volume, rtol=0.03)
    np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-7)
    assert rec.provenance["max_faces"] == 500 and rec.provenance["n_faces"] == len(mesh.faces)
    # the same setting is up to date; another one re-imports
    assert import_objects("egad", root, max_faces=500).unchanged == ["egad:val:A0"]
    assert import_objects("egad", root).imported == ["egad:val:A0"]
    assert len(library_records("egad")["egad:val:A0"].mesh().faces) == 5120


def test_max_faces_too_small_is_input_error(tmp_path, library):
    write_obj(tmp_path / "egad" / "A0.obj", box())
    with pytest.raises(InputError, match="max_faces 10 is too small"):
        import_objects("egad", tmp_path / "egad", max_faces=10)
