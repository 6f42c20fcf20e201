"""A dataset's grasps as per-object grasp sets in the ACRONYM HDF5 layout
(``ddgc-bench export --format acronym``).

ACRONYM (Eppner, Mousavian, Fox, ICRA 2021) stores one HDF5 file per object with the grasps as
``grasps/transforms (N, 4, 4)`` in the object mesh's frame, qualities under
``grasps/qualities/<source>/<name>`` and the mesh as ``object/file`` (relative path) and
``object/scale``. We keep that layout and add what a multi-finger hand needs:

=====================================  =====================================================
``grasps/transforms``                  ``(N, 4, 4) float64`` ``object_T_hand``, metres (the
                                       BH8-280 palm frame in the object's frame)
``grasps/dofs``                        ``(N, 4) float64`` spread, f1, f2, f3 rad (canonical:
                                       closed on the object alone; in-scene: closed in the scene)
``grasps/dof_names``                   ``(4,) str`` the DOF names, in order
``grasps/qualities/object/epsilon``    ``(N,)`` ε of the grasp closed on the object alone
                                       (−1: no force closure)
``grasps/qualities/object/start_collision``  ``(N,) bool`` the open hand starts inside the object
``grasps/qualities/object_in_scene/epsilon``  in-scene only: ε as the harness scores it (NaN:
                                       not evaluated, see datasets/README.md)
``grasps/qualities/object_in_scene/collision_free``  in-scene only: the paper's success label
``object/file``, ``object/scale``      ACRONYM's keys: the mesh (OBJ, metres, relative to the
                                       file's folder) and 1.0
``object/mesh/file``, ``object/mesh/scale``  the same two values under ``object/mesh``
``object/id``                          the object id (e.g. ``egad-gen:val:A0``)
``scene/index``, ``scene/world_T_object``  in-scene only: the scene and the object's pose in it
``gripper/type``                       ``"BarrettBH8_280"``
=====================================  =====================================================

File attributes: ``schema`` (``ddgc-bench/acronym-grasps``), ``schema_version``, ``source``
(``canonical`` | ``in-scene``), ``dataset``, ``package_version``. ``canonical``: one file per
object of the dataset (``<object>.h5``; its canonical grasps, which every scene holding it stores,
read from the first); ``in-scene``: one file per object of each scene
(``scene-<i>-obj<k>-<object>.h5``). Meshes go to ``meshes/<object>.obj``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ddgc_bench.errors import DataError, InputError
from ddgc_bench.io import atomic_path, check_writable
from ddgc_bench.report.exports.files import slug, write_obj
from ddgc_bench.version import __version__

log = logging.getLogger(__name__)

SCHEMA = "ddgc-bench/acronym-grasps"
SCHEMA_VERSION = 1
SOURCES = ("canonical", "in-scene")


def _write(path: Path, grasps, object_id: str, mesh_file: str, source: str, dataset: str,
           scene=None, k: int | None = None) -> None:
    import h5py

    from ddgc_bench.hand.model import BARRETT

    extra = grasps.extra
    obj_T_hand = np.asarray(extra["object_T_hand"], np.float64)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(schema=SCHEMA, schema_version=SCHEMA_VERSION, source=source, dataset=dataset,
                       package_version=__version__)
        g = f.create_group("grasps")
        g["transforms"] = obj_T_hand
        g["dof_names"] = np.array(BARRETT.dof_names, dtype="S")
        q = g.create_group("qualities")
        q["object/epsilon"] = np.asarray(extra["object_epsilon"], np.float64)
        q["object/start_collision"] = np.asarray(extra.get("object_start_collision",
                                                           np.zeros(len(obj_T_hand), bool)), bool)
        if source == "canonical":
            g["dofs"] = np.asarray(extra["object_dofs"], np.float64)
        else:
            g["dofs"] = np.asarray(grasps.dofs, np.float64)
            q["object_in_scene/epsilon"] = np.asarray(grasps.epsilon, np.float64)
            q["object_in_scene/collision_free"] = np.asarray(grasps.collision_free, bool)
            f["scene/index"] = int(scene.index)
            f["scene/world_T_object"] = np.asarray(scene.world_T_object[k], np.float64)
        o = f.create_group("object")
        o["file"], o["scale"], o["id"] = mesh_file, 1.0, object_id
        o["mesh/file"], o["mesh/scale"] = mesh_file, 1.0
        f["gripper/type"] = BARRETT.name


def export_acronym(out, data, source: str = "canonical", scenes=None) -> list[Path]:
    """Write the grasps of dataset ``data`` into folder ``out`` in the layout of the module
    notes; ``source``: ``"canonical"`` or ``"in-scene"``; ``scenes``: only these scene indices.
    Returns the grasp files written. DataError when the dataset holds no grasps."""
    from ddgc_bench.data.reader import open_dataset

    if source not in SOURCES:
        raise InputError(f"--source {source!r}: one of {', '.join(SOURCES)}")
    out = Path(out)
    check_writable(out)
    written: list[Path] = []
    meshes: dict[str, str] = {}
    with open_dataset(data) as ds:
        if not ds.config.grasps:
            raise DataError(f"{data}: the dataset holds no grasps (made with --no-grasps); make one with "
                            "grasps to export them")
        wanted = list(ds.indices) if scenes is None else list(scenes)
        missing = sorted(set(wanted) - set(ds.indices))
        if missing:
            raise InputError(f"--scenes: scene(s) {', '.join(map(str, missing))} are not in {data}")
        objset = ds.objects()
        dataset = str(Path(data).resolve())
        for i in wanted:
            scene = ds.scene(i, images=False, grasps=True)
            for k, oid in enumerate(scene.object_ids):
                if source == "canonical" and oid in meshes:
                    continue
                if oid not in meshes:
                    mesh = objset.get(oid).mesh()
                    meshes[oid] = f"meshes/{slug(oid)}.obj"
                    write_obj(out / meshes[oid], mesh.vertices, mesh.faces)
                name = f"{slug(oid)}.h5" if source == "canonical" else f"scene-{i:06d}-obj{k}-{slug(oid)}.h5"
                _write(out / name, scene.grasps[k], oid, meshes[oid], source, dataset, scene, k)
                written.append(out / name)
    return written
