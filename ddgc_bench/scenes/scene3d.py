"""A scene in 3D: the table, every object at its pose and a few grasps as posed BH8-280 hands, as
binary glTF 2.0 (GLB) and as one offline HTML page with a small WebGL viewer of that GLB.

The GLB's nodes (every one named, the scene's facts in its ``extras``)::

    world-z-up                      the dataset's world frame (metres, z up) turned to glTF's y up
    ├── table                       a box whose top face is the plane z = table height
    ├── object-<k>                  object k of the scene at world_T_object[k] (mesh named by its id)
    └── grasp-<i>                   grasp i at world_T_hand; extras: ε, score, collision label, DOFs
        └── grasp-<i>/<link>        the hand's 9 links at palm_T_link of the forward kinematics

so a node's matrix relative to ``world-z-up`` is its pose in the dataset's world. Objects have the
colours of the PNG's masks (:data:`.preview.MASK_COLOURS`), the table the masks' table colour,
the hands the colour of their collision label, see-through, as the PNG draws them. Materials
hold the colours as glTF wants them (linear); ``extras["colour"]`` holds the sRGB hex the legend
shows. The root's extras hold the dataset camera's position (``camera_position``, world frame),
where the viewer starts.
"""

from __future__ import annotations

import base64
import html
import math
import re
from pathlib import Path

import numpy as np

from ddgc_bench.errors import InputError

from .preview import (
    GRASP_ALPHA,
    GRASP_COLLIDING,
    GRASP_FREE,
    GRASP_UNLABELLED,
    MASK_COLOURS,
    TABLE_COLOUR,
    PickedGrasps,
    pick_grasps,
)
from .scene import Scene

#: The root node: its matrix turns the dataset's z-up world into glTF's y-up frame.
ROOT = "world-z-up"
#: ``(4, 4)`` matrix of :data:`ROOT`: (x, y, z) -> (x, z, -y), a rotation of -90° about x.
Y_UP = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
TABLE = "table"
#: The hand's colour and name per collision label (1 free, 0 in collision, -1 not labelled).
HAND_LABELS = {1: (GRASP_FREE, "collision-free"), 0: (GRASP_COLLIDING, "in collision"),
               -1: (GRASP_UNLABELLED, "not labelled")}
VIEWER_TEMPLATE = Path(__file__).with_name("viewer") / "viewer.html"
_MARKERS = ("TITLE", "SUBTITLE", "LEGEND", "GLB_BASE64")


def object_node(k: int) -> str:
    return f"object-{k}"


def grasp_node(i: int) -> str:
    return f"grasp-{i}"


def _hex(rgb) -> str:
    return "#" + "".join(f"{int(v):02x}" for v in rgb)


def _linear(rgb, alpha: float = 1.0) -> list[float]:
    """sRGB ``(3,)`` in 0..255 -> glTF's linear RGBA in [0, 1]."""
    c = np.asarray(rgb, np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return [*map(float, lin), float(alpha)]


def _coloured(vertices, faces, rgb, name: str, alpha: float = 1.0):
    import trimesh
    from trimesh.visual.material import PBRMaterial

    material = PBRMaterial(name=name, baseColorFactor=_linear(rgb, alpha), metallicFactor=0.0,
                           roughnessFactor=0.8, alphaMode="BLEND" if alpha < 1.0 else None)
    return trimesh.Trimesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), process=False,
                           visual=trimesh.visual.TextureVisuals(material=material))


def _number(x) -> float | None:
    """A float for JSON, None for NaN (not known)."""
    x = float(x)
    return None if math.isnan(x) else x


def build_scene_3d(scene: Scene, meshes: list, grasps=None, max_grasps: int = 2,
                   info: dict | None = None):
    """The ``trimesh.Scene`` of ``scene`` (see the module docstring for its nodes): ``meshes`` are
    the scene's object meshes in their object frames (one per ``scene.object_ids``), ``grasps``
    anything :func:`~.preview.pick_grasps` takes (e.g. ``scene.grasps``), of which at most
    ``max_grasps`` are posed, as :func:`~.preview.scene_png` picks them; ``info`` goes into the
    scene's ``extras`` beside the scene's index, level, seed and object set."""
    import trimesh

    from ddgc_bench.hand import BARRETT, forward_kinematics
    from ddgc_bench.hand.meshgen import load_link_meshes
    from ddgc_bench.version import __version__

    if len(meshes) != len(scene.object_ids):
        raise InputError(f"meshes: {len(meshes)} given for the {len(scene.object_ids)} objects of scene "
                         f"{scene.index}")
    out = trimesh.Scene()
    out.metadata.update({"generator": f"ddgc-bench {__version__}", "scene": int(scene.index),
                         "level": int(scene.level), "seed": int(scene.seed),
                         "object_set": scene.object_set, "units": "m", **(info or {})})
    out.graph.update(frame_to=ROOT, frame_from=out.graph.base_frame, matrix=Y_UP,
                     metadata={"kind": "world", "up": "z", "note": "the dataset's world frame; this "
                               "node's matrix turns it to glTF's y up",
                               "camera_position": [float(v) for v in np.asarray(scene.world_T_camera)[:3, 3]]})

    t = scene.table
    box = trimesh.creation.box(extents=(t.size[0], t.size[1], t.thickness))
    table_T = np.eye(4)
    table_T[2, 3] = t.height - t.thickness / 2.0
    out.add_geometry(_coloured(box.vertices, box.faces, TABLE_COLOUR, "table"), node_name=TABLE,
                     geom_name="table", parent_node_name=ROOT, transform=table_T,
                     metadata={"kind": "table", "height": float(t.height), "size": [float(v) for v in t.size],
                               "thickness": float(t.thickness), "colour": _hex(TABLE_COLOUR),
                               "label": "table"})

    for k, (oid, mesh) in enumerate(zip(scene.object_ids, meshes)):
        rgb = MASK_COLOURS[k % len(MASK_COLOURS)]
        out.add_geometry(_coloured(mesh.vertices, mesh.faces, rgb, f"object-{k}"), node_name=object_node(k),
                         geom_name=oid, parent_node_name=ROOT,
                         transform=np.asarray(scene.world_T_object[k], np.float64),
                         metadata={"kind": "object", "index": k, "object_id": oid, "real": bool(scene.object_real[k]),
                                   "colour": _hex(rgb), "label": f"{k}: {oid}"})

    picked = pick_grasps(grasps, max_grasps) if grasps is not None and max_grasps > 0 else PickedGrasps.concatenate([])
    if len(picked):
        links = forward_kinematics(picked.dofs, validate=False)  # palm_T_link (n, L, 4, 4)
        hand = load_link_meshes()
        made: set[str] = set()
        for i in range(len(picked)):
            label = int(picked.collision_free[i])
            rgb, what = HAND_LABELS[label]
            k = int(picked.object_index[i])
            oid = scene.object_ids[k] if 0 <= k < len(scene.object_ids) else None
            extras = {"kind": "grasp", "index": i, "object_index": k if oid else None, "object_id": oid,
                      "epsilon": _number(picked.epsilon[i]), "score": _number(picked.score[i]),
                      "collision_free": None if label < 0 else bool(label), "dofs": picked.dofs[i].tolist(),
                      "colour": _hex(rgb)}
            extras["label"] = grasp_label(extras)
            out.graph.update(frame_to=grasp_node(i), frame_from=ROOT, matrix=picked.world_T_hand[i],
                             metadata=extras)
            for li, link in enumerate(BARRETT.links):
                node, slug = f"{grasp_node(i)}/{link.name}", what.replace(" ", "-")
                geom = f"hand-{link.mesh}-{slug}"  # one mesh per link shape and label, instanced
                if geom in made:
                    out.graph.update(frame_to=node, frame_from=grasp_node(i), matrix=links[i, li],
                                     geometry=geom)
                    continue
                m = hand[link.mesh]
                out.add_geometry(_coloured(m.vertices, m.faces, rgb, f"hand-{slug}", GRASP_ALPHA), node_name=node,
                                 geom_name=geom, parent_node_name=grasp_node(i), transform=links[i, li])
                made.add(geom)
    return out


def grasp_label(extras: dict) -> str:
    """The legend's line of a grasp node's extras: index, object, ε (and score), label."""
    where = f" on {extras['object_index']}: {extras['object_id']}" if extras.get("object_id") else ""
    eps = extras.get("epsilon")
    if eps is None:
        quality = "ε not evaluated"
    elif eps < 0:
        quality = "ε −1 (no force closure)"
    else:
        quality = f"ε {eps:.4f}"
    if extras.get("score") is not None:
        quality += f", score {extras['score']:.4g}"
    label = extras.get("collision_free")
    state = "not labelled" if label is None else ("collision-free" if label else "in collision")
    return f"grasp {extras['index']}{where}: {quality}, {state}"


def glb_bytes(scene_3d) -> bytes:
    """The GLB file of a :func:`build_scene_3d` scene."""
    return scene_3d.export(file_type="glb")


def legend_entries(scene_3d) -> list[dict]:
    """``[{"node", "kind", "label", "colour"}]`` of the table, the objects and the grasps of a
    :func:`build_scene_3d` scene (from its nodes' extras), in that order."""
    order = {"object": 0, "table": 1, "grasp": 2}
    entries = []
    for (_, node), data in scene_3d.graph.transforms.edge_data.items():
        extras = data.get("metadata") or {}
        if extras.get("kind") in order:
            entries.append({"node": node, "kind": extras["kind"], "label": extras["label"],
                            "colour": extras["colour"], "index": extras.get("index", 0)})
    entries.sort(key=lambda e: (order[e["kind"]], e["index"]))
    return [{k: e[k] for k in ("node", "kind", "label", "colour")} for e in entries]


def viewer_html(glb: bytes, legend: list[dict], title: str, subtitle: str = "") -> str:
    """One HTML page that works offline: ``glb`` embedded as base64 (``<script id="scene-glb">``),
    the viewer's JavaScript (``<script id="viewer">``: orbit, pan, zoom, Lambert shading, the
    materials' colours) and the ``legend`` (:func:`legend_entries`) as a list whose entries
    hide and show their nodes."""
    items = "\n".join(
        f'<li data-node="{html.escape(e["node"])}" data-kind="{html.escape(e["kind"])}">'
        f'<span class="sw" style="background:{html.escape(e["colour"])}"></span>'
        f'<span>{html.escape(e["label"])}</span></li>' for e in legend)
    values = {"TITLE": html.escape(title), "SUBTITLE": html.escape(subtitle), "LEGEND": items,
              "GLB_BASE64": base64.b64encode(glb).decode("ascii")}
    template = VIEWER_TEMPLATE.read_text(encoding="utf-8")
    return re.sub(r"@@(" + "|".join(_MARKERS) + r")@@", lambda m: values[m.group(1)], template)


def scene_3d_files(scene: Scene, meshes: list, grasps=None, max_grasps: int = 2,
                   info: dict | None = None, title: str | None = None) -> tuple[bytes, str]:
    """``(glb, html)`` of ``scene``: the GLB of :func:`build_scene_3d` and the page of
    :func:`viewer_html` holding it."""
    built = build_scene_3d(scene, meshes, grasps, max_grasps, info)
    glb = glb_bytes(built)
    n_grasps = sum(e["kind"] == "grasp" for e in legend_entries(built))
    title = title or f"scene {scene.index}"
    subtitle = (f"level {scene.level}, seed {scene.seed}, object set {scene.object_set}; "
                f"{n_grasps} grasp{'s' * (n_grasps != 1)} shown")
    return glb, viewer_html(glb, legend_entries(built), title, subtitle)
