"""The ``ddgc-bench objects`` commands, run through the real console entry point."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from tests.cli._util import run
from tests.objects._fixtures import box, write_obj


def test_help_shows_defaults(capsys):
    code, out, _ = run(["objects", "list", "--help"], capsys)
    assert code == 0
    assert "[default: egad-val]" in out


def test_list_egad_val_has_49_objects_with_source_and_dims(capsys):
    code, out, _ = run(["objects", "list", "--set", "egad-val", "--json"], capsys)
    assert code == 0
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    assert len(rows) == 49
    assert len({r["id"] for r in rows}) == 49
    assert all(r["real"] is False and r["source"] == "egad-gen" for r in rows)  # no real EGAD imported
    ext = np.array([r["extents_mm"] for r in rows])
    assert np.allclose(ext.max(axis=1), 100.0, atol=0.15)  # EGAD rule: largest extent 10 cm
    code, table, _ = run(["objects", "list", "--set", "egad-val"], capsys)
    assert code == 0 and "49 objects (0 real, 49 stand-in)" in table


def test_show_writes_png_of_the_object(tmp_path, capsys):
    out_png = tmp_path / "obj.png"
    code, out, _ = run(["objects", "show", "egad-gen:val:A0", "--out", str(out_png), "--size", "96"],
                       capsys)
    assert code == 0 and "egad-gen:val:A0" in out
    img = np.asarray(Image.open(out_png))
    assert img.shape == (96, 3 * 96, 3)
    orange = (img[..., 0] > 150) & (img[..., 2] < 120)  # the object colour, not ground or background
    assert orange.mean() > 0.02


@pytest.mark.parametrize("argv, needle", [
    (["objects", "list", "--set", "egad-vall"], "did you mean 'egad-val'"),
    (["objects", "show", "pyb-household:duk"], "did you mean 'duck'"),
    (["objects", "import", "kit", "/does/not/exist"], "/does/not/exist"),
])
def test_bad_input_is_one_line_error(argv, needle, capsys):
    code, _, err = run(argv, capsys)
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0]
    assert "Traceback" not in err


def test_import_reports_skipped_objects_and_keeps_the_rest(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "home"))  # keep other tests' library empty
    src = tmp_path / "egad"
    write_obj(src / "A0.obj", box((0.05, 0.04, 0.03)))
    write_obj(src / "B1.obj", box((0.06, 0.05, 0.02)))
    (src / "C2.obj").write_text("this is not a mesh\n")
    code, out, _ = run(["objects", "import", "egad", str(src)], capsys)
    assert code == 0
    assert "2 imported" in out and "1 skipped" in out and "C2" in out
    code, out, _ = run(["objects", "list", "--set", "egad-val", "--json"], capsys)
    rows = {r["id"]: r for r in map(json.loads, out.splitlines())}
    assert rows["egad:val:A0"]["real"] is True and rows["egad:val:B1"]["real"] is True
    assert sum(r["real"] for r in rows.values()) == 2 and len(rows) == 49


def _flat(text: str) -> str:
    """Rich wraps log lines at the console width; compare text with the wrapping undone."""
    return " ".join(text.split())


def test_import_of_nothing_usable_fails_with_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "home"))
    src = tmp_path / "egad"
    src.mkdir()
    (src / "C2.obj").write_text("this is not a mesh\n")
    code, out, err = run(["objects", "import", "egad", str(src)], capsys)
    assert code == 3
    errors = [line for line in err.splitlines() if line.strip() and "━" not in line]
    assert len(errors) == 1 and errors[0].startswith(f"error: {src}: nothing imported")
    assert "C2.obj: not a mesh" in errors[0] and "fix or replace" in errors[0]
    assert "Traceback" not in err
    assert "0 imported" in out and "skipped val:C2" in out


def test_import_prints_every_repair(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "home"))
    src = tmp_path / "kit"
    write_obj(src / "Amicelli" / "Amicelli_5k.obj", box((120.0, 50.0, 30.0)))  # millimetres
    open_box = box((80.0, 70.0, 90.0))
    open_box.update_faces(np.where(open_box.face_normals[:, 2] < 0.9)[0])  # a hole on top
    write_obj(src / "Cup" / "Cup_5k.obj", open_box)
    code, out, _ = run(["objects", "import", "kit", str(src)], capsys)
    assert code == 0 and "2 imported" in out
    lines = out.splitlines()
    assert any(line.startswith("  repaired kit:Amicelli: rescaled mm → m") for line in lines)
    cup = [line for line in lines if line.startswith("  repaired kit:Cup:")]
    assert len(cup) == 1 and "rescaled mm → m" in cup[0] and "filled holes" in cup[0]


def test_import_warns_about_large_meshes_and_decimates_them(tmp_path, capsys, monkeypatch):
    from ddgc_bench import config
    from ddgc_bench.objects import library_records

    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "home"))
    monkeypatch.setattr(config, "DEFAULT_IMPORT", config.ImportConfig(large_mesh_faces=1000))
    src = tmp_path / "egad"
    write_obj(src / "A0.obj", trimesh.creation.icosphere(4, 0.04))  # 5,120 faces
    code, out, err = run(["objects", "import", "egad", str(src)], capsys)
    assert code == 0 and "1 imported" in out
    assert "A0.obj: 5,120 faces, over 1,000" in _flat(err) and "--max-faces" in _flat(err)
    assert "A0.obj: closing holes (5,120 faces)" in _flat(err)  # a status line per stage

    code, out, err = run(["objects", "import", "egad", str(src), "--max-faces", "400"], capsys)
    assert code == 0 and "1 imported" in out
    assert "repaired egad:val:A0: decimated 5,120 → " in out and "over 1,000" not in _flat(err)
    mesh = library_records("egad")["egad:val:A0"].mesh()
    assert len(mesh.faces) <= 400 and mesh.is_watertight and mesh.volume > 0


def test_import_help_documents_large_meshes_and_max_faces(capsys):
    code, out, _ = run(["objects", "import", "--help"], capsys)
    assert code == 0
    text = _flat(out)
    assert "--max-faces N" in text and "200,000 faces" in text and "large_mesh_faces" in text
