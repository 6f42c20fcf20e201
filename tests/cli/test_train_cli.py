"""``ddgc-bench train`` and the learned methods' CLI errors: one line naming the input and the fix."""

from __future__ import annotations

from tests.cli._util import run


def test_train_help_shows_defaults(capsys):
    code, out, _ = run(["train", "--help"], capsys)
    assert code == 0
    for text in ("--preset", "cpu-small", "--max-minutes", "--device", "[default:", "ddgc]", "--val-data",
                 "--val-every"):
        assert text in out


def test_train_unknown_method_and_preset_suggest_names(capsys, tmp_path):
    code, _, err = run(["train", "--method", "ddcg", "--data", str(tmp_path)], capsys)
    assert code == 2 and "did you mean 'ddgc'" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(["train", "--method", "ddgc", "--preset", "cpu-smal", "--data", str(tmp_path)], capsys)
    assert code == 2 and "did you mean 'cpu-small'" in err


def test_train_missing_data_names_the_gen_command(capsys, tmp_path):
    code, _, err = run(["train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "c.pt")], capsys)
    assert code == 2 and "ddgc-bench gen" in err and len(err.strip().splitlines()) == 1


def test_train_labels_that_are_no_run_folder_is_one_line(capsys, tmp_path):
    from ddgc_bench.data import GenConfig, generate_dataset

    generate_dataset(tmp_path / "ds", GenConfig(object_set="household", levels=(1,), scenes_per_level=1,
                                                image_size=32, scenes_per_shard=1, grasps=False))
    code, _, err = run(["train", "--data", str(tmp_path / "ds"), "--labels", str(tmp_path),
                        "--out", str(tmp_path / "c.pt")], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert f"--labels {tmp_path}: no run.json there" in err and "ddgc-bench run" in err
    assert not (tmp_path / "c.pt").exists()


def test_train_a_method_that_does_not_train_is_one_line(capsys, tmp_path):
    from ddgc_bench.data import GenConfig, generate_dataset

    generate_dataset(tmp_path / "ds", GenConfig(object_set="household", levels=(1,), scenes_per_level=1,
                                                image_size=32, scenes_per_shard=1, grasps=False))
    code, _, err = run(["train", "--method", "random", "--data", str(tmp_path / "ds"), "--out",
                        str(tmp_path / "c.pt")], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "method 'random' is not trainable" in err and "train_config" in err
    assert not (tmp_path / "c.pt").exists()


def test_run_with_a_broken_checkpoint_stops_before_any_work_with_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_text("not a checkpoint")
    from ddgc_bench.data import GenConfig, generate_dataset

    generate_dataset(tmp_path / "ds", GenConfig(object_set="household", levels=(1,), scenes_per_level=1,
                                                image_size=32, scenes_per_shard=1, grasps=False))
    code, out, err = run(["run", "--method", "ddgc", "--data", str(tmp_path / "ds"), "--checkpoint", str(bad),
                          "--grasps", "4", "--out", str(tmp_path / "r")], capsys)
    # a configuration error (#14.7): non-zero exit, one line naming the file and the fix, nothing cached
    assert code != 0 and len(err.strip().splitlines()) == 1
    assert "not a readable ddgc-bench checkpoint" in err and "ddgc-bench train" in err and str(bad) in err
    assert not (tmp_path / "r" / "run.json").exists()


def test_train_with_val_data_writes_a_validation_row_per_epoch(capsys, tmp_path):
    import csv
    import math

    from ddgc_bench.data import GenConfig, generate_dataset

    grasps = {"n_directions": 16, "n_rolls": 2, "standoffs": [0.02], "spreads": [0.0, math.pi / 2]}
    generate_dataset(tmp_path / "ds", GenConfig(object_set="household", levels=(1,), scenes_per_level=1,
                                                image_size=32, scenes_per_shard=1, grasps=True,
                                                grasp_params=grasps))
    code, _, err = run(["train", "--data", str(tmp_path / "ds"), "--out", str(tmp_path / "c.pt"),
                        "--val-data", str(tmp_path / "nope")], capsys)
    assert code == 2 and "--val-data" in err and "ddgc-bench gen" in err and len(err.strip().splitlines()) == 1
    code, out, err = run(["train", "--data", str(tmp_path / "ds"), "--out", str(tmp_path / "c.pt"),
                          "--epochs", "2", "--threads", "1", "--val-data", str(tmp_path / "ds"),
                          "--val-every", "1", "--val-targets", "1", "--val-grasps", "3"], capsys)
    assert code == 0, err
    rows = list(csv.DictReader((tmp_path / "c.val.csv").open()))
    assert [r["epoch"] for r in rows] == ["1", "2"]
    for r in rows:
        for k in ("val_top10_epsilon", "val_collision_free", "val_below_table"):
            assert math.isfinite(float(r[k]))
    assert (tmp_path / "c.val.png").exists()
