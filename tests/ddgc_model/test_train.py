"""Training, checkpoints and the method plug-ins of DDGC and Multi-FinGAN on a tiny real dataset."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ddgc_bench.data import GenConfig, generate_dataset
from ddgc_bench.errors import DataError
from ddgc_bench.methods.conformance import check_method, tiny_scene_input
from ddgc_bench.methods.registry import model_config
from ddgc_model.checkpoint import export_checkpoint, load_checkpoint, save_checkpoint
from ddgc_model.train import train_model

from tests.ddgc_model.conftest import SMALL, TINY_GRASPS


@pytest.fixture(scope="module")
def trained(dataset, tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt")
    out = {}
    for method in ("ddgc", "multifingan"):
        # Multi-FinGAN's clutter-trained variant: the tiny set's one single-object scene has one grasp type
        cfg = model_config(method, "cpu-small", **SMALL, **({"train_levels": ()} if method == "multifingan" else {}))
        out[method] = (d / f"{method}.pt", train_model(cfg, dataset, d / f"{method}.pt", epochs=2, seed=3))
    return out


def test_two_epoch_training_writes_checkpoint_curves_and_changes_weights(trained):
    from ddgc_model.networks import GraspModel

    for method, (path, res) in trained.items():
        assert res.epochs_done == 2 and res.epochs_before == 0 and res.steps == 2
        p = load_checkpoint(path, method)
        hist = p["train"]["history"]
        assert [h["epoch"] for h in hist] == [1, 2]
        for key in ("D_loss", "contact", "collision", "orientation", "plane", "G_total"):
            assert all(math.isfinite(h[key]) for h in hist)
        assert path.with_suffix(".losses.csv").read_text().startswith("epoch,step,")
        assert path.with_suffix(".losses.png").read_bytes()[:4] == b"\x89PNG"
        torch.manual_seed(3)
        fresh = GraspModel(p["config"]).state_dict()
        changed = [k for k, v in p["model"].items() if v.dtype.is_floating_point
                   and not torch.equal(v, fresh[k])]
        assert any(k.startswith("generator.") for k in changed)
        assert any(k.startswith("critic.") for k in changed)
        assert any(k.startswith("encoder.") for k in changed)
    mf = load_checkpoint(trained["multifingan"][0])["config"]
    assert mf.n_types == 2 and mf.image_mode == "target-rgb" and mf.weights.plane == 0.0
    assert mf.type_spreads == pytest.approx((0.0, math.pi / 2))


def test_same_seed_same_weights_and_resume_continues(dataset, tmp_path):
    cfg = model_config("ddgc", "cpu-small", **SMALL)
    a = train_model(cfg, dataset, tmp_path / "a.pt", epochs=1, seed=5)
    b = train_model(cfg, dataset, tmp_path / "b.pt", epochs=1, seed=5)
    sa, sb = load_checkpoint(a.checkpoint)["model"], load_checkpoint(b.checkpoint)["model"]
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    r = train_model(cfg, dataset, tmp_path / "a.pt", epochs=2, seed=5)
    assert r.epochs_before == 1 and r.epochs_done == 2
    # resuming 1 -> 2 gives the same weights as training 0 -> 2 in one go
    c = train_model(cfg, dataset, tmp_path / "c.pt", epochs=2, seed=5)
    sr, sc = load_checkpoint(r.checkpoint)["model"], load_checkpoint(c.checkpoint)["model"]
    assert all(torch.allclose(sr[k].float(), sc[k].float(), atol=1e-6) for k in sr)


def test_ctrl_c_during_training_keeps_the_last_checkpoint(dataset, tmp_path):
    cfg = model_config("ddgc", "cpu-small", **SMALL)
    out = tmp_path / "k.pt"

    def interrupt(stage, done, total):
        if stage == "train" and done == 2:  # the first iteration of the second epoch
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_model(cfg, dataset, out, epochs=3, seed=1, on_progress=interrupt)
    assert load_checkpoint(out)["train"]["epoch"] == 1
    assert not list(tmp_path.glob("*.tmp"))
    assert train_model(cfg, dataset, out, epochs=3, seed=1).epochs_before == 1


def test_bad_checkpoints_give_one_line_errors(trained, tmp_path, monkeypatch):
    ddgc_path = trained["ddgc"][0]
    with pytest.raises(DataError, match="a 'multifingan' checkpoint, not 'ddgc'"):
        load_checkpoint(trained["multifingan"][0], "ddgc")
    bad = tmp_path / "trunc.pt"
    bad.write_bytes(ddgc_path.read_bytes()[:200])
    with pytest.raises(DataError, match="truncated or foreign"):
        load_checkpoint(bad, "ddgc")
    (tmp_path / "text.pt").write_text("hello")
    with pytest.raises(DataError, match="ddgc-bench train"):
        load_checkpoint(tmp_path / "text.pt", "ddgc")
    with pytest.raises(DataError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "missing.pt", "ddgc")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "foreign.pt")
    with pytest.raises(DataError, match="not a ddgc-bench grasp-generator checkpoint"):
        load_checkpoint(tmp_path / "foreign.pt")
    p = load_checkpoint(ddgc_path)
    import ddgc_model.checkpoint as ck

    monkeypatch.setattr(ck, "_hand_name", lambda: "OtherHand")
    save_checkpoint(tmp_path / "hand.pt", p["config"], p["model"])
    monkeypatch.undo()
    with pytest.raises(DataError, match="trained for hand 'OtherHand'"):
        load_checkpoint(tmp_path / "hand.pt")
    monkeypatch.setattr(ck, "_schema_version", lambda: 99)
    save_checkpoint(tmp_path / "schema.pt", p["config"], p["model"])
    monkeypatch.undo()
    with pytest.raises(DataError, match="dataset schema version 99"):
        load_checkpoint(tmp_path / "schema.pt")


def test_training_data_without_grasps_is_refused(tmp_path):
    cfg = GenConfig(object_set="household", levels=(1,), scenes_per_level=1, image_size=32,
                    scenes_per_shard=1, grasps=False)
    generate_dataset(tmp_path / "nog", cfg)
    with pytest.raises(DataError, match="has no grasps"):
        train_model(model_config("ddgc", **SMALL), tmp_path / "nog", tmp_path / "x.pt", epochs=1)


def test_methods_conform_and_sample_from_checkpoints(trained, tmp_path):
    from ddgc_bench.methods import get_method

    scene = tiny_scene_input()
    for method, (path, _) in trained.items():
        small = export_checkpoint(path, tmp_path / f"{method}-export.pt")
        assert small.stat().st_size < path.stat().st_size
        assert check_method(method, {"checkpoint": str(small)}) == []
        m = get_method(method, checkpoint=str(small))
        out = m.sample(scene, 7, np.random.default_rng(0))
        assert out.world_T_hand.shape == (7, 4, 4) and out.dofs.shape == (7, 4)
        # table-aware inference (#16): the harness closes from the open hand
        assert out.closing == "open" and (out.dofs[:, 1:] == 0).all()
        # seeds approach from above: the palm's +z points down within the cone
        assert (out.world_T_hand[:, 2, 2] < 0).all()
        assert out.info["checkpoint_sha256"]
        u = get_method(method, checkpoint=str(small), untrained=True).sample(scene, 3, np.random.default_rng(0))
        assert u.info["checkpoint_sha256"] == "untrained"
    with pytest.raises(DataError, match="not 'ddgc'"):
        get_method("ddgc", checkpoint=str(trained["multifingan"][0])).sample(scene, 2, np.random.default_rng(0))


def test_dataset_items_hold_only_good_grasps_and_the_quantile_keeps_the_better_half(dataset):
    from ddgc_bench.data import open_dataset
    from ddgc_model.data import SceneGraspDataset

    cfg = model_config("ddgc", **SMALL).replace(train_cone_deg=180.0, yaw_aligned=False)  # world frame
    all_items = SceneGraspDataset(dataset, cfg).items
    best = SceneGraspDataset(dataset, cfg.replace(good_quantile=0.5)).items
    assert [(i.scene, i.target) for i in all_items] == [(i.scene, i.target) for i in best]
    with open_dataset(dataset) as ds:
        for a, b in zip(all_items, best):
            g = ds.scene(a.scene).grasps[a.target]
            good = g.collision_free & (g.epsilon > 0)
            if not good.any():  # the collision-free fallback: no quantile to apply
                continue
            assert len(a.R) == good.sum() and len(b.R) <= len(a.R)
            eps = g.epsilon[good]
            kept = np.isin(g.poses[good, :3, 3][:, 0], b.T[:, 0])
            assert (eps[kept] >= np.quantile(eps, 0.5)).all()


def test_dataset_cone_keeps_only_grasps_approaching_from_above(dataset):
    from ddgc_bench.data import open_dataset
    from ddgc_model.data import SceneGraspDataset

    cfg = model_config("ddgc", **SMALL).replace(train_cone_deg=60.0)
    items = SceneGraspDataset(dataset, cfg).items
    checked = 0
    with open_dataset(dataset) as ds:
        for it in items:
            g = ds.scene(it.scene).grasps[it.target]
            down = -g.poses[:, 2, 2]  # the approach axis (palm +z) against world -z
            good = g.collision_free & (g.epsilon > 0) & (down >= np.cos(np.radians(60.0)))
            if not good.any():  # the collision-free fallback
                continue
            assert len(it.R) == good.sum()
            assert (-it.R[:, 2, 2] >= np.cos(np.radians(60.0)) - 1e-12).all()
            checked += 1
    assert checked > 0


def test_a_checkpoint_being_trained_is_locked_and_released_after_an_error(tmp_path):
    from ddgc_bench.errors import LockError
    from ddgc_bench.lock import file_lock

    out = tmp_path / "x.pt"
    cfg = model_config("ddgc", **SMALL)
    with file_lock(out, "train"), pytest.raises(LockError, match=r"x\.pt is in use by `ddgc-bench train`"):
        train_model(cfg, tmp_path / "no-data", out, epochs=1)
    with pytest.raises(DataError):  # the lock is free again; the error is the data's, then released
        train_model(cfg, tmp_path / "no-data", out, epochs=1)
    assert not (tmp_path / "x.pt.lock").exists()


def test_training_seeds_are_drawn_as_at_inference_or_near_the_real_grasp():
    from ddgc_model.frames import downward_seeds
    from ddgc_model.train import training_seeds

    R = torch.eye(3).expand(5, 3, 3)  # real grasps approaching upwards: test seeds ignore them
    test = model_config("ddgc", **SMALL)
    a = training_seeds(test, R, torch.Generator().manual_seed(0), (1, 2, 3))
    ref = downward_seeds(5, test.train_seed_cone_deg, np.random.default_rng(np.random.SeedSequence((1, 2, 3))))
    torch.testing.assert_close(a, torch.as_tensor(ref, dtype=torch.float32))
    assert (-a[:, 2, 2] >= math.cos(math.radians(test.train_seed_cone_deg)) - 1e-6).all()
    old = test.replace(seed_mode="gt-noise", seed_rotation_std=0.01)
    b = training_seeds(old, R, torch.Generator().manual_seed(0), (1, 2, 3))
    assert (b[:, 2, 2] > 0.99).all()


def test_plane_loss_covers_the_open_hand_and_the_closing_sweep():
    from ddgc_model import losses as L
    from ddgc_model.geometry import PosedHand
    from ddgc_model.train import _plane_loss, sweep_dofs

    posed = PosedHand(dtype=torch.float32)
    pose = torch.eye(4)[None].clone()
    pose[0, :3, :3] = torch.tensor([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # approach down
    pose.requires_grad_(True)
    hi = posed.dof_upper
    closed = torch.tensor([[0.0, hi[1], hi[2], hi[3]]])
    assert torch.equal(sweep_dofs(closed, posed.sets.finger_dof, 0.0)[0, 1:], torch.zeros(3))
    lows = [posed.points(pose, sweep_dofs(closed, posed.sets.finger_dof, u))[..., 2].amin().item()
            for u in (0.0, 1 / 3, 2 / 3, 1.0)]
    # the fingertips swing out and down on the way from open to closed
    assert min(lows[1:3]) < min(lows[0], lows[3]) - 0.01
    table = torch.tensor([min(lows[0], lows[3]) - 0.005])  # under both ends, over the sweep's middle
    surface = posed.points(pose, closed)
    assert L.plane_loss(surface, table).item() == 0.0
    assert _plane_loss(posed, pose, closed, surface, table, 0).item() == 0.0
    swept = _plane_loss(posed, pose, closed, surface, table, 3)
    assert swept.item() > 0.0
    (g,) = torch.autograd.grad(swept, pose)
    assert g[0, 2, 3] < 0  # raising the palm lowers the loss


def test_multifingan_default_reads_only_single_object_scenes(dataset):
    from ddgc_model.data import SceneGraspDataset

    single = SceneGraspDataset(dataset, model_config("multifingan", **SMALL))
    assert {it.n_objects for it in single.items} == {1}
    clutter = SceneGraspDataset(dataset, model_config("multifingan", **SMALL, train_levels=()))
    assert {it.n_objects for it in clutter.items} == {1, 2}
    with pytest.raises(DataError, match="clutter level"):
        SceneGraspDataset(dataset, model_config("ddgc", **SMALL, train_levels=(7,)))


def test_yaw_aligned_items_are_the_world_items_rotated_by_the_camera_yaw(dataset):
    from ddgc_bench.data import open_dataset
    from ddgc_model.data import SceneGraspDataset
    from ddgc_model.frames import world_T_net

    cfg = model_config("ddgc", **SMALL)
    world = SceneGraspDataset(dataset, cfg.replace(yaw_aligned=False)).items
    aligned = SceneGraspDataset(dataset, cfg).items
    with open_dataset(dataset) as ds:
        for w, a in zip(world, aligned):
            W = world_T_net(ds.scene(w.scene, grasps=False).world_T_camera, True)
            assert not np.allclose(W, np.eye(4))
            R = W[:3, :3]
            np.testing.assert_allclose(R @ a.R, w.R, atol=1e-9)
            np.testing.assert_allclose(a.T @ R.T, w.T, atol=1e-9)
            np.testing.assert_allclose(R @ a.centre, w.centre, atol=1e-9)
            np.testing.assert_allclose(a.obj_points[:w.n_objects] @ R.T, w.obj_points[:w.n_objects], atol=1e-9)
            np.testing.assert_allclose(a.obj_normals @ R.T, w.obj_normals, atol=1e-9)
            assert a.table_height == w.table_height


def test_training_refinement_stops_fingers_at_the_table_with_refine_table():
    from ddgc_model.geometry import PosedHand
    from ddgc_model.refinement import FingerRefinement
    from ddgc_model.train import training_refinement

    posed = PosedHand(dtype=torch.float32)
    refine = FingerRefinement(posed, touch_distance=0.01, n_steps=24)
    pose = torch.eye(4)[None].clone()
    pose[0, :3, :3] = torch.tensor([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # approach down
    pose[0, 2, 3] = 0.08  # fully closed fingertips reach below z = 0
    # an "object" under the table top z = 0 that the fingertips reach half-way through closing
    closed = torch.tensor([[0.0, *(0.5 * posed.dof_upper[1:]).tolist()]])
    target = posed.points(pose, closed, "surface")
    target = target[:, target[0, :, 2] < -0.005]
    table = torch.zeros(1)
    spread = torch.zeros(1)
    cfg = model_config("ddgc", **SMALL)
    through = training_refinement(refine, cfg.replace(refine_table=False), pose, spread, target, table)
    stopped = training_refinement(refine, cfg.replace(refine_table=True), pose, spread, target, table)
    assert (stopped[0, 1:] < through[0, 1:]).all()  # stopped short of the object under the table
    assert posed.points(pose, stopped, "surface")[..., 2].min() > -1e-3
    assert posed.points(pose, through, "surface")[..., 2].min() < -0.005
