"""Library and cache folders: the override, then XDG, then the home-relative default."""

from __future__ import annotations

from pathlib import Path

from ddgc_bench.paths import cache_dir, home_dir, numba_cache_dir


def test_overrides_then_xdg_then_home(monkeypatch, tmp_path):
    for var in ("DDGC_BENCH_HOME", "DDGC_BENCH_CACHE", "XDG_DATA_HOME", "XDG_CACHE_HOME",
                "NUMBA_CACHE_DIR"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert home_dir() == tmp_path / ".local" / "share" / "ddgc-bench"
    assert cache_dir() == tmp_path / ".cache" / "ddgc-bench"
    assert numba_cache_dir() == tmp_path / ".cache" / "ddgc-bench" / "numba"
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/is/ignored")  # the XDG spec: absolute only
    assert home_dir() == tmp_path / "data" / "ddgc-bench"
    assert cache_dir() == tmp_path / ".cache" / "ddgc-bench"
    monkeypatch.setenv("DDGC_BENCH_CACHE", str(tmp_path / "c"))
    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "h"))
    assert (home_dir(), cache_dir(), numba_cache_dir()) == (Path(tmp_path / "h"), tmp_path / "c",
                                                            tmp_path / "c" / "numba")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "n"))
    assert numba_cache_dir() == tmp_path / "n"
