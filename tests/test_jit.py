"""The compiled kernels' cache lives in the user cache folder, never inside the package."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO_ROOT

PACKAGES = ("ddgc_bench", "baselines", "ddgc_model")  # the package folders
_COMPILE = ("import numpy as np, trimesh; from ddgc_bench.geometry.bvh import TriangleBVH; "
            "m = trimesh.creation.box((0.1, 0.1, 0.1)); "
            "TriangleBVH.from_mesh(m).nearest(np.random.default_rng(0).random((5, 3))); "
            "from ddgc_bench.jit import AVAILABLE; print(AVAILABLE)")


def _numba_files(root: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for pkg in PACKAGES for p in (root / pkg).rglob("*.nb[ic]")}


def _compile_in_fresh_process(env_extra: dict, tmp_path: Path) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "DDGC_BENCH_CACHE")}
    env.update(PYTHONPATH=str(REPO_ROOT), HOME=str(tmp_path / "home"), **env_extra)
    res = subprocess.run([sys.executable, "-c", _COMPILE], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return res.stdout.strip()


def test_kernels_cache_under_the_user_cache_not_in_the_package(tmp_path):
    before = _numba_files(REPO_ROOT)
    cache = tmp_path / "cache"
    if _compile_in_fresh_process({"DDGC_BENCH_CACHE": str(cache)}, tmp_path) != "True":
        pytest.skip("numba not installed")
    assert list((cache / "numba").rglob("*.nbi")), "no kernel was cached in <cache>/numba"
    assert _numba_files(REPO_ROOT) == before  # nothing new or rewritten next to the sources


def test_xdg_cache_home_and_numba_cache_dir_are_honoured(tmp_path):
    xdg = tmp_path / "xdg"
    if _compile_in_fresh_process({"XDG_CACHE_HOME": str(xdg)}, tmp_path) != "True":
        pytest.skip("numba not installed")
    assert list((xdg / "ddgc-bench" / "numba").rglob("*.nbi"))
    own = tmp_path / "own"
    _compile_in_fresh_process({"NUMBA_CACHE_DIR": str(own)}, tmp_path)
    assert list(own.rglob("*.nbi"))


def test_an_unwritable_cache_folder_compiles_without_caching(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    before = _numba_files(REPO_ROOT)
    out = _compile_in_fresh_process({"NUMBA_CACHE_DIR": str(blocker / "numba")}, tmp_path)
    assert out in ("True", "False")
    assert _numba_files(REPO_ROOT) == before
