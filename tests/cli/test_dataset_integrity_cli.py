"""A dataset stays what its manifest says, through the CLI: two `gen` on one folder, hand edits to
manifest.json (verify names them, the same gen repairs them, run refuses before scoring), and
`info` on a shard with flipped bytes."""

from __future__ import annotations

import json
import re
import shutil
import signal
import socket
import time

import pytest

from tests.cli._util import cli_process, run
from tests.data._util import dataset_content

TINY = ["--set", "household", "--levels", "1", "--scenes-per-level", "2", "--image-size", "32",
        "--scenes-per-shard", "1", "--no-grasps", "--workers", "1"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A 2-scene, 2-shard dataset (seed 0), made in a fresh process."""
    path = tmp_path_factory.mktemp("integrity") / "tiny"
    proc = cli_process(["gen", *TINY, "--out", str(path)])
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return path


@pytest.fixture
def copy(tiny, tmp_path):
    path = tmp_path / "ds"
    shutil.copytree(tiny, path)
    return path


def _edit_manifest(path, edit):
    m = json.loads((path / "manifest.json").read_text())
    edit(m)
    (path / "manifest.json").write_text(json.dumps(m, indent=1))


def _lines(text):
    return [line for line in text.splitlines() if line.strip()]


def test_second_gen_on_a_locked_folder_fails_naming_the_holder_and_the_first_finishes(tmp_path,
                                                                                      capsys):
    from ddgc_bench.lock import FOLDER_LOCK

    out = tmp_path / "ds"
    argv = ["gen", *TINY, "--out", str(out)]
    first = cli_process(argv)
    try:
        deadline = time.monotonic() + 120
        while not (out / FOLDER_LOCK).exists() and first.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        first.send_signal(signal.SIGSTOP)  # holds the lock for sure while the second one starts
        assert (out / FOLDER_LOCK).exists(), first.communicate()
        second = cli_process(argv)
        _, err = second.communicate(timeout=120)
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 6
    assert len(_lines(err)) == 1 and "Traceback" not in err, err
    assert f"pid {first.pid} on {socket.gethostname()}" in err and "`ddgc-bench gen`" in err
    _, err1 = first.communicate(timeout=300)
    assert first.returncode == 0, err1
    assert not (out / FOLDER_LOCK).exists()
    code, stdout, _ = run(["verify", str(out)], capsys)
    assert code == 0 and stdout.startswith("OK") and "2 shards, 2 scenes" in stdout


def test_edited_seed_verify_names_it_gen_repairs_it(tiny, copy, capsys):
    _edit_manifest(copy, lambda m: m["config"].update(seed=5))
    code, out, err = run(["verify", str(copy)], capsys)
    assert code == 4
    fails = [line for line in _lines(out) if line.startswith("FAIL")]
    assert sum("(shard ≠ manifest: seed 0 ≠ 5)" in line for line in fails) == 2
    assert any("manifest.json: edited or damaged" in line for line in fails)
    assert any("--seed 0" in line for line in fails)  # the command that made the shards
    code, _, err = run(["info", str(copy)], capsys)  # no longer shows the edited seed
    assert code == 4 and "ddgc-bench verify" in err and len(_lines(err)) == 1
    code, _, err = run(["gen", *TINY, "--seed", "5", "--out", str(copy)], capsys)
    assert code == 2 and "as its shards record it (seed 0 ≠ 5)" in err  # not silently kept
    code, out, err = run(["gen", *TINY, "--out", str(copy)], capsys)  # the same command
    assert code == 0, err
    assert "rebuilding the manifest" in err and "made 0 shards" in out and "kept 2" in out
    code, out, _ = run(["verify", str(copy)], capsys)
    assert code == 0 and out.startswith("OK")
    code, out, _ = run(["info", str(copy)], capsys)
    assert code == 0 and "2 scenes, complete" in out and "seed 0" in out
    assert dataset_content(copy) == dataset_content(tiny)


def test_edited_scene_range_verify_names_it_run_refuses_gen_repairs_it(tiny, copy, tmp_path,
                                                                        capsys):
    _edit_manifest(copy, lambda m: m["shards"][1].update(scenes=[0, 1]))
    code, out, _ = run(["verify", str(copy)], capsys)
    assert code == 4
    assert f"FAIL {copy / 'shard-00001.h5'}: holds scenes 1..2, the manifest says 0..1" in out
    assert "shard 1 has scenes [0, 1], its configuration gives [1, 2]" in out
    results = tmp_path / "results"
    code, _, err = run(["run", "--method", "random", "--data", str(copy), "--grasps", "2",
                        "--out", str(results)], capsys)
    assert code == 4 and len(_lines(err)) == 1 and "Traceback" not in err
    assert re.search(r"shard(-00001\.h5: holds scenes 1\.\.2| 1 has scenes \[0, 1\])", err)
    assert "ddgc-bench gen" in err
    assert not list(results.glob("targets-*.json"))  # nothing scored
    code, out, err = run(["gen", *TINY, "--out", str(copy)], capsys)
    assert code == 0 and "made 0 shards" in out, err
    code, out, _ = run(["verify", str(copy)], capsys)
    assert code == 0 and out.startswith("OK")


def test_legacy_manifest_without_digest_is_read_and_checked_against_its_shards(copy, tmp_path,
                                                                               capsys):
    _edit_manifest(copy, lambda m: m.pop("digest"))
    code, out, _ = run(["verify", str(copy)], capsys)
    assert code == 0 and out.startswith("OK")
    _edit_manifest(copy, lambda m: m["config"].update(seed=5))  # edited, no digest to tell
    code, out, _ = run(["verify", str(copy)], capsys)
    assert code == 4 and out.count("(shard ≠ manifest: seed 0 ≠ 5)") == 2
    results = tmp_path / "results"  # the reader trusts this manifest; run checks the shards
    code, _, err = run(["run", "--method", "random", "--data", str(copy), "--grasps", "2",
                        "--out", str(results)], capsys)
    errors = [line for line in _lines(err) if line.startswith("error:")]  # (a progress line too)
    assert code == 4 and len(errors) == 1 and "Traceback" not in err
    assert f"{copy / 'shard-00000.h5'}: made with another configuration" in err
    assert "seed 0 ≠ 5" in err and "ddgc-bench gen" in err and "ddgc-bench verify" in err
    assert not list(results.glob("targets-*.json"))  # nothing scored
    code, out, err = run(["gen", *TINY, "--out", str(copy)], capsys)
    assert code == 0 and "made 0 shards" in out, err
    code, out, _ = run(["verify", str(copy)], capsys)
    assert code == 0 and out.startswith("OK")


def test_info_on_a_shard_with_flipped_bytes_points_to_verify(copy, capsys):
    data = bytearray((copy / "shard-00001.h5").read_bytes())
    data[len(data) // 2] ^= 0x10
    (copy / "shard-00001.h5").write_bytes(bytes(data))
    code, out, _ = run(["info", str(copy)], capsys)
    assert code == 0 and "complete" not in out
    assert "1 of 2 shards FAIL verification" in out and f"ddgc-bench verify {copy}" in out
    code, out, _ = run(["info", str(copy), "--json"], capsys)
    s = json.loads(out)
    assert s["shards"]["failing"] == 1 and "shard-00001.h5: corrupt" in s["problems"][0]
