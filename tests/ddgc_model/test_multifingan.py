"""Multi-FinGAN's differences from DDGC: configuration, image input and the grasp-type stage."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ddgc_bench.errors import InputError
from ddgc_model.config import ddgc_config
from ddgc_model.data import scene_image
from ddgc_model.multifingan import multifingan_config
from ddgc_model.networks import GraspModel


def test_config_differs_from_ddgc_where_the_paper_says():
    mf, dd = multifingan_config(), ddgc_config()
    assert mf.method == "multifingan" and dd.method == "ddgc"
    assert mf.in_channels == 3 and dd.in_channels == 4
    assert mf.weights.plane == 0.0 and dd.weights.plane == 20.0
    assert mf.weights.contact_dead_zone == 0.01 and dd.weights.contact_dead_zone == 0.05
    assert mf.encoder == dd.encoder and mf.lr == dd.lr  # same machinery otherwise
    with pytest.raises(InputError, match="did you mean 'paper'"):
        multifingan_config("papr")


def test_image_hides_everything_but_the_target():
    rgb = np.zeros((8, 8, 3), np.uint8)
    rgb[:, :4] = 40
    masks = np.full((8, 8), -1, np.int16)
    masks[:, :2] = 0  # target
    masks[:, 2:4] = 1  # another object
    mf = scene_image(rgb, masks, 0, multifingan_config(image_size=8))
    dd = scene_image(rgb, masks, 0, ddgc_config(image_size=8))
    assert mf.shape == (3, 8, 8) and dd.shape == (4, 8, 8)
    # the other object's pixels are white for Multi-FinGAN and untouched for DDGC
    assert torch.allclose(mf[:, :, 2:4], mf[:, :, 6:8]) and not torch.allclose(mf[:, :, 0:2], mf[:, :, 6:8])
    assert not torch.allclose(dd[:3, :, 2:4], dd[:3, :, 6:8])
    assert torch.equal(dd[3, :, :2], torch.ones(8, 2)) and dd[3, :, 2:].sum() == 0


def test_untrained_generator_starts_from_the_grasp_type():
    cfg = multifingan_config(n_types=3, type_spreads=(0.0, math.pi / 4, math.pi / 2),
                             type_dofs=((0.0, 1.2, 1.2, 1.2), (math.pi / 4, 1.0, 1.0, 1.0),
                                        (math.pi / 2, 0.9, 0.9, 0.9)))
    torch.manual_seed(0)
    model = GraspModel(cfg)
    feats, logits = model.encode(torch.zeros(3, 3, 128, 128))
    assert logits.shape == (3, 3)
    R0 = torch.eye(3).expand(3, 3, 3)
    centre = torch.tensor([[0.0, 0.0, 0.05]]).expand(3, 3)
    R, spread, T = model.generate(feats, R0, centre, torch.tensor([0, 1, 2]))
    # zero-initialised heads: the seeds come back unchanged, the palm backed off 10 cm along the
    # approach (+z of the identity seed), spreads at the types' (clamped) values
    assert torch.allclose(R, R0, atol=1e-6)
    assert torch.allclose(T, centre - torch.tensor([0.0, 0.0, cfg.init_standoff]), atol=1e-6)
    assert spread.detach().numpy() == pytest.approx([0.0, math.pi / 4, math.pi / 2], abs=4e-3)
