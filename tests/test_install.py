"""The core without its extras: ``gen``, ``run --method graspit`` and ``report`` work in a process
where torch, pytorch-kinematics and Dask cannot be imported (as after ``pip install ddgc-bench``
with no extra), and what needs an extra is one line naming it (``pip install
"ddgc-bench[learned]"``, ``[dask]``), exit code 2, before any work.

The packages are made unimportable by a ``sys.meta_path`` finder that the ``-c`` bootstrap of each
CLI process installs first: any import of them raises ModuleNotFoundError, as when they are absent.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from ddgc_bench.errors import InputError
from ddgc_bench.extras import EXTRAS
from tests.cli._util import WAIT_S
from tests.conftest import REPO_ROOT

BLOCKED = tuple(m for modules in EXTRAS.values() for m in modules)  # torch, pytorch_kinematics, dask, distributed

BOOT = f"""
import sys

class _Absent:
    # finds the blocked packages as not installed; the import machinery asks it first
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in {BLOCKED!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None

sys.meta_path.insert(0, _Absent())
from ddgc_bench.cli.main import main
sys.argv[0] = "ddgc-bench"
try:
    main()
finally:
    loaded = sorted(m for m in sys.modules if m.partition(".")[0] in {BLOCKED!r})
    print("LOADED " + repr(loaded), file=sys.stderr)
"""

#: the fast GraspIt! configuration of the planner's own tests (conformance_options)
GRASPIT_FAST = ["--option", "steps=31000", "--option", "chains=1", "--option", "block=4"]


def lean(argv: list[str], cwd) -> subprocess.CompletedProcess:
    """``ddgc-bench ARGV`` in a fresh process of this checkout without the extras' packages."""
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    r = subprocess.run([sys.executable, "-c", BOOT, *map(str, argv)], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=WAIT_S, check=False)
    *err, last = r.stderr.rstrip("\n").split("\n")
    assert last == "LOADED []", r.stderr  # the bootstrap ran, and nothing of the extras loaded
    return subprocess.CompletedProcess(r.args, r.returncode, r.stdout, "\n".join(err))


def _one_line(r: subprocess.CompletedProcess) -> str:
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), (r.returncode, r.stderr)
    return lines[0]


@pytest.mark.slow
def test_gen_run_graspit_and_report_without_torch_or_dask(tmp_path):
    ds, res = tmp_path / "ds", tmp_path / "graspit"
    r = lean(["gen", "--set", "household", "--levels", "1", "--scenes-per-level", "1", "--image-size", "32",
              "--scenes-per-shard", "1", "--no-grasps", "--workers", "1", "--out", ds], tmp_path)
    assert r.returncode == 0, r.stderr
    r = lean(["run", "--method", "graspit", "--data", ds, "--limit", "1", "--grasps", "2", "--top-k", "2",
              *GRASPIT_FAST, "--out", res], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "1 targets scored, 0 failed" in r.stdout
    r = lean(["report", res, "--out", tmp_path / "report", "--renders", "0"], tmp_path)
    assert r.returncode == 0, r.stderr
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert [run["method"] for run in report["runs"]] == ["graspit"]

    # a learned method is listed, but using it names the extra; so does --scheduler
    for argv in (["run", "--method", "ddgc", "--data", ds, "--out", tmp_path / "ddgc"],
                 ["check-method", "multifingan"]):
        line = _one_line(lean(argv, tmp_path))
        assert 'needs the [learned] extra' in line and 'pip install "ddgc-bench[learned]"' in line, line
    assert not (tmp_path / "ddgc").exists()
    line = _one_line(lean(["run", "--method", "graspit", "--data", ds, "--scheduler", "tcp://127.0.0.1:1",
                           "--out", tmp_path / "dask"], tmp_path))
    assert 'pip install "ddgc-bench[dask]"' in line, line
    assert not (tmp_path / "dask").exists()


def test_learned_method_and_train_without_torch_are_one_line_errors(tmp_path):
    (tmp_path / "ds").mkdir()  # the name checks come first; no dataset is read
    for argv in (["run", "--method", "ddgc", "--data", tmp_path / "ds"],
                 ["clear", "--method", "multifingan", "--data", tmp_path / "ds"],
                 ["check-method", "ddgc_model.method:DDGCMethod"],
                 ["train", "--method", "ddgc", "--data", tmp_path / "ds"]):
        line = _one_line(lean(argv, tmp_path))
        assert line.endswith('pip install "ddgc-bench[learned]"') and "torch" in line, line
    for argv in (["gen", "--scheduler", "tcp://127.0.0.1:1", "--out", tmp_path / "x"],
                 ["clear", "--method", "graspit", "--data", tmp_path / "ds", "--scheduler", "tcp://127.0.0.1:1"]):
        line = _one_line(lean(argv, tmp_path))
        assert line.endswith('pip install "ddgc-bench[dask]"') and "distributed" in line, line
    r = lean(["run", "--method", "nosuch"], tmp_path)  # the listing still has the learned methods
    assert "ddgc" in _one_line(r) and "multifingan" in r.stderr


def test_extras_errors_name_the_missing_modules(monkeypatch):
    from ddgc_bench import extras
    from ddgc_bench.methods.registry import _load, require_method

    monkeypatch.setattr(extras, "_importable", lambda m: m != "pytorch_kinematics")
    with pytest.raises(InputError, match=r"^method 'ddgc' needs the \[learned\] extra \(pytorch_kinematics "
                                         r'not installed\): pip install "ddgc-bench\[learned\]"$'):
        require_method("ddgc")
    assert require_method("graspit") == "ddgc_baselines.graspit.method:GraspItMethod"
    err = extras.missing_extra_error(ModuleNotFoundError("No module named 'dask'", name="dask.distributed"), "x")
    assert isinstance(err, InputError) and str(err).endswith('pip install "ddgc-bench[dask]"')
    assert extras.missing_extra_error(ModuleNotFoundError("no", name="numpy"), "x") is None
    with pytest.raises(InputError, match=r"cannot be loaded: No module named 'no_such_module_here'"):
        _load("no_such_module_here:Thing", "method 'x'")
