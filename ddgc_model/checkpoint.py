"""Checkpoints of the learned generators: saved atomically, loaded without running code.

A checkpoint is a ``torch.save`` of plain data (tensors, numbers, strings) read back with
``torch.load(weights_only=True)``, so a file from elsewhere cannot execute anything. It carries
its format name and version, the method, the model config (JSON), the hand model's name and the
dataset schema version it was trained on, and the training state (epoch, step, history).
"""

from __future__ import annotations

import io
import os
import pickle
import re
import warnings
from pathlib import Path
from typing import Any

import torch

from ddgc_bench.errors import DataError
from ddgc_model.config import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, ModelConfig

__all__ = ["save_checkpoint", "load_checkpoint", "export_checkpoint", "checkpoint_header"]


def _hand_name() -> str:
    from ddgc_bench.hand.model import BARRETT

    return BARRETT.name


def _schema_version() -> int:
    from ddgc_bench.data.schema import SCHEMA_VERSION

    return SCHEMA_VERSION


def save_checkpoint(path: str | os.PathLike, cfg: ModelConfig, model_state: dict, *,
                    optim_state: dict | None = None, train_state: dict | None = None,
                    info: dict | None = None) -> Path:
    """Write a checkpoint to ``path`` (temporary file, fsync, rename)."""
    from ddgc_bench.io import atomic_write_bytes

    payload = {
        "format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION,
        "method": cfg.method, "config": cfg.to_json(), "hand": _hand_name(),
        "dataset_schema_version": _schema_version(),
        "model": model_state, "optim": optim_state or {}, "train": train_state or {},
        "info": info or {},
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    path = Path(path)
    atomic_write_bytes(path, buf.getvalue())
    return path


def _retrain_hint(method: str) -> str:
    return (f"train one with `ddgc-bench train --method {method} --data DATASET --out CKPT.pt` "
            "and pass --checkpoint CKPT.pt")


def _load_failure(exc: BaseException) -> str:
    """Why ``torch.load`` refused a file, as one whole clause (none of torch's own advice).

    A file that holds pickled code or objects other than plain data is refused by the
    weights-only unpickler before anything in it runs; torch's message is a paragraph (worded
    differently across versions) whose informative sentence, the refused global or opcode, is
    kept. Otherwise the first sentence of the message. Nothing is cut inside a word.
    """
    if isinstance(exc, KeyError):  # torch looked up a legacy-format magic number it did not find
        return "not a file torch wrote"
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).replace("WeightsUnpickler error:", "\n")
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines:
        return type(exc).__name__
    if lines[0].startswith("Weights only load failed"):
        detail = next((ln for ln in lines[1:] if re.search(r"unsupported|global|operand", ln, re.I)
                       and not ln.startswith(("(1)", "(2)", "Check the documentation"))), "")
        return ("it holds pickled objects other than plain tensors, refused without running them"
                + (f": {_first_sentence(detail)}" if detail else ""))
    return _first_sentence(lines[0])


def _first_sentence(line: str) -> str:
    end = line.find(". ")
    return line[:end] if end > 0 else line.rstrip(".")


def load_checkpoint(path: str | os.PathLike, method: str | None = None) -> dict[str, Any]:
    """Read and check a checkpoint; ``method`` given: it must be a checkpoint of that method.

    Returns the payload with ``config`` parsed into a :class:`ModelConfig`. Raises DataError
    (one line naming the file and the command to train a fitting one) for a missing, truncated
    or foreign file, another method, another hand or another dataset schema version.
    """
    path = Path(path)
    hint = _retrain_hint(method or "ddgc")
    if not path.is_file():
        raise DataError(f"{path}: no such checkpoint; {hint}")
    try:
        with warnings.catch_warnings():  # torch warns (several lines) about foreign pickle protocols
            warnings.simplefilter("ignore")
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError, AttributeError,
            KeyError, IndexError, TypeError) as exc:  # what torch.load raises on garbage varies
        raise DataError(f"{path}: not a readable ddgc-bench checkpoint (truncated or foreign: "
                        f"{_load_failure(exc)}); {hint}") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise DataError(f"{path}: not a ddgc-bench grasp-generator checkpoint; {hint}")
    if payload.get("format_version") != CHECKPOINT_VERSION:
        raise DataError(f"{path}: checkpoint format version {payload.get('format_version')}, this "
                        f"ddgc-bench reads {CHECKPOINT_VERSION}; {hint}")
    if method is not None and payload.get("method") != method:
        raise DataError(f"{path}: a '{payload.get('method')}' checkpoint, not '{method}'; {hint}")
    if payload.get("hand") != _hand_name():
        raise DataError(f"{path}: trained for hand '{payload.get('hand')}', this is "
                        f"'{_hand_name()}'; {hint}")
    if payload.get("dataset_schema_version") != _schema_version():
        raise DataError(f"{path}: trained on dataset schema version "
                        f"{payload.get('dataset_schema_version')}, this ddgc-bench writes "
                        f"{_schema_version()}; {hint}")
    try:
        payload["config"] = ModelConfig.from_json(payload["config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: checkpoint config unreadable ({exc}); {hint}") from None
    return payload


def checkpoint_header(path: str | os.PathLike, method: str | None = None) -> dict[str, Any]:
    """The checkpoint's metadata (method, config, training state and info), no weights."""
    p = load_checkpoint(path, method)
    return {k: v for k, v in p.items() if k not in ("model", "optim")}


def export_checkpoint(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Copy ``src`` to ``dst`` without the optimiser state and the critic (what inference needs)."""
    p = load_checkpoint(src)
    model = {k: v for k, v in p["model"].items() if not k.startswith("critic.")}
    train = {k: v for k, v in p["train"].items() if k != "rng"}
    return save_checkpoint(dst, p["config"], model, train_state=train, info=p["info"])
