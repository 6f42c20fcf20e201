"""Model configs: presets carry the paper's optimisation and the #16 training changes; a config
saved before those fields existed loads with the behaviour it was trained with."""

from __future__ import annotations

import json

import pytest

from ddgc_bench.errors import InputError
from ddgc_bench.methods.registry import model_config
from ddgc_model.config import ModelConfig


def test_cpu_small_uses_the_paper_weights_critic_steps_and_optimiser():
    cfg = model_config("ddgc", "cpu-small")
    assert (cfg.weights.disc, cfg.weights.orientation, cfg.weights.contact, cfg.weights.plane) == (1.0, 1.0, 100.0, 20.0)
    assert cfg.n_critic == 5 and cfg.lr == 1e-4 and cfg.betas == (0.5, 0.999)
    assert cfg.seed_mode == "test" and cfg.yaw_aligned and cfg.plane_sweep_steps == 3
    assert cfg.train_levels == ()


def test_multifingan_learns_from_single_objects_by_default_clutter_on_request():
    assert model_config("multifingan", "cpu-small").train_levels == (1,)
    assert model_config("multifingan", "paper").train_levels == (1,)
    assert model_config("multifingan", "cpu-small", train_levels=()).train_levels == ()


def test_a_config_without_the_new_fields_loads_with_the_old_behaviour():
    d = json.loads(model_config("ddgc", "cpu-small").to_json())
    for k in ("seed_mode", "train_seed_cone_deg", "yaw_aligned", "plane_sweep_steps", "train_levels"):
        del d[k]
    d["future_field"] = 1  # unknown fields are ignored
    old = ModelConfig.from_json(json.dumps(d))
    assert old.seed_mode == "gt-noise" and not old.yaw_aligned and old.plane_sweep_steps == 0
    assert old.train_levels == ()
    new = model_config("multifingan", "cpu-small")
    assert ModelConfig.from_json(new.to_json()) == new


def test_unknown_seed_mode_suggests():
    with pytest.raises(InputError, match="did you mean 'test'"):
        model_config("ddgc", seed_mode="tset")
