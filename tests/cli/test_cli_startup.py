"""Every ``--help`` and every simple input error ends before the heavy modules are imported, with
one line and a non-zero exit for the errors (benchmarks/bench_startup.py times the same cases)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.cli._util import run
from tests.conftest import REPO_ROOT

HEAVY = ("torch", "pytorch_kinematics", "dask", "distributed", "pybullet", "numba", "trimesh", "h5py", "scipy",
         "matplotlib")
HELP = [["--help"], ["gen", "--help"], ["info", "--help"], ["verify", "--help"], ["show", "--help"],
        ["run", "--help"], ["clear", "--help"], ["train", "--help"], ["report", "--help"], ["objects", "--help"],
        ["objects", "list", "--help"], ["objects", "show", "--help"],
        ["objects", "import", "--help"], ["objects", "sets", "--help"],
        ["score", "--help"], ["export", "--help"], ["check-method", "--help"]]
ERRORS = [(["run", "--method", "nosuch"], "unknown method 'nosuch'"),
          (["run", "--method", "ddcg", "--data", "{tmp}"], "did you mean 'ddgc'"),
          (["run", "--method", "ddgc", "--data", "{tmp}/nonexistent"], "--data"),
          (["run", "--method", "random", "--workers", "2", "--scheduler", "tcp://x:1"], "give one of"),
          (["clear", "--method", "nosuch"], "unknown method 'nosuch'"),
          (["clear", "--method", "ddcg", "--data", "{tmp}"], "did you mean 'ddgc'"),
          (["clear", "--method", "random", "--data", "{tmp}/nonexistent"], "--data"),
          (["clear", "--method", "random", "--data", "{tmp}", "--levels", "0"], "--levels"),
          (["clear", "--method", "random", "--data", "{tmp}", "--quality", "paper-code"], "ranks grasps by ε"),
          (["clear", "--method", "random", "--workers", "2", "--scheduler", "tcp://x:1"], "give one of"),
          (["gen", "--set", "nosuch"], "unknown object set 'nosuch'"),
          (["gen", "--levels", "0"], "--levels"),
          (["gen", "--no-grasps", "--friction", "0.5"], "only the grasp labels use it"),
          (["run", "--method", "random", "--friction", "nan"], "--friction nan"),
          (["score", "--data", "{tmp}", "--grasps", "{tmp}/g.csv", "--friction", "inf"], "--friction inf"),
          (["info", "{tmp}/nonexistent"], "no dataset there"),
          (["verify", "{tmp}/nonexistent"], "no dataset there"),
          (["show", "{tmp}/nonexistent"], "no dataset there"),
          (["show", "{tmp}", "--out", "{tmp}/scene.gltf"], "name the file .glb"),
          (["train", "--data", "{tmp}/nonexistent"], "ddgc-bench gen --set train"),
          (["train", "--method", "nosuch", "--data", "{tmp}"], "unknown trainable method"),
          (["report", "{tmp}/nonexistent"], "no such results folder"),
          (["score", "--data", "{tmp}", "--grasps", "{tmp}/grasps.txt"], "unknown grasps file type"),
          (["score", "--data", "{tmp}", "--grasps", "{tmp}/missing.npz"], "no such file"),
          (["score", "--data", "{tmp}", "--grasps", "{tmp}/grasps.csv", "--quality", "exakt"], "quality"),
          (["export", "--format", "acronym", "--out", "{tmp}/x"], "give --data"),
          (["export", "--format", "csv", "--run", "{tmp}", "--out", "{tmp}/x"], "no run.json"),
          (["export", "--format", "graspit-world", "--data", "{tmp}/nonexistent", "--out", "{tmp}/x"], "--data"),
          (["check-method", "nosuch"], "unknown method 'nosuch'"),
          (["check-method", "ddcg"], "did you mean 'ddgc'"),
          (["check-method", ":Thing"], "module:Class")]


def _fill(argv, tmp) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in argv]


def test_help_and_input_errors_import_nothing_heavy(tmp_path):
    cases = [_fill(a, tmp_path) for a in HELP] + [_fill(a, tmp_path) for a, _ in ERRORS]
    code = (
        "import json, sys\n"
        "from ddgc_bench.cli.main import main\n"
        "codes = []\n"
        f"for argv in {cases!r}:\n"
        "    try:\n"
        "        main(argv)\n"
        "        codes.append(0)\n"
        "    except SystemExit as e:\n"
        "        codes.append(e.code or 0)\n"
        f"print(json.dumps({{'codes': codes, 'heavy': [m for m in {HEAVY!r} if m in sys.modules]}}))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(REPO_ROOT)}, check=True)
    doc = json.loads(r.stdout.strip().splitlines()[-1])
    assert doc["heavy"] == []
    assert doc["codes"][:len(HELP)] == [0] * len(HELP)
    assert all(c != 0 for c in doc["codes"][len(HELP):]), doc["codes"]


@pytest.mark.parametrize("argv,needle", ERRORS, ids=[" ".join(a) for a, _ in ERRORS])
def test_input_error_is_one_line(argv, needle, tmp_path, capsys):
    code, _, err = run(_fill(argv, tmp_path), capsys)
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], err


def test_every_command_checks_before_its_heavy_imports():
    from ddgc_bench.cli.command import Command
    from ddgc_bench.cli.main import cli

    def leaves(group):
        for cmd in group.commands.values():
            yield from leaves(cmd) if hasattr(cmd, "commands") else [cmd]

    kinds = [(c.name, type(c)) for c in leaves(cli)]
    assert len(kinds) == 15 and all(issubclass(t, Command) for _, t in kinds), kinds
