"""Validation during training, scored by the harness (``--val-data``)."""

from __future__ import annotations

import csv
import math

from ddgc_bench.methods.registry import model_config
from ddgc_model.checkpoint import load_checkpoint
from ddgc_model.train import Validation, train_model
from tests.ddgc_model.conftest import SMALL

VAL_KEYS = ("val_top10_epsilon", "val_collision_free", "val_below_table")


def test_two_epochs_validated_every_epoch_write_two_finite_rows(dataset, tmp_path):
    out = tmp_path / "v.pt"
    cfg = model_config("ddgc", "cpu-small", **SMALL)
    train_model(cfg, dataset, out, epochs=2, seed=1, val=Validation(str(dataset), every=1, targets=2, grasps=4))
    rows = list(csv.DictReader(out.with_suffix(".val.csv").open()))
    assert [int(r["epoch"]) for r in rows] == [1, 2]
    for r in rows:
        assert all(math.isfinite(float(r[k])) for k in VAL_KEYS)
        assert int(r["val_targets"]) == 2 and int(r["val_failures"]) == 0
        assert 0.0 <= float(r["val_collision_free"]) <= 1.0 and 0.0 <= float(r["val_below_table"]) <= 1.0
    assert out.with_suffix(".val.png").read_bytes()[:4] == b"\x89PNG"
    hist = load_checkpoint(out)["train"]["history"]
    assert [h["val_top10_epsilon"] for h in hist] == [float(r["val_top10_epsilon"]) for r in rows]
    assert "val_data" in load_checkpoint(out)["info"]
    from ddgc_model.method import _loaded

    assert not [k for k in _loaded if k[0] == str(out.resolve())]  # no model kept per validation


def test_the_best_validated_epoch_is_kept_beside_the_checkpoint(dataset, tmp_path):
    from ddgc_model.train import best_path

    out = tmp_path / "b.pt"
    cfg = model_config("ddgc", "cpu-small", **SMALL)
    train_model(cfg, dataset, out, epochs=3, seed=2, val=Validation(str(dataset), every=1, targets=2, grasps=4))
    hist = load_checkpoint(out)["train"]["history"]
    eps = [h["val_top10_epsilon"] for h in hist]
    best = load_checkpoint(best_path(out))
    want = 1 + eps.index(max(eps))  # the first epoch with the highest figure
    assert best["train"]["epoch"] == want
    assert best["train"]["history"][-1]["val_top10_epsilon"] == max(eps)
    assert best_path(out).name == "b.best.pt"
