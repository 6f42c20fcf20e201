"""The scene in 3D (``ddgc-bench show --out scene.glb | scene.html``): the GLB read back with
trimesh (node names, objects at their poses, hands at world_T_hand with their links at the
forward kinematics, ε in the extras), and the HTML page (the GLB inside, the viewer's script, the
legend; the viewer's own GLB reader run in node where node is installed)."""

from __future__ import annotations

import base64
import html.parser
import io
import json
import shutil
import subprocess

import numpy as np
import pytest
import trimesh

from ddgc_bench.geometry.se3 import make_pose, rot_x, rot_y, rot_z
from ddgc_bench.hand import BARRETT, world_link_poses
from ddgc_bench.scenes import preview, scene3d
from ddgc_bench.scenes.scene import Scene, Table

N_LINKS = len(BARRETT.links)


def _scene() -> tuple[Scene, list, dict]:
    """Four objects (boxes, a cylinder, a capsule) turned and placed on the table, and grasps
    for three of them: collision-free with ε, in collision, not evaluated (NaN), no force
    closure (-1)."""
    meshes = [trimesh.creation.box((0.06, 0.04, 0.02)), trimesh.creation.cylinder(0.03, 0.08),
              trimesh.creation.capsule(0.05, 0.02), trimesh.creation.box((0.02, 0.1, 0.03))]
    rng = np.random.default_rng(7)
    poses = np.stack([make_pose(rot_z(rng.uniform(-3, 3))[0] @ rot_x(rng.uniform(-1, 1))[0]
                                @ rot_y(rng.uniform(-1, 1))[0], [0.12 * k - 0.2, 0.05 * k, 0.06])
                      for k in range(4)])
    hand_T = [make_pose(rot_x(np.pi)[0], poses[k, :3, 3] + [0.0, 0.0, 0.15]) for k in range(4)]
    grasps = {0: {"world_T_hand": np.stack([hand_T[0], hand_T[0] @ make_pose(t=[0.01, 0, 0])]),
                  "dofs": np.array([[0.3, 1.0, 1.1, 1.2], [0.0, 0.5, 0.5, 0.5]]),
                  "epsilon": np.array([np.nan, 0.1234]), "collision_free": np.array([False, True])},
              1: {"world_T_hand": hand_T[1][None], "dofs": np.array([[0.0, 0.2, 0.3, 0.4]]),
                  "epsilon": np.array([-1.0]), "collision_free": np.array([True])},
              3: {"world_T_hand": hand_T[3][None], "dofs": np.array([[1.0, 2.0, 2.0, 2.0]]),
                  "epsilon": np.array([0.05]), "collision_free": np.array([False])}}
    scene = Scene(index=3, seed=11, level=4, object_set="test-set",
                  object_ids=["test:box", "test:cylinder", "test:<capsule>", "test:bar"],
                  object_real=np.array([False, True, False, False]), world_T_object=poses,
                  table=Table(height=0.01, size=(0.7, 0.9), thickness=0.04), intrinsics=np.eye(3),
                  world_T_camera=make_pose(t=[0.5, -0.4, 0.6]), rgb=np.zeros((8, 8, 3), np.uint8),
                  depth=np.ones((8, 8), np.float32), masks=np.full((8, 8), -2, np.int16))
    return scene, meshes, grasps


@pytest.fixture(scope="module")
def built():
    scene, meshes, grasps = _scene()
    glb, page = scene3d.scene_3d_files(scene, meshes, grasps, max_grasps=3, info={"dataset": "/data/x"})
    return scene, meshes, grasps, glb, page


def _load(glb: bytes) -> trimesh.Scene:
    return trimesh.load(io.BytesIO(glb), file_type="glb", force="scene")


def _extras(loaded: trimesh.Scene, node: str) -> dict:
    graph = loaded.graph.transforms
    return graph.edge_data[(graph.parents[node], node)].get("metadata", {})


def _pose(loaded: trimesh.Scene, node: str) -> np.ndarray:
    """``node``'s pose in the dataset's world frame (below the root that turns z up to y up)."""
    return loaded.graph.get(frame_to=node, frame_from=scene3d.ROOT)[0]


def test_glb_nodes_are_named_and_hold_the_scene(built):
    scene, _, _, glb, _ = built
    assert glb[:4] == b"glTF" and int.from_bytes(glb[4:8], "little") == 2
    loaded = _load(glb)
    links = [f"grasp-{i}/{link.name}" for i in range(3) for link in BARRETT.links]
    assert set(loaded.graph.nodes) - {loaded.graph.base_frame} == {
        scene3d.ROOT, "table", *(f"object-{k}" for k in range(4)), "grasp-0", "grasp-1", "grasp-2", *links}
    kinds = [_extras(loaded, n).get("kind") for n in loaded.graph.nodes if n != loaded.graph.base_frame]
    assert kinds.count("object") == 4 and kinds.count("grasp") == 3 and kinds.count("table") == 1
    assert loaded.metadata["scene"] == 3 and loaded.metadata["dataset"] == "/data/x"
    np.testing.assert_allclose(loaded.graph.get(scene3d.ROOT)[0], scene3d.Y_UP, atol=1e-12)
    # up in the dataset (z) is up in glTF (y)
    np.testing.assert_allclose(scene3d.Y_UP[:3, :3] @ [0, 0, 1], [0, 1, 0])
    assert _extras(loaded, scene3d.ROOT)["camera_position"] == list(scene.world_T_camera[:3, 3])


def test_objects_and_table_are_at_their_scene_poses(built):
    scene, meshes, _, glb, _ = built
    loaded = _load(glb)
    for k, mesh in enumerate(meshes):
        T, geom = loaded.graph.get(f"object-{k}", frame_from=scene3d.ROOT)
        np.testing.assert_allclose(T, scene.world_T_object[k], atol=1e-12)
        assert geom == scene.object_ids[k]
        placed = loaded.geometry[geom].copy().apply_transform(T)
        want = mesh.copy().apply_transform(scene.world_T_object[k])
        np.testing.assert_allclose(placed.bounds, want.bounds, atol=1e-6)
        assert len(placed.faces) == len(mesh.faces)
        extras = _extras(loaded, f"object-{k}")
        assert extras["object_id"] == scene.object_ids[k] and extras["real"] == bool(scene.object_real[k])
        assert extras["colour"] == "#" + bytes(preview.MASK_COLOURS[k].tolist()).hex()
        colour = loaded.geometry[geom].visual.material.baseColorFactor[:3] / 255.0
        np.testing.assert_allclose(colour, scene3d._linear(preview.MASK_COLOURS[k])[:3], atol=1 / 255)
    T, geom = loaded.graph.get("table", frame_from=scene3d.ROOT)
    top = loaded.geometry[geom].copy().apply_transform(T).bounds
    np.testing.assert_allclose(top, [[-0.35, -0.45, 0.01 - 0.04], [0.35, 0.45, 0.01]], atol=1e-6)


def test_hands_are_at_world_T_hand_with_their_links_posed(built):
    _, _, grasps, glb, _ = built
    loaded = _load(glb)
    picked = preview.pick_grasps(grasps, 3)
    assert list(picked.object_index) == [0, 1, 3]  # one per object, collision-free first
    world_links = world_link_poses(picked.world_T_hand, picked.dofs, validate=False)
    for i in range(3):
        np.testing.assert_allclose(_pose(loaded, f"grasp-{i}"), picked.world_T_hand[i], atol=1e-12)
        for li, link in enumerate(BARRETT.links):
            np.testing.assert_allclose(_pose(loaded, f"grasp-{i}/{link.name}"), world_links[i, li], atol=1e-9)
        extras = _extras(loaded, f"grasp-{i}")
        assert extras["object_index"] == picked.object_index[i]
        np.testing.assert_allclose(extras["dofs"], picked.dofs[i])
    e = [_extras(loaded, f"grasp-{i}") for i in range(3)]
    assert e[0]["epsilon"] == pytest.approx(0.1234) and e[0]["collision_free"] is True
    assert e[1]["epsilon"] == -1.0 and e[1]["collision_free"] is True
    assert e[2]["epsilon"] == pytest.approx(0.05) and e[2]["collision_free"] is False
    assert all(x["score"] is None for x in e)
    assert e[0]["label"] == "grasp 0 on 0: test:box: ε 0.1234, collision-free"
    assert "ε −1 (no force closure)" in e[1]["label"] and e[2]["label"].endswith("in collision")
    # hand meshes are shared per link shape and collision label, not copied per grasp
    hand_meshes = [g for g in loaded.geometry if g.startswith("hand-")]
    assert len(hand_meshes) == 2 * len({link.mesh for link in BARRETT.links})
    for g in hand_meshes:  # see-through as in the PNG, in the colour of the label
        material = loaded.geometry[g].visual.material
        assert material.alphaMode == "BLEND"
        assert material.baseColorFactor[3] == round(255 * preview.GRASP_ALPHA)
        want = preview.GRASP_FREE if g.endswith("-collision-free") else preview.GRASP_COLLIDING
        np.testing.assert_allclose(material.baseColorFactor[:3] / 255.0, scene3d._linear(want)[:3], atol=1 / 255)


def test_not_evaluated_epsilon_and_no_grasps():
    scene, meshes, grasps = _scene()
    loaded = _load(scene3d.glb_bytes(scene3d.build_scene_3d(scene, meshes, {0: grasps[0]}, max_grasps=2)))
    assert _extras(loaded, "grasp-1")["epsilon"] is None  # NaN: not evaluated in the scene
    assert "ε not evaluated" in _extras(loaded, "grasp-1")["label"]
    bare = scene3d.build_scene_3d(scene, meshes, None)
    assert [e["kind"] for e in scene3d.legend_entries(bare)] == ["object"] * 4 + ["table"]
    assert not any(str(n).startswith("grasp") for n in _load(scene3d.glb_bytes(bare)).graph.nodes)


class _Page(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.scripts: dict[str, str] = {}
        self.legend: list[tuple[dict, str]] = []
        self.links: list[str] = []
        self._script: str | None = None
        self._item: dict | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.links += [v for k, v in attrs if k in ("src", "href") and v]
        if tag == "script":
            self._script = a.get("id", "")
            self.scripts[self._script] = ""
        elif tag == "li":
            self._item = a
            self.legend.append((a, ""))

    def handle_endtag(self, tag):
        if tag == "script":
            self._script = None
        elif tag == "li":
            self._item = None

    def handle_data(self, data):
        if self._script is not None:
            self.scripts[self._script] += data
        elif self._item is not None:
            attrs, text = self.legend[-1]
            self.legend[-1] = (attrs, text + data)


def _parse(page: str) -> _Page:
    parsed = _Page()
    parsed.feed(page)
    return parsed


def test_html_holds_the_glb_the_viewer_and_the_legend(built):
    _, _, _, glb, page = built
    parsed = _parse(page)
    assert set(parsed.scripts) == {"scene-glb", "viewer"}
    assert base64.b64decode(parsed.scripts["scene-glb"]) == glb
    viewer = parsed.scripts["viewer"]
    assert "getContext('webgl'" in viewer and "parseGlb" in viewer and "wheel" in viewer
    assert parsed.links == [] and "http" not in viewer  # nothing fetched: works offline
    assert "@@" not in page
    nodes = [a["data-node"] for a, _ in parsed.legend]
    assert nodes == ["object-0", "object-1", "object-2", "object-3", "table", "grasp-0", "grasp-1", "grasp-2"]
    texts = [t for _, t in parsed.legend]
    assert texts[2] == "2: test:<capsule>"  # escaped in the page, the same text once parsed
    assert "&lt;capsule&gt;" in page and "<capsule>" not in page
    assert texts[5] == "grasp 0 on 0: test:box: ε 0.1234, collision-free"
    assert "level 4, seed 11" in page and "3 grasps shown" in page


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
def test_viewer_reads_the_glb_as_trimesh_does(built, tmp_path):
    """The viewer's own GLB reader, run in node: every node's triangles where trimesh puts them."""
    scene, _, _, glb, page = built
    parsed = _parse(page)
    (tmp_path / "viewer.js").write_text(parsed.scripts["viewer"])
    (tmp_path / "scene.b64").write_text(parsed.scripts["scene-glb"])
    script = ("const v = require('./viewer.js'), fs = require('fs');"
              "const doc = v.parseGlb(v.decodeBase64(fs.readFileSync('scene.b64', 'utf8'))), items = v.meshItems(doc);"
              "const out = {};"
              "for (const it of items) { const g = out[it.node] = out[it.node] || "
              "{group: it.group, triangles: 0, lo: [1e9, 1e9, 1e9], hi: [-1e9, -1e9, -1e9], colour: it.colour};"
              " g.triangles += it.positions.length / 9;"
              " it.positions.forEach((x, i) => { g.lo[i % 3] = Math.min(g.lo[i % 3], x);"
              " g.hi[i % 3] = Math.max(g.hi[i % 3], x); }); }"
              "console.log(JSON.stringify({nodes: out, eye: doc.eye}));")
    r = subprocess.run(["node", "-e", script], cwd=tmp_path, capture_output=True, text=True, timeout=60,
                       check=True)
    doc = json.loads(r.stdout)
    got = doc["nodes"]
    loaded = _load(glb)
    want = {}
    for node in loaded.graph.nodes_geometry:
        T, geom = loaded.graph.get(node)  # from the file's root: y up, as the viewer draws it
        want[node] = loaded.geometry[geom].copy().apply_transform(T)
    assert set(got) == set(want)
    for node, mesh in want.items():
        assert got[node]["triangles"] == len(mesh.faces)
        np.testing.assert_allclose([got[node]["lo"], got[node]["hi"]], mesh.bounds, atol=1e-5)
        assert got[node]["group"] == node.split("/")[0]  # a hand's links toggle with their grasp
    # the view starts at the dataset camera, in the file's y-up frame
    np.testing.assert_allclose(doc["eye"], (scene3d.Y_UP @ scene.world_T_camera[:, 3])[:3], atol=1e-12)
    assert got["object-1"]["colour"][:3] == pytest.approx(scene3d._linear(preview.MASK_COLOURS[1])[:3], abs=1 / 255)
