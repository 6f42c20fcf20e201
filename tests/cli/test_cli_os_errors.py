"""An output that cannot be written, or any other OS error, is one line naming the path and what
to do, with a non-zero exit, from every command (tests run as root, which ignores permission
bits: the unwritable places here are below a regular file and in /proc)."""

from __future__ import annotations

import numpy as np
import pytest

from ddgc_bench.errors import InputError
from ddgc_bench.rendering import save_png
from tests.cli._util import run


@pytest.fixture
def blocker(tmp_path):
    """A regular file, so that ``blocker/inner.png`` cannot be made by anyone."""
    f = tmp_path / "somefile"
    f.write_text("")
    return f


def _one_line_error(code, err) -> str:
    assert code != 0 and "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.mark.parametrize("out", ["{blocker}/inner.png", "/proc/nope/inner.png"])
@pytest.mark.parametrize("command", ["show", "objects show", "report"])
def test_unwritable_out_is_one_line(command, out, blocker, tmp_path, capsys):
    out = out.format(blocker=blocker)
    argv = {"show": ["show", str(tmp_path)],  # the folder is checked before the dataset is read
            "objects show": ["objects", "show", "egad-gen:val:A0"],
            "report": ["report", str(tmp_path)]}[command]
    line = _one_line_error(*run([*argv, "--out", out], capsys)[::2])
    assert ("not writable" in line or "is a file" in line) and "choose another --out" in line
    assert str(blocker if "somefile" in out else "/proc/nope") in line


@pytest.mark.parametrize("target", ["{blocker}/inner.png", "/proc/nope.png"])
def test_save_png_names_the_unwritable_folder(target, blocker):
    with pytest.raises(InputError, match="(not writable|is a file).*; choose another --out"):
        save_png(target.format(blocker=blocker), np.zeros((4, 4, 3), np.uint8))


@pytest.mark.parametrize("exc,needle,code", [
    (PermissionError(13, "Permission denied", "/data/x.h5"), "/data/x.h5: Permission denied", 1),
    (IsADirectoryError(21, "Is a directory", "/data"), "/data: Is a directory", 1),
    (OSError(28, "No space left on device", "/data/shard.h5"), "disk full while writing /data/shard.h5", 5),
])
def test_any_os_error_reaching_main_is_one_line(exc, needle, code, tmp_path, capsys, monkeypatch):
    import ddgc_bench.data

    def fail(path):
        raise exc

    monkeypatch.setattr(ddgc_bench.data, "open_dataset", fail)
    got, _, err = run(["info", str(tmp_path)], capsys)
    line = _one_line_error(got, err)
    assert got == code and needle in line
