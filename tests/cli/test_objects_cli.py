"""The ``ddgc-bench objects`` commands, run through the real console entry point."""

from __future__ import annotations

import json

import numpy as np
import pytest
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
