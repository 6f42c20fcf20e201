"""ResNet encoder: torchvision-compatible names and counts, presets, weight loading, input prep."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ddgc_bench.errors import InputError
from ddgc_model.encoder import (
    ENCODER_PRESETS,
    IMAGENET_MEAN,
    IMAGENET_STD,
    ResNetEncoder,
    build_encoder,
    image_tensor,
    load_torchvision_weights,
    normalise_rgb,
)


def n_params(m: torch.nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def test_parameter_counts_match_torchvision():
    assert n_params(build_encoder("resnet50", 3, 1000)) == 25_557_032
    assert n_params(build_encoder("resnet18", 3, 1000)) == 11_689_512
    # no head: resnet50 minus its 2048x1000 fc
    assert n_params(build_encoder("resnet50", 3)) == 25_557_032 - 2048 * 1000 - 1000
    # the 4th input channel adds one 7x7 filter slice per stem output
    assert n_params(build_encoder("resnet18", 4)) - n_params(build_encoder("resnet18", 3)) == 64 * 49
    small = build_encoder("cpu-small", 4)
    assert n_params(small) == 310_240
    assert n_params(small) < 1_000_000


def test_state_dict_keys_follow_torchvision():
    sd50 = build_encoder("resnet50", 3, 1000).state_dict()
    assert len(sd50) == 320
    for key in ("conv1.weight", "bn1.running_mean", "layer1.0.conv3.weight", "layer1.0.downsample.0.weight",
                "layer1.0.downsample.1.running_var", "layer2.3.bn2.bias", "layer4.2.bn3.running_var",
                "layer4.0.downsample.1.num_batches_tracked", "fc.weight", "fc.bias"):
        assert key in sd50, key
    assert tuple(sd50["layer4.0.downsample.0.weight"].shape) == (2048, 1024, 1, 1)
    assert tuple(sd50["layer2.0.conv2.weight"].shape) == (128, 128, 3, 3)  # stride sits on the 3x3
    assert tuple(sd50["fc.weight"].shape) == (1000, 2048)
    sd18 = build_encoder("resnet18", 3, 1000).state_dict()
    assert len(sd18) == 122
    assert "layer1.0.downsample.0.weight" not in sd18  # 64 -> 64, stride 1: identity shortcut
    assert tuple(sd18["layer2.0.downsample.0.weight"].shape) == (128, 64, 1, 1)
    assert "layer4.1.bn2.running_var" in sd18 and "layer4.1.conv3.weight" not in sd18
    assert not any(k.startswith("fc.") for k in build_encoder("resnet18", 3).state_dict())


@pytest.mark.parametrize("preset, dim, batch", [("cpu-small", 128, 3), ("resnet18", 512, 2), ("resnet50", 2048, 1)])
@pytest.mark.parametrize("size", [128, 256])
def test_output_shapes(preset, dim, batch, size):
    torch.manual_seed(0)
    enc = build_encoder(preset, 4, num_classes=7).eval()
    assert enc.feature_dim == dim == ENCODER_PRESETS[preset].feature_dim
    with torch.no_grad():
        x = torch.randn(batch, 4, size, size)
        feats = enc(x)
        f2, logits = enc.classify(x)
    assert feats.shape == (batch, dim) and feats.dtype == torch.float32
    assert logits.shape == (batch, 7)
    assert torch.equal(feats, f2)
    assert torch.isfinite(feats).all() and (feats >= 0).all()  # pooled after a ReLU


def test_classify_without_head_and_wrong_channels_raise():
    enc = build_encoder("cpu-small", 3)
    with pytest.raises(InputError, match="num_classes"):
        enc.classify(torch.zeros(1, 3, 64, 64))
    with pytest.raises(InputError, match=r"\(B, 3, H, W\)"):
        enc(torch.zeros(1, 4, 64, 64))


def test_unknown_preset_suggests():
    with pytest.raises(InputError, match="did you mean 'resnet50'"):
        build_encoder("resnet5O", 4)
    with pytest.raises(InputError, match="cpu-small"):
        build_encoder("vgg16", 4)


def test_fresh_init():
    torch.manual_seed(1)
    enc = build_encoder("resnet18", 4, zero_init_residual=True)
    assert torch.all(enc.bn1.weight == 1) and torch.all(enc.bn1.bias == 0)
    assert torch.all(enc.layer3[1].bn2.weight == 0)
    assert torch.all(enc.layer3[1].bn1.weight == 1)
    # kaiming normal, fan_out, relu: std = sqrt(2 / (out * k * k))
    w = enc.layer3[1].conv1.weight
    expected = np.sqrt(2.0 / (256 * 9))
    assert abs(w.std().item() / expected - 1) < 0.02
    assert abs(w.mean().item()) < 0.05 * expected


def test_determinism_under_seed():
    outs = []
    for _ in range(2):
        torch.manual_seed(7)
        enc = build_encoder("cpu-small", 4, num_classes=7)
        x = torch.randn(2, 4, 128, 128)
        outs.append((enc.state_dict(), enc.classify(x)))
    (sd_a, (f_a, l_a)), (sd_b, (f_b, l_b)) = outs
    assert all(torch.equal(sd_a[k], sd_b[k]) for k in sd_a)
    assert torch.equal(f_a, f_b) and torch.equal(l_a, l_b)
    torch.manual_seed(8)
    other = build_encoder("cpu-small", 4, num_classes=7).state_dict()
    assert not torch.equal(other["conv1.weight"], sd_a["conv1.weight"])


def test_cpu_small_forward_backward():
    torch.manual_seed(2)
    enc = build_encoder("cpu-small", 4, num_classes=7).train()
    x = torch.randn(2, 4, 128, 128)
    feats, logits = enc.classify(x)
    loss = feats.pow(2).mean() + torch.nn.functional.binary_cross_entropy_with_logits(logits, torch.ones(2, 7))
    loss.backward()
    grads = [p.grad for p in enc.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert enc.conv1.weight.grad[:, 3].abs().sum() > 0  # the mask channel learns
    assert enc.bn1.num_batches_tracked.item() == 1


def _saved_resnet18(tmp_path, seed=3):
    torch.manual_seed(seed)
    src = build_encoder("resnet18", 3, 1000)
    with torch.no_grad():  # non-default BN stats so a copy is distinguishable from a fresh init
        for m in src.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-1, 1)
                m.running_var.uniform_(0.5, 2)
                m.weight.uniform_(0.5, 1.5)
                m.num_batches_tracked.fill_(12345)
    path = tmp_path / "resnet18.pth"
    sd = {k: v.clone() for k, v in src.state_dict().items()}
    torch.save(sd, path)
    return path, sd


def test_load_into_four_channels_round_trip(tmp_path):
    path, saved = _saved_resnet18(tmp_path)
    torch.manual_seed(99)
    enc = build_encoder("resnet18", 4, num_classes=7)
    fresh_fc = enc.fc.weight.detach().clone()
    skipped = load_torchvision_weights(enc, path)
    assert skipped == ["fc.weight", "fc.bias"]
    got = enc.state_dict()
    w = got["conv1.weight"]
    assert w.shape == (64, 4, 7, 7)
    assert torch.equal(w[:, :3], saved["conv1.weight"])
    assert torch.allclose(w[:, 3], saved["conv1.weight"].mean(dim=1), atol=0, rtol=0)
    for k, v in saved.items():
        if k not in ("conv1.weight", "fc.weight", "fc.bias"):
            assert torch.equal(got[k], v), k
    assert got["layer3.1.bn2.num_batches_tracked"].item() == 12345
    assert torch.equal(enc.fc.weight, fresh_fc)  # the new head keeps its init
    # the loaded encoder runs and matches a 3-channel copy when the mask channel is zero
    ref = build_encoder("resnet18", 3, 1000)
    assert load_torchvision_weights(ref, path) == []
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        a = enc.eval()(torch.cat([x, torch.zeros(1, 1, 64, 64)], 1))
        b = ref.eval()(x)
    assert torch.allclose(a, b, atol=1e-5)


def test_load_without_head_and_without_batch_counters(tmp_path):
    path, saved = _saved_resnet18(tmp_path)
    old_style = {k: v for k, v in saved.items() if not k.endswith("num_batches_tracked")}
    p2 = tmp_path / "old.pth"
    torch.save(old_style, p2)
    enc = build_encoder("resnet18", 3)
    assert load_torchvision_weights(enc, p2) == ["fc.weight", "fc.bias"]
    assert torch.equal(enc.conv1.weight, saved["conv1.weight"])
    assert torch.equal(enc.layer4[1].bn2.running_var, saved["layer4.1.bn2.running_var"])


def test_shape_mismatch_is_input_error_and_leaves_encoder_alone(tmp_path):
    path, _ = _saved_resnet18(tmp_path)
    torch.manual_seed(5)
    enc = build_encoder("resnet50", 4)
    before = {k: v.clone() for k, v in enc.state_dict().items()}
    with pytest.raises(InputError, match=r"resnet18\.pth.*resnet50") as info:
        load_torchvision_weights(enc, path)
    assert "\n" not in str(info.value)
    assert all(torch.equal(before[k], v) for k, v in enc.state_dict().items())
    small = build_encoder("cpu-small", 3)
    with pytest.raises(InputError, match="conv1.weight"):
        load_torchvision_weights(small, path)


def test_missing_tensor_is_input_error(tmp_path):
    _, saved = _saved_resnet18(tmp_path)
    del saved["layer2.0.downsample.1.running_mean"]
    p = tmp_path / "partial.pth"
    torch.save(saved, p)
    with pytest.raises(InputError, match="1 tensors missing.*layer2.0.downsample.1.running_mean"):
        load_torchvision_weights(build_encoder("resnet18", 4), p)


def test_garbage_files_are_input_errors(tmp_path):
    enc = build_encoder("cpu-small", 4)
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"definitely not a checkpoint \x00\x01\x02" * 20)
    with pytest.raises(InputError, match="junk.pth.*not a readable") as info:
        load_torchvision_weights(enc, junk)
    assert "\n" not in str(info.value)
    listy = tmp_path / "list.pth"
    torch.save([torch.zeros(3)], listy)
    with pytest.raises(InputError, match="list.pth.*list, not a state dict"):
        load_torchvision_weights(enc, listy)
    with pytest.raises(InputError, match="nope.pth.*does not exist"):
        load_torchvision_weights(enc, tmp_path / "nope.pth")
    # a pickled module is refused by weights_only loading
    whole = tmp_path / "module.pth"
    torch.save(torch.nn.Linear(2, 2), whole)
    with pytest.raises(InputError, match="module.pth.*not a readable"):
        load_torchvision_weights(enc, whole)


def test_normalise_rgb():
    rgb = np.zeros((2, 5, 6, 3), np.uint8)
    rgb[..., 0] = 255
    rgb[1, ..., 2] = 51
    out = normalise_rgb(rgb)
    assert out.shape == (2, 3, 5, 6) and out.dtype == torch.float32
    m, s = IMAGENET_MEAN, IMAGENET_STD
    assert out[0, 0, 0, 0].item() == pytest.approx((1 - m[0]) / s[0], abs=1e-6)
    assert out[0, 1, 2, 3].item() == pytest.approx(-m[1] / s[1], abs=1e-6)
    assert out[1, 2, 4, 5].item() == pytest.approx((0.2 - m[2]) / s[2], abs=1e-6)
    as_float = normalise_rgb(torch.from_numpy(rgb[0]).float() / 255)
    assert as_float.shape == (3, 5, 6)
    assert torch.allclose(as_float, out[0], atol=1e-6)
    with pytest.raises(InputError, match="uint8"):
        normalise_rgb(np.zeros((4, 4, 3), np.int32))
    with pytest.raises(InputError, match=r"\(B, H, W, 3\)"):
        normalise_rgb(np.zeros((3, 4, 4), np.uint8))


def test_image_tensor_resizes_and_stacks_mask():
    rgb = np.full((2, 64, 96, 3), 128, np.uint8)
    rgb[:, :, 48:] = 255
    mask = np.zeros((2, 64, 96), bool)
    mask[0, 16:48, 24:72] = True
    x = image_tensor(rgb, mask, 32)
    assert x.shape == (2, 4, 32, 32) and x.dtype == torch.float32
    assert set(torch.unique(x[:, 3]).tolist()) == {0.0, 1.0}
    # the box covers rows 16..47 of 64 and columns 24..71 of 96 -> rows 8..23, columns 8..23 of 32
    expect = torch.zeros(32, 32)
    expect[8:24, 8:24] = 1
    assert torch.equal(x[0, 3], expect)
    assert x[1, 3].sum() == 0
    # flat regions keep their normalised value; the left/right halves stay separated at column 16
    m, s = IMAGENET_MEAN, IMAGENET_STD
    assert x[0, 0, 5, 3].item() == pytest.approx((128 / 255 - m[0]) / s[0], abs=1e-5)
    assert x[0, 0, 5, 28].item() == pytest.approx((1 - m[0]) / s[0], abs=1e-5)
    no_mask = image_tensor(rgb, None, 32)
    assert no_mask.shape == (2, 3, 32, 32)
    assert torch.equal(no_mask, x[:, :3])
    same = image_tensor(rgb[:, :, :64], mask[:, :, :64], 64)  # no resize needed
    assert torch.equal(same[:, :3], normalise_rgb(rgb[:, :, :64]))
    assert torch.equal(same[0, 3].bool(), torch.from_numpy(mask[0, :, :64]))
    with pytest.raises(InputError, match="mask"):
        image_tensor(rgb, mask[:, :32], 32)
    with pytest.raises(InputError, match="batched"):
        image_tensor(rgb[0], None, 32)


def test_image_tensor_feeds_encoder():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (2, 150, 200, 3), dtype=np.uint8)
    mask = rng.random((2, 150, 200)) > 0.7
    torch.manual_seed(0)
    enc = build_encoder("cpu-small", 4).eval()
    assert isinstance(enc, ResNetEncoder)
    with torch.no_grad():
        feats = enc(image_tensor(rgb, mask, 128))
    assert feats.shape == (2, 128)
    assert not torch.allclose(feats[0], feats[1])
