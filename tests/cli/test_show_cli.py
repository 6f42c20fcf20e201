"""``ddgc-bench show --out scene.glb | scene.html``: the scene of a dataset in 3D, with the
dataset's meshes at the scene's poses and its labelled grasps as the PNG picks them; errors in
one line (on a small dataset of the stand-in generator, objects turned, grasps stored)."""

from __future__ import annotations

import base64
import io
import re

import numpy as np
import pytest
import trimesh

from ddgc_bench.data import GenConfig, generate_dataset, open_dataset
from ddgc_bench.geometry.se3 import make_pose, rot_x, rot_z
from ddgc_bench.objects import get_object_set
from ddgc_bench.scenes import preview, scene3d
from tests.cli._util import run
from tests.data._fake import fake_scene

OBJECTS = ["cube", "toy_cylinder", "jenga", "domino", "toy_prism"]


def turned_scene(object_set, level, seed, index=0, config=None):
    """The stand-in scene with its objects turned (so a pose that is not applied shows)."""
    scene = fake_scene(object_set, level, seed, index, config)
    rng = np.random.default_rng(seed)
    for k in range(level):
        R = rot_z(rng.uniform(-3, 3))[0] @ rot_x(rng.uniform(-1.5, 1.5))[0]
        scene.world_T_object[k] = make_pose(R, scene.world_T_object[k, :3, 3])
    return scene


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("show3d")
    (d / "five.toml").write_text('name = "five"\nobjects = [' + ", ".join(
        f'"pyb-household:{o}"' for o in OBJECTS) + "]\n")
    cfg = GenConfig(object_set=str(d / "five.toml"), levels=(4,), scenes_per_level=2, seed=3,
                    image_size=32, scenes_per_shard=2, grasps=False)
    generate_dataset(d / "ds", cfg, scene_fn=turned_scene)
    return d / "ds"


def _load(path) -> trimesh.Scene:
    return trimesh.load(io.BytesIO(path.read_bytes()), file_type="glb", force="scene")


def test_glb_and_html_hold_the_dataset_scene(dataset, tmp_path, capsys):
    glb, page, png = tmp_path / "s.glb", tmp_path / "s.html", tmp_path / "s.png"
    code, out, err = run(["show", str(dataset), "--scene", "1", "--out", str(glb), "--out", str(page),
                          "--out", str(png)], capsys)
    assert code == 0, err
    assert "scene 1 (level 4" in out and f"{glb}, {page}, {png}" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*.tmp"))  # written through a temporary file, renamed
    with open_dataset(dataset) as ds:
        scene = ds.scene(1)
        objset = get_object_set(ds.config.object_set)
    loaded = _load(glb)
    objects = [n for n in loaded.graph.nodes if str(n).startswith("object-")]
    assert sorted(objects) == [f"object-{k}" for k in range(4)]
    for k, oid in enumerate(scene.object_ids):
        T, geom = loaded.graph.get(f"object-{k}", frame_from=scene3d.ROOT)
        np.testing.assert_allclose(T, scene.world_T_object[k], atol=1e-12)
        placed = loaded.geometry[geom].copy().apply_transform(T)
        want = objset.get(oid).mesh().copy().apply_transform(scene.world_T_object[k])
        np.testing.assert_allclose(placed.bounds, want.bounds, atol=1e-6)
    picked = preview.pick_grasps(scene.grasps, 2)  # the PNG's pick: 2 by default
    assert len(picked) == 2
    for i in range(2):
        np.testing.assert_allclose(loaded.graph.get(f"grasp-{i}", frame_from=scene3d.ROOT)[0],
                                   picked.world_T_hand[i], atol=1e-12)
        extras = loaded.graph.transforms.edge_data[(scene3d.ROOT, f"grasp-{i}")]["metadata"]
        assert extras["epsilon"] == pytest.approx(picked.epsilon[i])
        assert extras["object_id"] == scene.object_ids[picked.object_index[i]]
    assert "grasp-2" not in loaded.graph.nodes
    text = page.read_text()
    embedded = re.search(r'<script type="application/octet-stream" id="scene-glb">([^<]*)</script>', text)
    assert base64.b64decode(embedded.group(1)) == glb.read_bytes()
    assert f"{dataset.name} scene 1" in text and 'data-node="grasp-1"' in text


def test_no_grasps_and_the_default_png(dataset, tmp_path, capsys, monkeypatch):
    code, _, err = run(["show", str(dataset), "--out", str(tmp_path / "bare.glb"), "--grasps", "0"], capsys)
    assert code == 0, err
    assert not any(str(n).startswith("grasp") for n in _load(tmp_path / "bare.glb").graph.nodes)
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(["show", str(dataset)], capsys)  # as before: scene.png here
    assert code == 0 and "→ scene.png" in out and (tmp_path / "scene.png").is_file()


def test_help_names_the_formats(capsys):
    code, out, _ = run(["show", "--help"], capsys)
    assert code == 0
    flat = " ".join(out.split())
    assert ".glb a binary glTF 2.0" in flat and ".html one page" in flat and "[default: scene.png]" in flat


@pytest.mark.parametrize("argv, needle", [
    (["--scene", "9", "--out", "{tmp}/s.glb"], "--scene 9: "),
    (["--out", "{tmp}/s.gltf"], "not .gltf; name the file .glb"),
    (["--out", "{blocker}/sub/s.glb"], "afile/sub is not writable"),
    (["--out", "{tmp}/ok.png", "--out", "{blocker}/s.html"], "afile is a file; choose another --out"),
])
def test_errors_are_one_line(dataset, tmp_path, capsys, argv, needle):
    blocker = tmp_path / "afile"
    blocker.write_text("")
    argv = [a.format(tmp=tmp_path, blocker=blocker) for a in argv]
    code, _, err = run(["show", str(dataset), *argv], capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err
    assert needle in lines[0]
    assert not (tmp_path / "ok.png").exists()  # every --out is checked before anything is written


def test_3d_flag_writes_glb_and_html_beside_the_png(dataset, tmp_path, capsys):
    code, out, err = run(["show", str(dataset), "--out", str(tmp_path / "v.png"), "--3d"], capsys)
    assert code == 0, err
    assert f"{tmp_path / 'v.png'}, {tmp_path / 'v.glb'}, {tmp_path / 'v.html'}" in out
    assert _load(tmp_path / "v.glb").graph.nodes and "scene-glb" in (tmp_path / "v.html").read_text()


def test_3d_comes_from_the_meshes_the_dataset_stores(tmp_path, capsys):
    (tmp_path / "two.toml").write_text('name = "two"\nobjects = ["pyb-household:cube", "pyb-household:jenga"]\n')
    generate_dataset(tmp_path / "ds", GenConfig(object_set=str(tmp_path / "two.toml"), levels=(2,),
                                                scenes_per_level=1, image_size=16, scenes_per_shard=1,
                                                grasps=False), scene_fn=fake_scene)
    (tmp_path / "two.toml").unlink()  # the set file is gone: the dataset's own meshes suffice
    code, _, err = run(["show", str(tmp_path / "ds"), "--out", str(tmp_path / "s.html")], capsys)
    assert code == 0, err
    assert (tmp_path / "s.html").is_file()
