"""The object meshes of a dataset as one of its artifacts: ``meshes/<sha256>.npz`` per mesh.

Every object a dataset's scenes hold has its sanitised mesh stored in the dataset folder, named
by the sha256 of the file (content-addressed: two ids with the same mesh share one file) and
listed in the manifest (``meshes: {object id: entry}``, :func:`mesh_artifact` gives the entry:
``file``, ``sha256``, ``bytes``, ``content_key``, ``vertices``, ``faces``, ``source``, ``real``,
``stands_in_for``, ``scale`` and ``provenance``, where the mesh came from). ``gen``'s workers
return the files with their shards (as bytes: a Dask worker shares no disk with ``gen``), and
``gen`` alone writes them, atomically, before the shard that uses them.

Readers take object geometry from there (:func:`dataset_objects`, used through
``Dataset.objects()``): ``run``, ``clear``, ``score``, ``report``, ``export`` and ``train`` on a
dataset copied to another machine regenerate, import or download no object. An object the store
lacks (a dataset made before datasets carried their meshes) comes from this machine's object set,
as before. The file (:mod:`ddgc_bench.data.npz`, deterministic) holds exactly the arrays of the
sanitised mesh, so geometry, content keys and every score are the same as from the library::

    __schema__, __schema_version__   "ddgc-bench/object-mesh", 1
    vertices                         (V, 3) float64, metres, centre of mass at the origin
    faces                            (F, 3) int32 (read back as int64), outward winding
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ddgc_bench.errors import DataError, DdgcBenchError
from ddgc_bench.io import sha256_bytes

from .npz import npz_bytes, npz_fields

log = logging.getLogger(__name__)

MESH_DIR = "meshes"
MESH_SCHEMA_NAME = "ddgc-bench/object-mesh"
MESH_FILE_VERSION = 1
MESH_SUFFIX = ".npz"
MESH_GLOB = f"{MESH_DIR}/*{MESH_SUFFIX}"
#: the name of the shared value that carries a dataset's mesh files to workers without its disk
MESHES_SHARED = "dataset-meshes"
RESTORE = "run the same `ddgc-bench gen` command again to restore it"

__all__ = ["MESH_DIR", "dataset_objects", "mesh_artifact", "mesh_bytes", "mesh_file",
           "mesh_from_bytes", "read_mesh_files"]


def mesh_file(sha256: str) -> str:
    """The dataset-relative path of the mesh file whose sha256 is ``sha256``."""
    return f"{MESH_DIR}/{sha256}{MESH_SUFFIX}"


def mesh_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """The file image of a mesh: ``vertices (V, 3)`` float64, ``faces (F, 3)`` (stored int32);
    deterministic (same arrays, same bytes)."""
    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces).reshape(-1, 3)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"faces index vertices outside 0..{len(v) - 1}")
    return npz_bytes(MESH_SCHEMA_NAME, MESH_FILE_VERSION,
                     {"vertices": v, "faces": np.ascontiguousarray(f, dtype=np.int32)})


def mesh_from_bytes(data: bytes, where: str, content_key: str | None = None):
    """The ``trimesh.Trimesh`` of a mesh file image (exactly the arrays written, not processed);
    DataError naming ``where`` for a foreign or damaged file, or one whose mesh has another
    content key than ``content_key``."""
    import trimesh

    from ddgc_bench.objects.cache import mesh_content_key

    fields = npz_fields(data, where, MESH_SCHEMA_NAME, MESH_FILE_VERSION, "object mesh file", RESTORE)
    try:
        v = np.asarray(fields["vertices"], dtype=np.float64).reshape(-1, 3)
        f = np.asarray(fields["faces"], dtype=np.int64).reshape(-1, 3)
    except (KeyError, ValueError) as exc:
        raise DataError(f"{where}: not an object mesh ({exc}); {RESTORE}") from None
    mesh = trimesh.Trimesh(v, f, process=False)
    if content_key is not None and mesh_content_key(mesh) != content_key:
        raise DataError(f"{where}: holds a mesh of content key {mesh_content_key(mesh)[:12]}, the "
                        f"manifest expects {content_key[:12]}; {RESTORE}")
    return mesh


def mesh_artifact(rec) -> tuple[dict, bytes]:
    """``(entry, file bytes)`` of object record ``rec``'s sanitised mesh for a dataset: the
    manifest entry without ``file``, ``sha256`` and ``bytes`` (the writer adds them)."""
    from ddgc_bench.objects.sources import mesh_origin

    mesh = rec.mesh()
    data = mesh_bytes(mesh.vertices, mesh.faces)
    origin = mesh_origin(rec, mesh)
    entry = {"content_key": rec.content_key, "vertices": int(len(mesh.vertices)),
             "faces": int(len(mesh.faces)), "source": rec.source, "real": bool(rec.real),
             "stands_in_for": rec.stands_in_for, "scale": origin.pop("scale"),
             "provenance": {**{k: v for k, v in rec.provenance.items() if k != "scale"}, **origin}}
    return json.loads(json.dumps(entry)), data


def check_stored_mesh(rec, content_key: str) -> None:
    """DataError when this process's mesh of ``rec`` is not the one the dataset stores (content
    key ``content_key``): its scenes would be made with another mesh than the one read back."""
    if rec.content_key != content_key:
        raise DataError(f"object {rec.id}: the dataset stores its mesh with content key "
                        f"{content_key[:12]}, this process makes {rec.content_key[:12]} (another mesh "
                        "or another ddgc-bench version); install the same ddgc-bench and the same "
                        "imported meshes, or pick another --out")


def mesh_job(job: tuple[str, str, str]) -> tuple[str, dict, bytes]:
    """Executor job ``(set name, set digest, object id)``: ``(object id, entry, file bytes)`` of
    that object's mesh (:func:`mesh_artifact`), made where the job runs."""
    from .manifest import worker_object_set

    name, digest, object_id = job
    return (object_id, *mesh_artifact(worker_object_set(name, digest).get(object_id)))


def read_mesh_files(directory: Path, entries: dict[str, dict]) -> dict[str, bytes]:
    """``{sha256: file bytes}`` of the stored meshes ``entries`` lists, each checked against its
    sha256 (to send to workers that do not share the dataset's disk)."""
    from ddgc_bench.jobs.ledger import read_unit

    out: dict[str, bytes] = {}
    for oid, e in sorted(entries.items()):
        if e["sha256"] not in out:
            out[e["sha256"]] = read_unit(Path(directory) / e["file"], e["sha256"],
                                         f"the mesh of {oid}: {RESTORE}")
    return out


# --------------------------------------------------------------------------- reading

def _stored_record(object_id: str, entry: dict, read: Callable[[], bytes], where: str):
    """An ``ObjectRecord`` whose mesh is the stored file (read lazily, checked on read)."""
    from ddgc_bench.objects import ObjectRecord
    from ddgc_bench.objects.sources import pybullet_data_texture

    prov = entry.get("provenance") or {}

    def load():
        mesh = mesh_from_bytes(read(), where, entry["content_key"])
        mesh.metadata.update({k: prov[k] for k in ("sanitize", "com_offset") if prov.get(k) is not None})
        if entry.get("scale") is not None:
            mesh.metadata["scale"] = entry["scale"]
        return mesh

    return ObjectRecord(id=object_id, source=str(entry.get("source", "")), real=bool(entry.get("real")),
                        provenance=prov, loader=load, stands_in_for=entry.get("stands_in_for"),
                        texture=pybullet_data_texture(prov.get("texture")))


def _from_folder(directory: Path, object_id: str, entry: dict) -> Callable[[], bytes]:
    from ddgc_bench.jobs.ledger import read_unit

    return lambda: read_unit(directory / entry["file"], entry["sha256"], f"the mesh of {object_id}: {RESTORE}")


def _from_data(data: dict[str, bytes], object_id: str, entry: dict) -> Callable[[], bytes]:
    def read() -> bytes:
        got = data.get(entry["sha256"])
        if got is None or sha256_bytes(got) != entry["sha256"]:
            raise DataError(f"the mesh of {object_id} (sent by the client): missing or corrupt; "
                            "rerun the command")
        return got

    return read


@functools.lru_cache(maxsize=1)
def _dataset_objects_class():
    from ddgc_bench.objects import ObjectSet

    @dataclasses.dataclass(frozen=True)
    class DatasetObjects(ObjectSet):
        """The objects of a dataset: its stored meshes, and for any id the store lacks the
        object of this machine's set ``fallback`` (the set the dataset was made from)."""

        fallback: str = ""

        def get(self, object_id: str):
            try:
                return super().get(object_id)
            except DdgcBenchError:
                if not self.fallback:
                    raise
            from .manifest import worker_object_set

            log.info("object %s is not stored in the dataset; taken from this machine's object set '%s'",
                     object_id, self.fallback)
            return worker_object_set(self.fallback).get(object_id)

    return DatasetObjects


_SETS: dict[tuple, Any] = {}  # per process: (set name, folder, entries digest) -> DatasetObjects


def dataset_objects(set_name: str, entries: dict[str, dict], directory: str | Path | None = None,
                    data: dict[str, bytes] | None = None):
    """The object set a dataset's scenes are read with (the one place readers resolve object
    geometry): records of its stored meshes ``entries`` (the manifest's ``meshes``), read from
    folder ``directory`` or, on a worker without it, from ``data`` (``{sha256: bytes}``), with
    any other id taken from this machine's set ``set_name``; without stored meshes (a dataset
    made before datasets carried them) simply that set, as before. Built once per process."""
    from .manifest import worker_object_set

    if not entries:
        return worker_object_set(set_name)
    digest = hashlib.sha256(json.dumps(entries, sort_keys=True).encode()).hexdigest()
    memo = (set_name, None if directory is None else str(Path(directory).resolve()), digest)
    if memo not in _SETS:
        records = []
        for oid, e in sorted(entries.items()):
            if directory is not None:
                read, where = _from_folder(Path(directory), oid, e), str(Path(directory) / e["file"])
            else:
                read, where = _from_data(data or {}, oid, e), f"the mesh of {oid} (sent by the client)"
            records.append(_stored_record(oid, e, read, where))
        cls = _dataset_objects_class()
        _SETS[memo] = cls(set_name, tuple(records), f"the stored meshes of a dataset of '{set_name}'",
                          fallback=set_name)
    return _SETS[memo]
