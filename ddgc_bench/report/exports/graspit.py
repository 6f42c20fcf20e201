"""Scenes as GraspIt! world files (``ddgc-bench export --format graspit-world``).

The output folder mirrors a GraspIt! installation's tree, so it can be copied into
``$GRASPIT`` (world files name their bodies relative to it, as GraspIt! reads them)::

    OUT/worlds/scene-000001.xml                 the scene: every object, the table
    OUT/worlds/scene-000001-t0-rank0.xml        with a run: the BH8-280 at a chosen grasp
    OUT/models/objects/<object>.xml, .off       one body file and mesh per object
    OUT/models/obstacles/table-<W>x<D>x<T>mm.xml, .off
    OUT/worlds.json                             what each world file holds

GraspIt! conventions, converted at this edge (docs/reference/barrett-bh8-280.md, GraspIt!'s
``data_files_worlds`` documentation and its ``src/dof.cpp``):

* **millimetres**: mesh vertices, translations and centres of gravity are mm (ours: m); masses
  are grams (mass = mesh volume × 500 kg/m³, the simulated execution's density);
* **quaternion order** ``(w x y z)``: a pose is ``<fullTransform>(qw qx qy qz)[x y z]</fullTransform>``,
  the body's frame in the world (ours: a 4×4 ``world_T_body``; PyBullet's order is ``(x, y, z, w)``);
* the robot file is GraspIt!'s ``models/robots/BarrettBH8_280/BarrettBH8_280.xml`` (the hand
  our model follows; the older ``models/robots/Barrett/Barrett.xml`` is another model, §11); the
  hand frame is GraspIt!'s palm frame, so ``world_T_hand`` is the robot's transform as it is;
* ``<dofValues>`` are GraspIt!'s DOF order d0..d3 = (spread, f1, f2, f3) (§2), each DOF written
  as GraspIt! saves it: the spread (a RigidDOF) as its value, each flexion (a BreakAwayDOF over
  its proximal and distal joint) as its value and one flag per joint, ``0`` = not broken away:
  ``spread f1 0 0 f2 0 0 f3 0 0`` (radians). The run stores the final DOFs of its top grasps,
  not their breakaway joint values, so every flag is 0.

The objects are graspable bodies (in a grasp world the target first), the table an obstacle:
a box of the scene's table size and thickness whose top face is the plane z = table height.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from ddgc_bench.errors import InputError
from ddgc_bench.io import atomic_write_text, check_writable
from ddgc_bench.report.exports.files import box_mesh, slug, write_off

log = logging.getLogger(__name__)

MM = 1000.0
ROBOT_FILE = "models/robots/BarrettBH8_280/BarrettBH8_280.xml"
#: kg/m³ of every object (as ddgc_bench.sim.execution.ExecutionConfig.density)
DENSITY = 500.0
MATERIAL = "plastic"


def full_transform(T: np.ndarray) -> str:
    """GraspIt!'s ``(qw qx qy qz)[x y z]`` of a pose ``T (4, 4)`` in metres (translation in mm)."""
    from ddgc_bench.geometry.se3 import matrix_to_quat_xyzw

    x, y, z, w = (float(v) for v in matrix_to_quat_xyzw(np.asarray(T, np.float64)[:3, :3])[0])
    t = [float(v) * MM for v in np.asarray(T, np.float64)[:3, 3]]
    return f"({w!r} {x!r} {y!r} {z!r})[{t[0]!r} {t[1]!r} {t[2]!r}]"


def parse_full_transform(text: str) -> np.ndarray:
    """The pose ``(4, 4)`` in metres of a ``(qw qx qy qz)[x y z]`` string (mm) — the inverse of
    :func:`full_transform`, for readers and tests."""
    from ddgc_bench.geometry.se3 import quat_xyzw_to_matrix

    q_text, _, t_text = text.strip().partition(")")
    w, x, y, z = (float(v) for v in q_text.strip("( ").split())
    T = np.eye(4)
    T[:3, :3] = quat_xyzw_to_matrix(np.array([x, y, z, w]))[0]
    T[:3, 3] = np.array([float(v) for v in t_text.strip("[] ").split()]) / MM
    return T


def dof_values(dofs) -> str:
    """GraspIt!'s ``<dofValues>`` of the BH8-280 for DOFs ``(spread, f1, f2, f3)`` (see the module
    notes): ``spread f1 0 0 f2 0 0 f3 0 0``."""
    s, f1, f2, f3 = (float(v) for v in dofs)
    return " ".join([repr(s), *(f"{f!r} 0 0" for f in (f1, f2, f3))])


def parse_dof_values(text: str) -> np.ndarray:
    """``(4,)`` DOFs (spread, f1, f2, f3) of a BH8-280 ``<dofValues>`` string (breakaway flags
    skipped; a flag 1 is followed by its breakaway value)."""
    tokens = [float(v) for v in text.split()]
    out, i = [tokens[0]], 1
    while i < len(tokens) and len(out) < 4:
        out.append(tokens[i])
        i += 1
        for _ in range(2):  # the proximal and distal joint of the finger
            flag = int(tokens[i])
            i += 2 if flag == 1 else 1
    return np.array(out)


def _xml(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0" ?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _body_xml(geometry_file: str, mass_g: float) -> str:
    root = ET.Element("root")
    ET.SubElement(root, "material").text = MATERIAL
    ET.SubElement(root, "mass").text = repr(float(mass_g))
    ET.SubElement(root, "cog").text = "0 0 0"  # the object frame is at the centre of mass
    ET.SubElement(root, "geometryFile", type="off").text = geometry_file
    return _xml(root)


def _placed(parent: ET.Element, tag: str, filename: str, T: np.ndarray) -> None:
    el = ET.SubElement(parent, tag)
    ET.SubElement(el, "filename").text = filename
    ET.SubElement(ET.SubElement(el, "transform"), "fullTransform").text = full_transform(T)


class _Writer:
    """Writes each object's and table's files once."""

    def __init__(self, out: Path, object_set) -> None:
        self.out, self.object_set = out, object_set
        self.bodies: dict[str, str] = {}

    def object_body(self, object_id: str) -> str:
        if object_id not in self.bodies:
            mesh = self.object_set.get(object_id).mesh()
            name = slug(object_id)
            folder = self.out / "models" / "objects"
            write_off(folder / f"{name}.off", mesh.vertices * MM, mesh.faces)
            mass_g = abs(float(mesh.volume)) * DENSITY * 1000.0
            atomic_write_text(folder / f"{name}.xml", _body_xml(f"{name}.off", mass_g))
            self.bodies[object_id] = f"models/objects/{name}.xml"
        return self.bodies[object_id]

    def table_body(self, size_x: float, size_y: float, thickness: float) -> str:
        dims = [round(v * MM, 3) for v in (size_x, size_y, thickness)]
        name = "table-" + "x".join(f"{d:g}" for d in dims) + "mm"
        if name not in self.bodies:
            folder = self.out / "models" / "obstacles"
            v, f = box_mesh(dims)
            write_off(folder / f"{name}.off", v, f)
            atomic_write_text(folder / f"{name}.xml", _body_xml(f"{name}.off", 0.0))
            self.bodies[name] = f"models/obstacles/{name}.xml"
        return self.bodies[name]


def _world(writer: _Writer, scene, order: list[int], grasp: dict | None) -> str:
    root = ET.Element("world")
    for k in order:
        _placed(root, "graspableBody", writer.object_body(scene.object_ids[k]), scene.world_T_object[k])
    table = np.eye(4)
    table[2, 3] = scene.table.height - scene.table.thickness / 2.0
    _placed(root, "obstacle", writer.table_body(*scene.table.size, scene.table.thickness), table)
    if grasp is not None:
        robot = ET.SubElement(root, "robot")
        ET.SubElement(robot, "filename").text = ROBOT_FILE
        ET.SubElement(robot, "dofValues").text = dof_values(grasp["dofs"])
        ET.SubElement(ET.SubElement(robot, "transform"), "fullTransform").text = \
            full_transform(np.asarray(grasp["world_T_hand"], np.float64))
    return _xml(root)


def export_graspit_worlds(out, data=None, run=None, scenes=None, grasps_per_target: int = 1) -> dict:
    """Write GraspIt! worlds (see the module notes) of dataset ``data`` (default: the dataset of
    run folder ``run``) into ``out``: one per scene (``scenes``: only these indices), and with
    ``run`` one per target and each of its best ``grasps_per_target`` stored top grasps. Returns
    the index written to ``worlds.json``: ``{"worlds": [{"file", "scene", "target", "rank",
    "object_id", "epsilon", "score"}], "objects": {id: body file}, ...}``."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.runner.dataset_ref import dataset_path, dataset_problem, locate_dataset, same_place
    from ddgc_bench.runner.run import load_records, load_run, record_placements

    if data is None and run is None:
        raise InputError("--format graspit-world: give --data (a dataset) or --run (a run folder)")
    records = []
    if run is not None:
        doc = load_run(run)
        recorded = doc.get("dataset") or {}
        made_on = locate_dataset(str(recorded.get("path") or doc["config"]["data"]), str(doc["config"]["data"]),
                                 recorded.get("identity"))
        if data is not None and not same_place(dataset_path(data), made_on):
            # the same dataset elsewhere (moved, copied, regenerated) will do; another will not
            problem = dataset_problem(recorded, data, lambda: record_placements(run, doc["shards"]))
            if problem:
                raise InputError(f"--run {run} was made on the dataset {made_on}, not {data} ({problem}); "
                                 "leave --data out or give that dataset")
        data = data if data is not None else made_on
        records = [r for r in load_records(run) if r["ok"]]
    out = Path(out)
    check_writable(out)
    index: dict = {"format": "graspit-world", "units": "mm, grams; quaternions (w x y z)",
                   "robot": ROBOT_FILE, "dataset": str(Path(data).resolve()),
                   "run": None if run is None else str(Path(run).resolve()), "worlds": []}
    with open_dataset(data) as ds:
        wanted = list(ds.indices) if scenes is None else list(scenes)
        missing = sorted(set(wanted) - set(ds.indices))
        if missing:
            raise InputError(f"--scenes: scene(s) {', '.join(map(str, missing))} are not in {data}")
        writer = _Writer(out, ds.objects())
        for i in wanted:
            scene = ds.scene(i, images=False, grasps=False)
            name = f"worlds/scene-{i:06d}.xml"
            atomic_write_text(out / name, _world(writer, scene, list(range(scene.level)), None))
            index["worlds"].append({"file": name, "scene": i, "target": None, "rank": None})
            for rec in (r for r in records if r["scene"] == i):
                k = rec["target"]
                order = [k] + [j for j in range(scene.level) if j != k]
                for rank, g in enumerate(rec.get("top_grasps", [])[:grasps_per_target]):
                    name = f"worlds/scene-{i:06d}-t{k}-rank{rank}.xml"
                    atomic_write_text(out / name, _world(writer, scene, order, g))
                    index["worlds"].append({"file": name, "scene": i, "target": k, "rank": rank,
                                            "object_id": rec["object_id"], "epsilon": g.get("epsilon"),
                                            "score": g.get("score"), "dofs": g["dofs"]})
    index["objects"] = {k: v for k, v in writer.bodies.items() if not k.startswith("table-")}
    atomic_write_text(out / "worlds.json", json.dumps(index, indent=1))
    return index
