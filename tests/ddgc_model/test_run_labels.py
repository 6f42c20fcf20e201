"""Training on a run's best-scored grasps (``ddgc-bench train --labels RUN``)."""

from __future__ import annotations

import numpy as np
import pytest

from ddgc_bench.data import GenConfig, generate_dataset
from ddgc_bench.errors import DataError, InputError
from ddgc_bench.methods.registry import model_config
from ddgc_bench.runner.run import RunConfig, load_records, run_benchmark
from ddgc_model.checkpoint import load_checkpoint
from ddgc_model.data import SceneGraspDataset
from ddgc_model.run_labels import labels_digest, run_labels
from ddgc_model.train import train_model
from tests.ddgc_model.conftest import SMALL


def _no_grasp_dataset(path, seed: int):
    cfg = GenConfig(object_set="household", levels=(1, 2), scenes_per_level=1, image_size=32,
                    scenes_per_shard=1, grasps=False, seed=seed)
    generate_dataset(path, cfg)
    return path


@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    """A dataset without grasps and an untrained-DDGC run on it that stores its top 5 grasps."""
    d = tmp_path_factory.mktemp("labels")
    data = _no_grasp_dataset(d / "ds", seed=0)
    run = d / "run"
    run_benchmark(run, RunConfig(method="ddgc", data=str(data), method_options={"untrained": True},
                                 n_grasps=12, n_timing=1, top_k=5, seed=0))
    return data, run


def test_labels_are_the_runs_usable_top_grasps(labelled):
    _, run = labelled
    labels = run_labels(run)
    records = {(r["scene"], r["target"]): r for r in load_records(run)}
    assert labels, "the untrained network found no usable grasp on the tiny scenes"
    for key, lab in labels.items():
        rec = records[key]
        usable = [g for g in rec["top_grasps"] if g["score"] > 0]
        assert len(lab) == len(usable) and lab.object_id == rec["object_id"]
        np.testing.assert_array_equal(lab.poses, [g["world_T_hand"] for g in usable])
        np.testing.assert_array_equal(lab.epsilon, [g["epsilon"] for g in usable])
        assert (lab.epsilon > 0).all()


def test_dataset_items_come_from_the_labels_in_the_network_frame(labelled):
    from ddgc_bench.data.reader import open_dataset
    from ddgc_model.frames import world_T_net

    data, run = labelled
    labels = run_labels(run)
    cfg = model_config("ddgc", "cpu-small", **SMALL, train_cone_deg=180.0)
    ds = SceneGraspDataset(data, cfg, labels=labels, labels_run=str(run))
    assert {(it.scene, it.target) for it in ds.items} == set(labels)
    with open_dataset(data) as d:
        for it in ds.items:
            sc = d.scene(it.scene)
            net_T_world = np.linalg.inv(world_T_net(sc.world_T_camera, cfg.yaw_aligned))
            want = net_T_world[None] @ labels[(it.scene, it.target)].poses
            np.testing.assert_allclose(it.R, want[:, :3, :3], atol=1e-12)
            np.testing.assert_allclose(it.T, want[:, :3, 3], atol=1e-12)


def test_labels_of_another_dataset_are_refused(labelled, tmp_path):
    _, run = labelled
    other = _no_grasp_dataset(tmp_path / "other", seed=7)
    cfg = model_config("ddgc", "cpu-small", **SMALL)
    with pytest.raises(DataError, match="another dataset|not in"):
        SceneGraspDataset(other, cfg, labels=run_labels(run), labels_run=str(run))
    with pytest.raises(DataError, match="not a readable|run.json|no "):
        run_labels(tmp_path)


def test_training_on_labels_records_them_and_refuses_a_resume_without_them(labelled, tmp_path):
    data, run = labelled
    cfg = model_config("ddgc", "cpu-small", **SMALL, train_cone_deg=180.0)
    out = tmp_path / "l.pt"
    res = train_model(cfg, data, out, epochs=1, seed=1, labels=run)
    assert res.epochs_done == 1
    info = load_checkpoint(out)["info"]
    assert info["labels_sha256"] == labels_digest(run) and info["labels"] == str(run.resolve())
    with pytest.raises(InputError, match="trained on"):
        train_model(cfg, data, out, epochs=2, seed=1)  # the dataset has no labels of its own
    assert train_model(cfg, data, out, epochs=2, seed=1, labels=run).epochs_before == 1
