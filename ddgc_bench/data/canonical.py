"""The canonical grasps of a dataset as one of its artifacts: ``canonical/<key>.h5`` per object.

Each object's canonical :class:`~ddgc_bench.grasps.GraspSet` (its own frame, before transfer
into scenes) is computed once for a dataset, stored in the dataset folder and listed in the
manifest (``canonical: {object id: {"file", "key", "sha256", "grasps"}}``), then sent to the
shard jobs that need it: by path to workers that share this machine's disk, as bytes to the
others (a Dask cluster). So no worker depends on its own cache, and a cluster of machines with
private HOMEs makes the same dataset as this process. ``key`` is the content key of the grasps
(:func:`ddgc_bench.grasps.canonical.canonical_key`: the object's mesh, the sampling parameters,
the hand, the tolerances, the quality settings, the canonical schema); a worker whose own mesh
or code gives another key refuses the file with one line instead of making other data.

The file is a function of its grasps alone (no time, host or version in it), so the same
configuration gives the same bytes on every machine. Layout (``datasets/README.md``)::

    /           attrs: schema "ddgc-bench/canonical-grasps", schema_version, object_id, key
    <field>     every field of GraspSet.to_dict (poses, dofs, joints, ..., extra/<name>, frame,
                meta, schema); text arrays stored as UTF-8 bytes with attribute numpy_dtype
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ddgc_bench.errors import DataError

CANONICAL_DIR = "canonical"
CANONICAL_SCHEMA_NAME = "ddgc-bench/canonical-grasps"
CANONICAL_FILE_VERSION = 1
CANONICAL_GLOB = f"{CANONICAL_DIR}/*.h5"

__all__ = ["CANONICAL_DIR", "canonical_file", "grasp_set_bytes", "grasp_set_from_bytes"]


def canonical_file(key: str) -> str:
    """The dataset-relative path of the canonical grasps with content key ``key``."""
    return f"{CANONICAL_DIR}/{key}.h5"


def grasp_set_bytes(grasps: Any, object_id: str, key: str) -> bytes:
    """The HDF5 file image of canonical ``grasps`` (a GraspSet) of object ``object_id`` with
    content key ``key``; deterministic (same grasps, same bytes)."""
    buf = io.BytesIO()
    with h5py.File(buf, "w", libver=("earliest", "v110")) as f:
        f.attrs["schema"] = CANONICAL_SCHEMA_NAME
        f.attrs["schema_version"] = CANONICAL_FILE_VERSION
        f.attrs["object_id"] = object_id
        f.attrs["key"] = key
        for name, value in sorted(grasps.to_dict().items()):
            a = np.asarray(value)
            text = a.dtype.kind == "U"
            data = np.char.encode(a, "utf-8") if text else a
            opts = ({"compression": "gzip", "compression_opts": 4, "shuffle": True}
                    if data.ndim and data.size > 64 else {})
            d = f.create_dataset(name, data=data, **opts)
            if text:
                d.attrs["numpy_dtype"] = a.dtype.str
    return buf.getvalue()


def grasp_set_from_bytes(data: bytes, where: str, key: str | None = None) -> Any:
    """The GraspSet of a canonical file image (exactly the arrays written); DataError naming
    ``where`` for a foreign, damaged or other-key file."""
    from ddgc_bench.grasps import GraspSet

    try:
        with h5py.File(io.BytesIO(data), "r") as f:
            if f.attrs.get("schema") != CANONICAL_SCHEMA_NAME:
                raise DataError(f"{where}: not a canonical grasp file; run the same `ddgc-bench "
                                "gen` command again to remake it")
            if int(f.attrs.get("schema_version", -1)) != CANONICAL_FILE_VERSION:
                raise DataError(f"{where}: canonical file version {f.attrs.get('schema_version')}, "
                                f"this ddgc-bench reads {CANONICAL_FILE_VERSION}; run the same "
                                "`ddgc-bench gen` command again to remake it")
            if key is not None and f.attrs.get("key") != key:
                raise DataError(f"{where}: holds the grasps of key {f.attrs.get('key')}, "
                                f"expected {key}; run the same `ddgc-bench gen` command again")
            fields: dict[str, np.ndarray] = {}

            def visit(name: str, obj) -> None:
                if isinstance(obj, h5py.Dataset):
                    a = np.asarray(obj[()])
                    if "numpy_dtype" in obj.attrs:
                        a = np.char.decode(a, "utf-8").astype(obj.attrs["numpy_dtype"])
                    fields[name] = a

            f.visititems(visit)
    except OSError as exc:
        raise DataError(f"{where}: not a readable HDF5 file ({exc}); run the same `ddgc-bench "
                        "gen` command again to remake it") from None
    return GraspSet.from_dict(fields)


def read_canonical(directory: Path, entry: dict) -> bytes:
    """The bytes of the canonical file an entry of the manifest names, checked against its
    sha256 (DataError naming the file and the command that remakes it)."""
    from ddgc_bench.jobs.ledger import read_unit

    return read_unit(Path(directory) / entry["file"], entry.get("sha256"),
                     "run the same `ddgc-bench gen` command again to remake it")
