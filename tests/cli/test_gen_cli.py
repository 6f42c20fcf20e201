"""``ddgc-bench gen | info | verify | show`` with the real scene generator, on tiny datasets."""

from __future__ import annotations

import json
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ddgc_bench.cli.main import main
from tests.cli._util import WAIT_S, cli_process, run
from tests.data._util import dataset_content, manifest_shards

SMALL = ["--set", "household", "--levels", "1,2", "--scenes-per-level", "2", "--image-size", "64",
         "--scenes-per-shard", "2", "--no-grasps"]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A 4-scene, 2-shard dataset made in this process with one worker."""
    path = tmp_path_factory.mktemp("gen") / "small"
    with pytest.raises(SystemExit) as exc:
        main(["gen", *SMALL, "--workers", "1", "--out", str(path)])
        raise SystemExit(0)
    assert (exc.value.code or 0) == 0
    return path


def test_gen_writes_a_complete_dataset(small, capsys):
    shards = manifest_shards(small)
    assert len(shards) == 2 and all(s["sha256"] for s in shards)
    code, out, _ = run(["gen", *SMALL, "--workers", "1", "--out", str(small)], capsys)
    assert code == 0 and "made 0 shards" in out and "kept 2 from an earlier run" in out


def test_info_reports_levels_objects_and_config(small, capsys):
    code, out, _ = run(["info", str(small)], capsys)
    assert code == 0
    assert "4 scenes, complete" in out and "1 object: 2, 2 objects: 2" in out
    assert "household: 16 objects (0 real, 16 stand-in)" in out and "none stored" in out
    code, out, _ = run(["info", str(small), "--json"], capsys)
    s = json.loads(out)
    assert s["scenes"] == 4 and s["levels"] == {"1": 2, "2": 2}
    assert s["objects"]["instances"] == 6 and 1 <= s["objects"]["used"] <= 6
    assert s["grasps"]["total"] == 0 and s["stats"]["scenes"] == 4
    assert s["config"]["image_size"] == 64
    assert s["config"]["scene"]["camera_elevation_deg"] == 45.0  # every scene setting recorded


def test_verify_ok_then_names_a_corrupt_shard(small, tmp_path, capsys):
    code, out, _ = run(["verify", str(small)], capsys)
    assert code == 0 and out.startswith("OK") and "2 shards, 4 scenes" in out
    bad = tmp_path / "bad"
    shutil.copytree(small, bad)
    data = bytearray((bad / "shard-00001.h5").read_bytes())
    data[len(data) // 3] ^= 0x10
    (bad / "shard-00001.h5").write_bytes(bytes(data))
    code, out, _ = run(["verify", str(bad)], capsys)
    assert code == 4
    assert f"FAIL {bad / 'shard-00001.h5'}: corrupt" in out and "shard-00000" not in out


def test_show_writes_a_montage_png(small, tmp_path, capsys):
    png = tmp_path / "scene.png"
    code, out, _ = run(["show", str(small), "--scene", "3", "--out", str(png)], capsys)
    assert code == 0 and "scene 3 (level 2" in out
    img = np.asarray(Image.open(png))
    assert img.shape[0] > 64 and img.shape[1] >= 3 * 64 and img.shape[2] == 3  # legend below
    assert img[:64, :64].std() > 5  # a rendered scene, not a blank image


def test_scenes_are_rendered_and_settled(small):
    from ddgc_bench.data import open_dataset

    with open_dataset(small) as ds:
        s = ds.scene(2)
    assert s.level == 2 and s.rgb.shape == (64, 64, 3) and s.depth.shape == (64, 64)
    assert set(np.unique(s.masks)) >= {-2, 0, 1}  # table and both objects visible
    assert np.all(s.world_T_object[:, 2, 3] > 0)  # resting above the table top
    assert s.stats["settle_steps"] > 0


@pytest.mark.parametrize("argv, needle", [
    (["gen", "--set", "housold"], "did you mean 'household'"),
    (["gen", *SMALL, "--levels", "1,x"], "--levels '1,x'"),
    (["gen", *SMALL, "--workers", "2", "--scheduler", "tcp://x:1"], "either --workers or --scheduler"),
    (["gen", *SMALL, "--grasp-standoffs", "0.02,-1"], "--grasp-standoffs '0.02,-1'"),
    (["info", "/does/not/exist"], "/does/not/exist"),
    (["show", "/does/not/exist"], "/does/not/exist"),
])
def test_bad_input_is_one_line_error(argv, needle, capsys):
    code, _, err = run(argv, capsys)
    assert code != 0
    assert needle in err and "Traceback" not in err
    assert len([line for line in err.splitlines() if line.strip()]) <= 2


def test_config_mismatch_and_unwritable_out(small, tmp_path, capsys):
    code, _, err = run(["gen", *SMALL, "--seed", "1", "--out", str(small)], capsys)
    assert code == 2 and "seed 0 ≠ 1" in err and "--overwrite" in err and "Traceback" not in err
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, err = run(["gen", *SMALL, "--out", str(blocker / "ds")], capsys)
    assert code == 2 and "not writable" in err and str(blocker / "ds") in err.replace("\n", "")


def test_scene_out_of_range(small, capsys):
    code, _, err = run(["show", str(small), "--scene", "9"], capsys)
    assert code == 2 and "--scene 9" in err


@pytest.mark.slow
def test_two_workers_give_identical_content(small, tmp_path, capsys):
    code, out, _ = run(["gen", *SMALL, "--workers", "2", "--out", str(tmp_path / "two")], capsys)
    assert code == 0 and "2 local worker processes" in out
    assert dataset_content(tmp_path / "two") == dataset_content(small)


@pytest.mark.slow
def test_dask_cluster_gives_identical_content(small, tmp_path, capsys):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, worker_dashboard_address=None) as cluster:
        code, out, err = run(["gen", *SMALL, "--scheduler", cluster.scheduler_address,
                              "--out", str(tmp_path / "dask")], capsys)
    assert code == 0, err
    assert "Dask scheduler" in out
    assert dataset_content(tmp_path / "dask") == dataset_content(small)


@pytest.mark.slow
def test_sigkill_then_rerun_equals_uninterrupted_run(tmp_path, capsys):
    argv = ["gen", "--set", "household", "--levels", "1,2,3", "--scenes-per-level", "3",
            "--image-size", "64", "--scenes-per-shard", "1", "--no-grasps", "--workers", "1"]
    ref = tmp_path / "ref"
    code, _, err = run([*argv, "--out", str(ref)], capsys)
    assert code == 0, err
    out = tmp_path / "killed"
    proc = cli_process([*argv, "--out", str(out)])
    deadline = time.monotonic() + WAIT_S
    finished: list[dict] = []
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            finished = [s for s in manifest_shards(out) if s["sha256"]]
        except (FileNotFoundError, json.JSONDecodeError):  # not written yet (atomic: never torn)
            finished = []
        if finished:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "gen finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=WAIT_S)
    assert proc.returncode == -signal.SIGKILL
    done = [s for s in manifest_shards(out) if s["sha256"]]
    assert 1 <= len(done) < 9
    kept = {s["file"]: (out / s["file"]).stat().st_mtime_ns for s in done}
    rerun = cli_process([*argv, "--out", str(out)])
    stdout, stderr = rerun.communicate(timeout=WAIT_S)
    assert rerun.returncode == 0, stderr
    assert f"kept {len(done)} from an earlier run" in stdout
    assert all((out / f).stat().st_mtime_ns == t for f, t in kept.items())  # not rewritten
    assert not list(Path(out).glob(".*.tmp"))
    assert dataset_content(out) == dataset_content(ref)


@pytest.mark.slow
def test_ctrl_c_keeps_finished_shards_and_says_rerun(tmp_path):
    out = tmp_path / "ds"
    argv = ["gen", "--set", "household", "--levels", "1", "--scenes-per-level", "200",
            "--image-size", "128", "--scenes-per-shard", "2", "--no-grasps", "--workers", "2",
            "--out", str(out)]
    proc = cli_process(argv)
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if any(s["sha256"] for s in manifest_shards(out)):
                break
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        time.sleep(0.02)
    assert proc.poll() is None, "gen ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=WAIT_S)  # a hang fails here, however busy the machine
    assert proc.returncode == 130, stderr
    assert "run the same command again to resume" in stderr and "Traceback" not in stderr
    done = [s["file"] for s in manifest_shards(out) if s["sha256"]]
    assert 1 <= len(done) < 100
    assert sorted(p.name for p in out.glob("shard-*.h5")) == sorted(done)  # nothing half-made
    assert not list(out.glob(".*.tmp"))


def test_grasp_standoffs_option_sets_the_canonical_standoffs():
    from ddgc_bench.cli.gen import _grasp_params, parse_standoffs

    assert parse_standoffs("0.01, 0.02,0.08") == (0.01, 0.02, 0.08)
    assert _grasp_params(64, 8, (0.02, 0.08)) == {}  # defaults keep a default dataset's config
    assert _grasp_params(64, 8, (0.01, 0.04)) == {"standoffs": [0.01, 0.04]}
