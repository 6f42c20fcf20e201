"""The small top-level API loads lazily and resolves to the real functions."""

import subprocess
import sys

import ddgc_bench


def test_public_names_resolve():
    for name in ddgc_bench._API:
        assert callable(getattr(ddgc_bench, name)), name


def test_import_is_light():
    code = "import sys, ddgc_bench; print(any(m in sys.modules for m in ('h5py', 'torch', 'pybullet')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
