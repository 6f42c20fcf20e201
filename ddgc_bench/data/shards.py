"""One shard as a job: make its scenes (and grasps), encode them as one HDF5 file image, and
write that image atomically.

:func:`make_shard` runs in a worker (any process, any machine); it returns the file's bytes, so
the parent process alone touches the output folder. :func:`write_shard` is the parent's side:
temporary file, full write, fsync, rename — a reader never sees a half-written shard, and a full
disk leaves no file behind.
"""

from __future__ import annotations

import errno
import io
import json
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py

from ddgc_bench.config import DEFAULT_QUALITY
from ddgc_bench.errors import DataError
from ddgc_bench.io import atomic_path

from . import schema
from .manifest import worker_object_set
from .meshes import check_stored_mesh, mesh_artifact

log = logging.getLogger(__name__)

_CHUNK = 1 << 22
_os_write = os.write  # the one write call of shard files (tests simulate a full disk here)


@dataclass(frozen=True)
class ShardJob:
    """Everything a worker needs to make shard ``index`` (picklable, self-contained).

    scenes: ``((scene index, level, seed), ...)``; set_name: the object set to load (a name or a
    TOML path); set_digest: sha256 of the set's manifest, checked in the worker; file_attrs: the
    shard's file attributes (config, versions, set manifest); scene_config: the scene generator's
    settings; scene_fn: the scene generator (None: :func:`ddgc_bench.scenes.generate.generate_scene`);
    grasps: also make each object's grasps, sampled with grasp_params (CanonicalParams fields);
    canonical: ``{object id: (content key, sha256)}`` of the dataset's canonical grasp files
    (:mod:`ddgc_bench.data.canonical`), read from ``canonical_dir`` (the dataset folder, when the
    worker shares its disk) or given to :func:`make_shard` as shared bytes by object id;
    meshes: ``{object id: content key}`` of the meshes the dataset already stores (checked
    against this worker's meshes; the job returns the others its scenes use,
    :mod:`ddgc_bench.data.meshes`);
    friction: the μ of the grasps' ε (``GenConfig.friction``).
    """

    index: int
    scenes: tuple[tuple[int, int, int], ...]
    set_name: str
    set_digest: str
    file_attrs: dict
    scene_config: Any = None
    scene_fn: Callable | None = None
    grasps: bool = False
    grasp_params: dict = field(default_factory=dict)
    canonical: dict = field(default_factory=dict)
    canonical_dir: str | None = None
    meshes: dict = field(default_factory=dict)
    friction: float = DEFAULT_QUALITY.mu

    @property
    def start(self) -> int:
        return self.scenes[0][0]

    @property
    def stop(self) -> int:
        return self.scenes[-1][0] + 1


@dataclass
class ShardResult:
    """A made shard: the HDF5 file image, what generation counted, the canonical grasp files
    ``{object id: (key, bytes, grasps)}`` the job made itself (objects not in the artifact
    yet), and the mesh files ``{object id: (entry, bytes)}`` of the objects its scenes use that
    the dataset does not store yet (:func:`ddgc_bench.data.meshes.mesh_artifact`)."""

    index: int
    data: bytes
    n_scenes: int
    stats: dict = field(default_factory=dict)
    seconds: float = 0.0
    canonical: dict = field(default_factory=dict)
    meshes: dict = field(default_factory=dict)


def merge_stats(total: dict, stats: dict) -> dict:
    """Add the numeric counters of ``stats`` into ``total`` (``max_*`` keys keep the maximum)."""
    for key, value in stats.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if key.startswith("max"):
            total[key] = max(total.get(key, value), value)
        else:
            total[key] = total.get(key, 0) + value
    return total


def _default_scene_fn() -> Callable:
    from ddgc_bench.scenes.generate import generate_scene

    return generate_scene


def make_shard(job: ShardJob, shared: dict | None = None) -> ShardResult:
    """Make the scenes of ``job`` and return the shard file image (pure function of ``job``).
    shared: the canonical grasp files' bytes by object id (workers without the dataset's disk)."""
    t0 = time.perf_counter()
    objset = worker_object_set(job.set_name, job.set_digest,
                               job.file_attrs.get(schema.A_OBJECT_SET_MANIFEST))
    scene_fn = job.scene_fn or _default_scene_fn()
    kwargs = {} if job.scene_config is None else {"config": job.scene_config}
    grasp_fn = _grasp_fn() if job.grasps else None
    supply = None
    if grasp_fn is not None:
        from .grasping import CanonicalSupply

        supply = CanonicalSupply({k: tuple(v) for k, v in job.canonical.items()}, shared,
                                 job.canonical_dir)
    stats: dict = {}
    used: set[str] = set()
    buf = io.BytesIO()
    with h5py.File(buf, "w", libver=("earliest", "v110")) as f:
        schema.write_file_attrs(f, {**job.file_attrs, schema.A_SHARD_INDEX: job.index,
                                    schema.A_SCENE_START: job.start,
                                    schema.A_SCENE_STOP: job.stop})
        f.create_group(schema.G_SCENES)
        for index, level, seed in job.scenes:
            scene = scene_fn(objset, level, seed, index=index, **kwargs)
            if grasp_fn is not None:
                scene = grasp_fn(scene, objset, job.grasp_params, supply, job.friction)
            schema.write_scene(f, scene)
            merge_stats(stats, scene.stats)
            used.update(scene.object_ids)
    stats["scenes"] = len(job.scenes)
    for oid in sorted(used & set(job.meshes)):
        check_stored_mesh(objset.get(oid), job.meshes[oid])
    meshes = {oid: mesh_artifact(objset.get(oid)) for oid in sorted(used - set(job.meshes))}
    return ShardResult(job.index, buf.getvalue(), len(job.scenes), stats,
                       time.perf_counter() - t0, dict(supply.made) if supply is not None else {},
                       meshes)


def open_shard_file(path: Path) -> tuple[h5py.File, dict[str, Any]]:
    """Open a shard read-only and check its schema; DataError naming ``path`` otherwise."""
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise DataError(f"{path}: shard file missing; run the same `ddgc-bench gen` command "
                        "again to make it") from None
    except OSError as exc:
        raise DataError(f"{path}: not a readable HDF5 file ({exc}); it is corrupt or foreign, "
                        "regenerate it with `ddgc-bench gen`") from None
    try:
        attrs = schema.check_file_attrs(f, str(path))
    except Exception:
        f.close()
        raise
    return f, attrs


def read_shard_stats(path: Path) -> dict:
    """A shard's manifest fields ``stats`` (its scenes' counters merged as :func:`make_shard`
    merges them) and ``finished`` (the file's ``created``), read back from the file."""
    stats: dict = {}
    with h5py.File(path, "r") as f:
        scenes = f[schema.G_SCENES]
        for key in sorted(scenes):
            merge_stats(stats, json.loads(scenes[key].attrs[schema.A_STATS]))
        stats["scenes"] = len(scenes)
        created = f.attrs.get(schema.A_CREATED)
    return {"stats": stats, "finished": created.decode() if isinstance(created, bytes) else created}


def shard_object_ids(path: Path) -> set[str]:
    """The object ids the scenes of shard file ``path`` hold."""
    f, _ = open_shard_file(path)
    with f:
        return {s.decode() if isinstance(s, bytes) else str(s)
                for g in f[schema.G_SCENES].values() for s in g[schema.D_OBJECT_IDS][()]}


def _grasp_fn() -> Callable:
    """``(scene, object_set, params, supply, friction) -> scene`` with grasps added."""
    from ddgc_bench.data.grasping import add_scene_grasps

    return add_scene_grasps


def write_shard(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, full write, fsync, rename).

    On a full disk the temporary file is removed and ``OSError(ENOSPC)`` naming ``path`` is
    raised; ``path`` itself is never left half-written.
    """
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC)
            try:
                view = memoryview(data)
                while view:
                    n = _os_write(fd, view[:_CHUNK])
                    view = view[n:]
            finally:
                os.close(fd)
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path)) from None
        raise
