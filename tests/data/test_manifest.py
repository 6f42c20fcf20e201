"""Provenance helpers of the dataset manifest."""

import re
import subprocess
from pathlib import Path

import pytest

from ddgc_bench.data.manifest import git_commit

ROOT = Path(__file__).resolve().parents[2]


def _git(*args) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=False)


def test_git_commit_names_head_and_a_dirty_tree():
    head = _git("rev-parse", "HEAD")
    if head.returncode != 0:
        pytest.skip("not a git checkout")
    got = git_commit()
    assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", got)
    dirty = _git("status", "--porcelain", "--untracked-files=no").stdout.strip() != ""
    assert got == head.stdout.strip() + ("+dirty" if dirty else "")
