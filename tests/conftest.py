"""Shared fixtures: isolated library/cache folders, a seeded RNG, the GraspIt! reference data."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def _isolated_dirs(tmp_path_factory):
    """Point the object library and cache at temporary folders for the whole test session."""
    home = tmp_path_factory.mktemp("ddgc_home")
    cache = tmp_path_factory.mktemp("ddgc_cache")
    old = {k: os.environ.get(k) for k in ("DDGC_BENCH_HOME", "DDGC_BENCH_CACHE")}
    os.environ["DDGC_BENCH_HOME"] = str(home)
    os.environ["DDGC_BENCH_CACHE"] = str(cache)
    yield
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture
def rng():
    """A seeded numpy Generator."""
    return np.random.default_rng(12345)


def _reference_dir(env_var: str, folder: str, marker: str) -> Path | None:
    """``$env_var`` or ``../shared/reference-data/<folder>`` beside the checkout, where it holds
    ``marker``; None when absent (reference data for tests only; never shipped)."""
    env = os.environ.get(env_var)
    candidates = [Path(env)] if env else []
    candidates.append(REPO_ROOT.parent / "shared" / "reference-data" / folder)
    return next((c for c in candidates if (c / marker).is_file()), None)


def graspit_reference_dir() -> Path | None:
    """GraspIt!'s BH8-280 meshes and objects."""
    return _reference_dir("DDGC_BENCH_GRASPIT_REF", "graspit-meshes", "meshes.json")


def _present(path: Path | None, folder: str) -> Path:
    """``path``, or skip the test: the reference data is absent."""
    if path is None:
        pytest.skip(f"GraspIt! reference data (shared/reference-data/{folder}) not present")
    return path


@pytest.fixture(scope="session")
def graspit_ref() -> Path:
    """Path of GraspIt!'s meshes; skips the test when they are absent."""
    return _present(graspit_reference_dir(), "graspit-meshes")


def graspit_golden_dir() -> Path | None:
    """What the real GraspIt! did from given pre-grasps."""
    return _reference_dir("DDGC_BENCH_GRASPIT_GOLDEN", "graspit-golden", "box.json")


@pytest.fixture(scope="session")
def graspit_golden() -> Path:
    """Path of the GraspIt! golden results; skips the test when they are absent."""
    return _present(graspit_golden_dir(), "graspit-golden")
