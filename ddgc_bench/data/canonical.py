"""The canonical grasps of a dataset as one of its artifacts: ``canonical/<key>.npz`` per object.

Each object's canonical :class:`~ddgc_bench.grasps.GraspSet` (its own frame, before transfer
into scenes) is computed once for a dataset, stored in the dataset folder and listed in the
manifest (``canonical: {object id: {"file", "key", "sha256", "grasps"}}``), then sent to the
shard jobs that need it: by path to workers that share this machine's disk, as bytes to the
others (a Dask cluster). So no worker depends on its own cache, and a cluster of machines with
private HOMEs makes the same dataset as this process. ``key`` is the content key of the grasps
(:func:`ddgc_bench.grasps.canonical.canonical_key`: the object's mesh, the sampling parameters,
the hand, the tolerances, the quality settings, the canonical schema); a worker whose own mesh
or code gives another key refuses the file with one line instead of making other data.

The file is a function of its grasps alone (:mod:`ddgc_bench.data.npz`: an uncompressed zip of
one ``.npy`` member per field of :meth:`GraspSet.to_dict`, deterministic), so the same
configuration gives the same bytes on every machine. Layout (``datasets/README.md``)::

    __schema__, __schema_version__, __object_id__, __key__    "ddgc-bench/canonical-grasps", 1, ...
    poses, dofs, joints, epsilon, volume, collision_free, approach, roll, standoff, spread,
    extra/<name>, frame, meta, schema                          GraspSet.to_dict
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ddgc_bench.errors import DataError

from .npz import npz_bytes, npz_fields

CANONICAL_DIR = "canonical"
CANONICAL_SCHEMA_NAME = "ddgc-bench/canonical-grasps"
CANONICAL_FILE_VERSION = 1
CANONICAL_SUFFIX = ".npz"
CANONICAL_GLOB = f"{CANONICAL_DIR}/*{CANONICAL_SUFFIX}"
REMAKE = "run the same `ddgc-bench gen` command again to remake it"

__all__ = ["CANONICAL_DIR", "canonical_file", "grasp_set_bytes", "grasp_set_from_bytes"]


def canonical_file(key: str) -> str:
    """The dataset-relative path of the canonical grasps with content key ``key``."""
    return f"{CANONICAL_DIR}/{key}{CANONICAL_SUFFIX}"


def grasp_set_bytes(grasps: Any, object_id: str, key: str) -> bytes:
    """The file image of canonical ``grasps`` (a GraspSet) of object ``object_id`` with content
    key ``key``; deterministic (same grasps, same bytes)."""
    fields = {"__object_id__": np.array(object_id), "__key__": np.array(key), **grasps.to_dict()}
    return npz_bytes(CANONICAL_SCHEMA_NAME, CANONICAL_FILE_VERSION, fields)


def grasp_set_from_bytes(data: bytes, where: str, key: str | None = None) -> Any:
    """The GraspSet of a canonical file image (exactly the arrays written); DataError naming
    ``where`` for a foreign, damaged or other-key file."""
    from ddgc_bench.grasps import GraspSet

    fields = npz_fields(data, where, CANONICAL_SCHEMA_NAME, CANONICAL_FILE_VERSION,
                        "canonical grasp file", REMAKE)
    if key is not None and str(fields.get("__key__", "")) != key:
        raise DataError(f"{where}: holds the grasps of key {fields.get('__key__')}, expected "
                        f"{key}; {REMAKE}")
    return GraspSet.from_dict({k: v for k, v in fields.items() if not k.startswith("__")})


def read_canonical(directory: Path, entry: dict) -> bytes:
    """The bytes of the canonical file an entry of the manifest names, checked against its
    sha256 (DataError naming the file and the command that remakes it)."""
    from ddgc_bench.jobs.ledger import read_unit

    return read_unit(Path(directory) / entry["file"], entry.get("sha256"), REMAKE)
