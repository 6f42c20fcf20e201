"""Library and cache folders: the override, then XDG, then the home-relative default."""

from __future__ import annotations

from pathlib import Path

import os

from ddgc_bench.paths import cache_dir, home_dir, kernel_sources_digest, numba_cache_dir, sources_digest


def test_overrides_then_xdg_then_home(monkeypatch, tmp_path):
    for var in ("DDGC_BENCH_HOME", "DDGC_BENCH_CACHE", "XDG_DATA_HOME", "XDG_CACHE_HOME",
                "NUMBA_CACHE_DIR"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert home_dir() == tmp_path / ".local" / "share" / "ddgc-bench"
    assert cache_dir() == tmp_path / ".cache" / "ddgc-bench"
    digest = kernel_sources_digest()
    assert numba_cache_dir() == tmp_path / ".cache" / "ddgc-bench" / "numba" / digest
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/is/ignored")  # the XDG spec: absolute only
    assert home_dir() == tmp_path / "data" / "ddgc-bench"
    assert cache_dir() == tmp_path / ".cache" / "ddgc-bench"
    monkeypatch.setenv("DDGC_BENCH_CACHE", str(tmp_path / "c"))
    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "h"))
    assert (home_dir(), cache_dir(), numba_cache_dir()) == (Path(tmp_path / "h"), tmp_path / "c",
                                                            tmp_path / "c" / "numba" / digest)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "n"))
    assert numba_cache_dir() == tmp_path / "n"


def test_kernel_cache_folder_follows_the_sources(tmp_path):
    """numba checks a cached kernel against its own file only, so the folder changes with any
    source file: an edit, a new file, an upgrade."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    (pkg / "notes.txt").write_text("not a source")
    first = sources_digest([pkg])
    assert len(first) == 16 and sources_digest([pkg]) == first
    (pkg / "notes.txt").write_text("still not a source")
    assert sources_digest([pkg]) == first
    st = (pkg / "sub" / "b.py").stat()
    os.utime(pkg / "sub" / "b.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    second = sources_digest([pkg])
    assert second != first
    (pkg / "c.py").write_text("")
    assert sources_digest([pkg]) not in (first, second)
