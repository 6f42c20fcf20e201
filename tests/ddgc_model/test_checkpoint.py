"""Checkpoint refusals are whole one-line messages that run nothing of the file."""

from __future__ import annotations

import io
import pickle

import pytest
import torch

from ddgc_bench.errors import DataError
from ddgc_model.checkpoint import load_checkpoint
from ddgc_model.method import default_checkpoint


class _Evil:
    """Unpickling this calls ``open(marker, "w")``: the file appears only if pickle code ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _refusal(path) -> str:
    with pytest.raises(DataError) as exc:
        load_checkpoint(path, "ddgc")
    return str(exc.value)


def test_refusals_are_whole_sentences_naming_the_file_and_what_to_do(tmp_path):
    marker = tmp_path / "pickle-code-ran"
    buf = io.BytesIO()
    torch.save({"format": _Evil(marker)}, buf)
    (tmp_path / "evil.pt").write_bytes(buf.getvalue())
    (tmp_path / "evil-plain.pt").write_bytes(pickle.dumps({"format": _Evil(marker)}))
    good = default_checkpoint("ddgc").read_bytes()
    (tmp_path / "trunc.pt").write_bytes(good[: len(good) // 2])
    (tmp_path / "text.pt").write_text("junk\n")  # torch reads it as a legacy magic number: KeyError

    evil = _refusal(tmp_path / "evil.pt")
    assert "refused without running them" in evil and "GLOBAL io.open" in evil
    assert "weights_only" not in evil  # torch's advice to load it unsafely is not passed on
    assert "refused without running them" in _refusal(tmp_path / "evil-plain.pt")
    trunc = _refusal(tmp_path / "trunc.pt")
    assert "(truncated or foreign: PytorchStreamReader failed reading zip archive: failed finding " \
           "central directory);" in trunc
    assert "(truncated or foreign: not a file torch wrote);" in _refusal(tmp_path / "text.pt")
    for path in ("evil.pt", "evil-plain.pt", "trunc.pt", "text.pt"):
        msg = _refusal(tmp_path / path)
        assert "\n" not in msg and msg.startswith(str(tmp_path / path))
        assert msg.endswith("and pass --checkpoint CKPT.pt")
    assert not marker.exists()
