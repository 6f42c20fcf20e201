"""``ddgc-bench export``: GraspIt! worlds, ACRONYM-style HDF5 and flat tables, each read back and
compared with the dataset and the run they came from (tiny dataset with grasps, a real run)."""

from __future__ import annotations

import importlib.util
import json
from xml.etree import ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("ddgc_bench.grasps.canonical")

from ddgc_bench.data import GenConfig, generate_dataset, open_dataset  # noqa: E402
from ddgc_bench.data.manifest import worker_object_set  # noqa: E402
from ddgc_bench.runner.run import RunConfig, load_records, run_benchmark  # noqa: E402

TINY = {"n_directions": 6, "n_rolls": 2, "standoffs": [0.02], "spreads": [0.0]}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("exports")
    (d / "two.toml").write_text('name = "two"\n'
                                'objects = ["pyb-household:cube", "pyb-household:toy_cylinder"]\n')
    generate_dataset(d / "ds", GenConfig(object_set=str(d / "two.toml"), levels=(1, 2), scenes_per_level=1,
                                         image_size=32, scenes_per_shard=1, grasps=True, grasp_params=TINY))
    return d / "ds"


@pytest.fixture(scope="module")
def run_dir(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("exports") / "run"
    run_benchmark(out, RunConfig(method="random", data=str(dataset), n_grasps=6, n_timing=2, top_k=3))
    return out


def _mesh(path):
    import trimesh

    return trimesh.load(path, process=False, force="mesh")


def test_graspit_worlds_read_back_in_metres(dataset, run_dir, tmp_path):
    from ddgc_bench.report.exports.graspit import ROBOT_FILE, export_graspit_worlds, parse_dof_values, parse_full_transform

    out = tmp_path / "graspit"
    index = export_graspit_worlds(out, run=run_dir, grasps_per_target=2)
    records = {(r["scene"], r["target"]): r for r in load_records(run_dir)}
    assert json.loads((out / "worlds.json").read_text())["worlds"] == json.loads(json.dumps(index["worlds"]))
    assert sum(w["target"] is None for w in index["worlds"]) == 2  # one plain world per scene
    assert sum(w["target"] is not None for w in index["worlds"]) == 3 * 2
    with open_dataset(dataset) as ds:
        objset = worker_object_set(ds.config.object_set)
        for w in index["worlds"]:
            scene = ds.scene(w["scene"], images=False, grasps=False)
            root = ET.parse(out / w["file"]).getroot()
            assert root.tag == "world"
            bodies = root.findall("graspableBody")
            order = list(range(scene.level))
            if w["target"] is not None:
                order = [w["target"]] + [j for j in order if j != w["target"]]  # the target first
            assert len(bodies) == scene.level
            for k, body in zip(order, bodies):
                np.testing.assert_allclose(parse_full_transform(body.find("transform/fullTransform").text),
                                           scene.world_T_object[k], atol=1e-9)
                body_xml = ET.parse(out / body.find("filename").text).getroot()
                assert body_xml.tag == "root" and body_xml.find("material").text == "plastic"
                assert float(body_xml.find("mass").text) > 0  # grams
                geometry = body_xml.find("geometryFile")
                assert geometry.get("type") == "off"
                loaded = _mesh((out / body.find("filename").text).parent / geometry.text)
                mesh = objset.get(scene.object_ids[k]).mesh()
                np.testing.assert_allclose(loaded.vertices / 1000.0, mesh.vertices, atol=1e-12)  # mm -> m
                np.testing.assert_array_equal(loaded.faces, mesh.faces)
            (table,) = root.findall("obstacle")
            T_table = parse_full_transform(table.find("transform/fullTransform").text)
            box = _mesh(out / "models" / "obstacles" / ET.parse(out / table.find("filename").text).getroot()
                        .find("geometryFile").text)
            top = (box.vertices / 1000.0 + T_table[:3, 3])[:, 2].max()
            assert top == pytest.approx(scene.table.height, abs=1e-12)
            np.testing.assert_allclose(np.ptp(box.vertices, axis=0) / 1000.0,
                                       [*scene.table.size, scene.table.thickness], atol=1e-12)
            robots = root.findall("robot")
            if w["target"] is None:
                assert robots == []
                continue
            (robot,) = robots
            assert robot.find("filename").text == ROBOT_FILE
            grasp = records[(w["scene"], w["target"])]["top_grasps"][w["rank"]]
            # the run stores its top poses rounded to 1e-7, so their rotation is rigid to ~1e-7 only
            np.testing.assert_allclose(parse_full_transform(robot.find("transform/fullTransform").text),
                                       grasp["world_T_hand"], atol=1e-6)
            assert len(robot.find("dofValues").text.split()) == 10  # spread, then (value, 0, 0) per finger
            np.testing.assert_array_equal(parse_dof_values(robot.find("dofValues").text), grasp["dofs"])


def test_graspit_units_and_quaternion_order():
    from ddgc_bench.report.exports.graspit import dof_values, full_transform, parse_dof_values

    T = np.eye(4)
    T[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # 90° about z
    T[:3, 3] = [0.1, -0.02, 0.5]
    q, _, t = full_transform(T).partition(")")
    w, x, y, z = map(float, q.strip("(").split())
    assert (w, x, y, z) == pytest.approx((np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)))  # (w x y z)
    assert list(map(float, t.strip("[]").split())) == pytest.approx([100.0, -20.0, 500.0])  # mm
    assert dof_values([0.5, 1.0, 1.1, 1.2]) == "0.5 1.0 0 0 1.1 0 0 1.2 0 0"
    assert list(parse_dof_values("0.5 1.0 0 0 1.1 1 0.9 0 1.2 0 0")) == [0.5, 1.0, 1.1, 1.2]


@pytest.mark.parametrize("source", ["canonical", "in-scene"])
def test_acronym_files_hold_the_datasets_grasps(dataset, tmp_path, source):
    import h5py

    from ddgc_bench.report.exports.acronym import SCHEMA, export_acronym

    out = tmp_path / "acronym"
    files = export_acronym(out, dataset, source)
    assert len(files) == (2 if source == "canonical" else 3)  # 2 objects; 1 + 2 placements
    assert not list(out.rglob("*.tmp"))
    seen = set()
    with open_dataset(dataset) as ds:
        objset = worker_object_set(ds.config.object_set)
        for scene in ds.iter_scenes(images=False):
            for k, g in scene.grasps.items():
                oid = scene.object_ids[k]
                if source == "canonical" and oid in seen:
                    continue
                seen.add(oid)
                name = oid.replace(":", "_")
                path = out / (f"{name}.h5" if source == "canonical" else f"scene-{scene.index:06d}-obj{k}-{name}.h5")
                with h5py.File(path, "r") as f:
                    assert f.attrs["schema"] == SCHEMA and f.attrs["source"] == source
                    np.testing.assert_array_equal(f["grasps/transforms"][()], g.extra["object_T_hand"])
                    assert f["grasps/transforms"].shape == (len(g), 4, 4)
                    assert [s.decode() for s in f["grasps/dof_names"][()]] == ["spread", "f1", "f2", "f3"]
                    np.testing.assert_array_equal(f["grasps/qualities/object/epsilon"][()], g.extra["object_epsilon"])
                    if source == "canonical":
                        np.testing.assert_array_equal(f["grasps/dofs"][()], g.extra["object_dofs"])
                        assert "object_in_scene" not in f["grasps/qualities"]
                    else:
                        np.testing.assert_array_equal(f["grasps/dofs"][()], g.dofs)
                        np.testing.assert_array_equal(f["grasps/qualities/object_in_scene/epsilon"][()], g.epsilon)
                        np.testing.assert_array_equal(f["grasps/qualities/object_in_scene/collision_free"][()],
                                                      g.collision_free)
                        np.testing.assert_array_equal(f["scene/world_T_object"][()], scene.world_T_object[k])
                    mesh_file = f["object/file"][()].decode()  # as ACRONYM's own loader reads it
                    assert f["object/scale"][()] == 1.0 and f["object/mesh/file"][()].decode() == mesh_file
                    assert f["object/id"][()].decode() == oid and f["gripper/type"][()].decode() == "BarrettBH8_280"
                mesh, loaded = objset.get(oid).mesh(), _mesh(out / mesh_file)
                np.testing.assert_allclose(loaded.vertices, mesh.vertices, atol=1e-15)
                np.testing.assert_array_equal(loaded.faces, mesh.faces)


def test_flat_tables_of_a_run_and_of_the_labels(dataset, run_dir, tmp_path, capsys):
    import csv

    from tests.cli._util import run

    code, stdout, err = run(["export", "--format", "csv", "--run", str(run_dir), "--data", str(dataset),
                             "--out", str(tmp_path / "t")], capsys)
    assert code == 0, err
    with open(tmp_path / "t" / "grasps.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    records = load_records(run_dir)
    assert len(rows) == sum(r["n_grasps"] for r in records) == 18
    by_target = {(r["scene"], r["target"]): r for r in records}
    for row in rows:
        rec = by_target[(int(row["scene"]), int(row["target"]))]
        g = int(row["grasp"])
        assert float(row["epsilon"]) == rec["epsilon"][g]
        assert (row["collision_free"] == "True") == rec["collision_free"][g]
        assert int(row["rank"]) == rec["rank"].index(g)
        assert row["method"] == "random" and row["object_id"] == rec["object_id"]
        if row["has_pose"] == "True":
            top = rec["top_grasps"][int(row["rank"])]
            assert [float(row[f"T{i}{j}"]) for i in range(4) for j in range(4)] == np.ravel(top["world_T_hand"]).tolist()
            assert [float(row[c]) for c in ("spread", "f1", "f2", "f3")] == top["dofs"]
            assert float(row["score"]) == top["score"]
        else:
            assert row["T00"] == "" and float(row["spread"]) == rec["spread"][g]
    assert sum(row["has_pose"] == "True" for row in rows) == 3 * 3  # the top 3 of each target
    with open(tmp_path / "t" / "labels.csv", newline="") as fh:
        labels = list(csv.DictReader(fh))
    with open_dataset(dataset) as ds:
        assert len(labels) == ds.summary()["grasps"]["total"] == 36
        scene = ds.scene(1, images=False)
    first = next(r for r in labels if r["scene"] == "1" and r["object"] == "1" and r["grasp"] == "2")
    g = scene.grasps[1]
    assert [float(first[f"T{i}{j}"]) for i in range(4) for j in range(4)] == g.poses[2].ravel().tolist()
    assert [float(first[c]) for c in ("spread", "f1", "f2", "f3")] == g.dofs[2].tolist()
    assert (first["collision_free"] == "True") == bool(g.collision_free[2])


def test_parquet(run_dir, tmp_path, capsys):
    from tests.cli._util import run

    code, _, err = run(["export", "--format", "parquet", "--run", str(run_dir), "--out", str(tmp_path / "p")],
                       capsys)
    if importlib.util.find_spec("pyarrow") is None:
        assert code == 2 and err.strip().count("\n") == 0 and "pip install pyarrow" in err
        assert not (tmp_path / "p").exists()
        return
    import pyarrow.parquet as pq

    assert code == 0, err
    table = pq.read_table(tmp_path / "p" / "grasps.parquet").to_pydict()
    assert len(table["epsilon"]) == 18 and table["method"][0] == "random"


def test_graspit_worlds_of_a_run_on_its_dataset_moved_and_not_on_another(dataset, run_dir, tmp_path):
    import shutil

    from ddgc_bench.errors import InputError
    from ddgc_bench.report.exports.graspit import export_graspit_worlds

    shutil.copytree(dataset, tmp_path / "copy")  # the same dataset elsewhere will do
    index = export_graspit_worlds(tmp_path / "a", run=run_dir, data=tmp_path / "copy", grasps_per_target=1)
    assert index["dataset"] == str((tmp_path / "copy").resolve()) and len(index["worlds"]) == 2 + 3
    with open_dataset(dataset) as ds:
        cfg = ds.config
    generate_dataset(tmp_path / "other", GenConfig(**{**cfg.__dict__, "seed": cfg.seed + 1}))
    with pytest.raises(InputError, match=r"was made on the dataset .*, not .*other \(identity"):
        export_graspit_worlds(tmp_path / "b", run=run_dir, data=tmp_path / "other")
