"""``ddgc-bench run`` end to end: a bad method configuration is the run's one-line error, checked
before any shard and never cached; the checkpoint's content is part of the run key; a run whose
every target failed exits non-zero."""

from __future__ import annotations

import os
import pickle
import shutil

import pytest

from ddgc_bench.methods import register, unregister
from ddgc_bench.methods.random_approach import RandomApproach
from tests.cli._util import run
from tests.data._util import household_dataset
from tests.ddgc_model.test_checkpoint import _Evil


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return household_dataset(tmp_path_factory.mktemp("run-cli") / "ds", levels=(1,))


def _argv(dataset, checkpoint, out, method="ddgc"):
    argv = ["run", "--method", method, "--data", str(dataset), "--limit", "1", "--grasps", "2",
            "--top-k", "2", "--out", str(out)]
    return argv + (["--checkpoint", str(checkpoint)] if checkpoint is not None else [])


def _bad_checkpoints(tmp_path, marker):
    """``{kind: bytes or None (no file)}`` of checkpoints ``run --method ddgc`` must refuse."""
    import torch

    from ddgc_model.method import default_checkpoint

    good = default_checkpoint("ddgc").read_bytes()
    evil = tmp_path / "evil.pt"
    torch.save({"format": _Evil(marker), "model": {}}, evil)
    return {"malicious pickle (torch.save)": evil.read_bytes(),
            "malicious pickle (plain)": pickle.dumps({"format": _Evil(marker)}),
            "truncated": good[: len(good) // 2],
            "another method's": default_checkpoint("multifingan").read_bytes(),
            "missing": None}


def test_bad_checkpoint_is_a_one_line_error_then_the_good_one_at_the_same_path_scores(
        dataset, tmp_path, capsys):
    from ddgc_model.method import default_checkpoint

    marker = tmp_path / "pickle-code-ran"
    ckpt = tmp_path / "ckpt.pt"
    out = tmp_path / "out"
    for kind, content in _bad_checkpoints(tmp_path, marker).items():
        ckpt.unlink(missing_ok=True)
        if content is not None:
            ckpt.write_bytes(content)
        code, stdout, stderr = run(_argv(dataset, ckpt, out), capsys)
        lines = stderr.strip().splitlines()
        assert code != 0, kind
        assert len(lines) == 1 and str(ckpt) in lines[0] and "ddgc-bench train" in lines[0], (kind, stderr)
        assert "targets scored" not in stdout, kind
        assert not (out / "run.json").exists(), kind  # nothing planned, nothing cached
    assert not marker.exists()  # no pickle code ran
    shutil.copyfile(default_checkpoint("ddgc"), ckpt)
    code, stdout, stderr = run(_argv(dataset, ckpt, out), capsys)
    assert code == 0, stderr
    assert "1 targets scored, 0 failed" in stdout and "1 shards run now, 0 kept from before" in stdout


def test_checkpoint_rewritten_at_the_same_path_is_another_configuration(dataset, tmp_path, capsys):
    import json

    from ddgc_model.checkpoint import load_checkpoint, save_checkpoint
    from ddgc_model.method import default_checkpoint

    ckpt, out = tmp_path / "ckpt.pt", tmp_path / "out"
    shutil.copyfile(default_checkpoint("ddgc"), ckpt)
    assert run(_argv(dataset, ckpt, out), capsys)[0] == 0
    sha = json.loads((out / "run.json").read_text())["config"]["method_inputs"]["checkpoint"]
    from ddgc_bench.io import sha256_file

    assert sha == sha256_file(ckpt)
    code, stdout, _ = run(_argv(dataset, ckpt, out), capsys)  # unchanged: resumes
    assert code == 0 and "0 shards run now, 1 kept from before" in stdout
    p = load_checkpoint(ckpt, "ddgc")  # a valid ddgc checkpoint with other bytes
    save_checkpoint(ckpt, p["config"], p["model"], train_state=p["train"], info={**p["info"], "note": "retrained"})
    code, stdout, stderr = run(_argv(dataset, ckpt, out), capsys)
    assert code != 0 and "kept from before" not in stdout
    line, = stderr.strip().splitlines()
    assert "checkpoint: sha256" in line and "changed" in line and "another --out" in line


class _AlwaysFails(RandomApproach):
    name = "always-fails"

    def sample(self, scene, n, rng):
        raise RuntimeError("boom")


def test_run_whose_every_target_failed_exits_non_zero(dataset, tmp_path, capsys):
    register("always-fails", f"{__name__}:_AlwaysFails")
    try:
        code, stdout, stderr = run(_argv(dataset, None, tmp_path / "out", "always-fails"), capsys)
    finally:
        unregister("always-fails")
    assert "0 targets scored, 1 failed" in stdout and "RuntimeError: boom" in stdout
    assert code != 0 and "all 1 targets failed" in stderr


_CAUSE = {"present": True}


class _FailsWhileTheCauseLasts(RandomApproach):
    name = "fails-for-a-while"

    def sample(self, scene, n, rng):
        if _CAUSE["present"]:
            raise RuntimeError("out of memory")
        return super().sample(scene, n, rng)


def test_retry_failed_runs_the_failed_target_again(dataset, tmp_path, capsys):
    register("fails-for-a-while", f"{__name__}:_FailsWhileTheCauseLasts")
    argv = _argv(dataset, None, tmp_path / "out", "fails-for-a-while")
    try:
        _CAUSE["present"] = True
        code, _, stderr = run(argv, capsys)
        assert code != 0 and "--retry-failed" in stderr
        _CAUSE["present"] = False
        code, stdout, _ = run(argv, capsys)
        assert code != 0 and "0 shards run now, 1 kept from before" in stdout
        code, stdout, _ = run(argv + ["--retry-failed"], capsys)
    finally:
        unregister("fails-for-a-while")
    assert code == 0 and "1 targets scored, 0 failed" in stdout and "1 shards run now, 0 kept" in stdout


def test_bad_option_is_the_runs_error_not_a_target_failure(dataset, tmp_path, capsys):
    code, stdout, stderr = run(_argv(dataset, None, tmp_path / "out", "random") + ["--option", "colour=3"],
                               capsys)
    assert code != 0 and "bad options" in stderr and "targets scored" not in stdout
    assert not (tmp_path / "out" / "run.json").exists()
    assert os.listdir(tmp_path) == []
