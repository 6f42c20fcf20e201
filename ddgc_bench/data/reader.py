"""Read a dataset: ``open_dataset(path)`` → :class:`Dataset` of typed :class:`Scene` objects.

``path`` is a dataset folder (with ``manifest.json``) or a single shard file. Only finished
shards are read, so a dataset that is still being made (or was interrupted) can be opened; its
``complete`` is False. File handles are opened lazily, kept per shard, and reopened after a
``fork`` (so a torch ``DataLoader`` with workers can share one :class:`Dataset`).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ddgc_bench.errors import DataError
from ddgc_bench.scenes.scene import Scene

from . import schema
from .manifest import GenConfig, load_manifest, scene_level
from .shards import open_shard_file

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ShardInfo:
    """One shard of a dataset: file, scene range ``[start, stop)``, recorded sha256 (None when
    not finished)."""

    index: int
    path: Path
    start: int
    stop: int
    sha256: str | None

    @property
    def finished(self) -> bool:
        return bool(self.sha256)


def _grasp_factory():
    """Build a ``GraspSet`` from stored grasp fields when the grasps package is present (else the
    fields stay a dict)."""
    from .grasping import grasp_set_from_fields, grasps_available

    return grasp_set_from_fields if grasps_available() else None


class Dataset:
    """A generated dataset (read-only).

    ``len(ds)`` scenes available; ``ds.indices`` their dataset indices; ``ds.scene(i)`` one scene
    by dataset index; ``ds.iter_scenes()`` all in order; ``ds.levels()`` scenes per level;
    ``ds.objects()`` the object set the scenes' geometry comes from (the dataset's stored
    meshes); ``ds.summary()`` the numbers ``ddgc-bench info`` prints. Use as a context manager
    or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._files: dict[int, h5py.File] = {}
        self._pid = os.getpid()
        if self.path.is_dir():
            m = load_manifest(self.path)
            if m.problems:  # an edited manifest would read other scenes than it says
                raise DataError(f"{m.problems[0]}; `ddgc-bench verify {self.path}` names every "
                                "problem, the same `ddgc-bench gen` command repairs them")
            self.config: GenConfig = m.config
            self.object_set: str = m.set_name
            self.set_manifest: list[dict] = m.set_manifest
            self.n_planned = m.n_scenes
            self.manifest = m
            self.meshes: dict[str, dict] = dict(m.meshes)
            self.shards = [ShardInfo(e["index"], self.path / e["file"], e["scenes"][0],
                                     e["scenes"][1], e["sha256"]) for e in m.shards]
        elif self.path.is_file():
            f, attrs = open_shard_file(self.path)
            f.close()
            try:
                self.config = GenConfig.from_json(attrs[schema.A_CONFIG])
                self.object_set = attrs[schema.A_OBJECT_SET]
                self.set_manifest = attrs[schema.A_OBJECT_SET_MANIFEST]
                start, stop = int(attrs[schema.A_SCENE_START]), int(attrs[schema.A_SCENE_STOP])
                index = int(attrs[schema.A_SHARD_INDEX])
            except (KeyError, TypeError, ValueError) as exc:
                raise DataError(f"{self.path}: shard attributes incomplete ({exc}); regenerate "
                                "it") from None
            self.n_planned = stop - start
            self.manifest = None
            self.meshes = {}
            self.shards = [ShardInfo(index, self.path, start, stop, "single-file")]
        else:
            raise DataError(f"{self.path}: no such dataset folder or shard file")
        self._available = [s for s in self.shards if s.finished]
        self.indices = [i for s in self._available for i in range(s.start, s.stop)]
        self._grasp_factory = _grasp_factory()

    # ------------------------------------------------------------------ basics
    def __len__(self) -> int:
        return len(self.indices)

    def __repr__(self) -> str:
        return (f"Dataset({str(self.path)!r}, {len(self)}/{self.n_planned} scenes, "
                f"set {self.object_set!r})")

    def __enter__(self) -> Dataset:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def complete(self) -> bool:
        return len(self) == self.n_planned

    def close(self) -> None:
        for f in self._files.values():
            try:
                f.close()
            except Exception:  # noqa: BLE001 - closing a handle inherited across fork
                pass
        self._files.clear()

    def objects(self):
        """The object set the scenes' geometry comes from (:func:`~ddgc_bench.data.meshes.dataset_objects`):
        the meshes stored in the dataset, any other object from this machine's copy of the set
        the dataset was made from (all of them for a dataset made before datasets carried their
        meshes, or a single shard file). ``objects().get(object_id).mesh()`` is a scene object's
        sanitised mesh; built once per process."""
        from .meshes import dataset_objects

        return dataset_objects(self.config.object_set, self.meshes,
                               self.path if self.manifest is not None else None)

    def levels(self) -> dict[int, int]:
        """``{level: number of available scenes}`` in level order (from the layout, no file read)."""
        out = {k: 0 for k in self.config.levels}
        for i in self.indices:
            out[scene_level(self.config, i)] += 1
        return out

    # ------------------------------------------------------------------ files
    def _shard_of(self, index: int) -> ShardInfo:
        for s in self.shards:
            if s.start <= index < s.stop:
                if not s.finished:
                    raise DataError(f"{s.path}: scene {index} is in a shard that is not made yet; "
                                    "run the same `ddgc-bench gen` command again")
                return s
        raise IndexError(f"scene {index} is not in {self.path} (scenes 0..{self.n_planned - 1})")

    def _file(self, shard: ShardInfo) -> h5py.File:
        if os.getpid() != self._pid:  # forked: never share HDF5 handles with the parent
            self._files = {}
            self._pid = os.getpid()
        f = self._files.get(shard.index)
        if f is None:
            f, attrs = open_shard_file(shard.path)
            if (attrs.get(schema.A_SCENE_START), attrs.get(schema.A_SCENE_STOP)) != (shard.start, shard.stop):
                f.close()
                raise DataError(f"{shard.path}: holds scenes {attrs.get(schema.A_SCENE_START)}.."
                                f"{attrs.get(schema.A_SCENE_STOP)}, the manifest expects "
                                f"{shard.start}..{shard.stop}; it is foreign, regenerate it")
            self._files[shard.index] = f
        return f

    def _group(self, index: int) -> h5py.Group:
        shard = self._shard_of(index)
        f = self._file(shard)
        key = f"{schema.G_SCENES}/{schema.scene_key(index)}"
        if key not in f:
            raise DataError(f"{shard.path}: scene {index} missing; the file is corrupt, "
                            "regenerate it")
        return f[key]

    # ------------------------------------------------------------------ scenes
    def scene(self, index: int, images: bool = True, grasps: bool = True) -> Scene:
        """Scene ``index`` (its dataset index). images / grasps False: skip reading them."""
        shard = self._shard_of(index)
        g = self._group(index)
        where = f"{shard.path} scene {index}"
        scene = schema.read_scene(g, where, images=images, grasp_factory=self._grasp_factory)
        if not grasps:
            scene.grasps = {}
        return scene

    def object_ids(self, index: int) -> list[str]:
        """The object ids of scene ``index`` in its order, read alone (a scene's other arrays
        are not read)."""
        return self._object_ids(self._group(index), index)

    def _object_ids(self, g: h5py.Group, index: int) -> list[str]:
        try:
            return [s.decode() if isinstance(s, bytes) else str(s) for s in g[schema.D_OBJECT_IDS][()]]
        except (OSError, KeyError, ValueError) as exc:
            raise DataError(f"{self._shard_of(index).path} scene {index}: cannot read its object ids "
                            f"({exc}); the file is corrupt, regenerate it") from None

    def __getitem__(self, i: int) -> Scene:
        """The ``i``-th available scene (position, not dataset index)."""
        return self.scene(self.indices[i])

    def iter_scenes(self, levels: Iterable[int] | None = None, images: bool = True,
                    grasps: bool = True) -> Iterator[Scene]:
        """Available scenes in index order, optionally only those with ``levels`` objects."""
        wanted = None if levels is None else {int(k) for k in levels}
        for i in self.indices:
            if wanted is None or scene_level(self.config, i) in wanted:
                yield self.scene(i, images=images, grasps=grasps)

    # ------------------------------------------------------------------ summary
    def summary(self) -> dict[str, Any]:
        """The numbers of ``ddgc-bench info`` (reads ids and grasp labels, not images).

        Keys: path, object_set, scenes (available), planned, complete, levels {level: n},
        shards {total, finished, failing (finished shards that fail verification: checksum,
        recorded range or configuration, schema)}, problems (their lines, as ``verify`` names
        them; a dataset folder only), objects {in_set, set_real, set_stand_in, used, used_real,
        used_stand_in, instances, meshes_stored (used objects whose mesh the dataset stores),
        mesh_bytes (the size of the stored mesh files)}, grasps {total, scenes_with_grasps, per_scene, per_object,
        collision_free, collision_free_fraction}, config, stats.
        """
        report = None
        if self.manifest is not None:
            from .verify import verify_dataset

            report = verify_dataset(self.path, unfinished=False)
        failed = set(report.failed) if report else set()
        used: dict[str, bool] = {}
        instances = n_grasps = n_free = scenes_with = objects_with = 0
        for i in self.indices:
            if self._shard_of(i).path in failed:  # not read: its numbers would mislead
                continue
            g = self._group(i)
            ids = self._object_ids(g, i)
            real = g[schema.D_OBJECT_REAL][()]
            instances += len(ids)
            for oid, r in zip(ids, real):
                used[oid] = bool(r)
            if schema.G_OBJECTS in g:
                scenes_with += 1
                for og in g[schema.G_OBJECTS].values():
                    cf = og[schema.G_GRASPS]["collision_free"][()]
                    objects_with += 1
                    n_grasps += len(cf)
                    n_free += int(np.count_nonzero(cf))
        set_real = sum(bool(o.get("real")) for o in self.set_manifest)
        stats: dict = {}
        if self.manifest is not None:
            from .shards import merge_stats

            for e in self.manifest.finished():
                merge_stats(stats, e.get("stats") or {})
        return {
            "path": str(self.path), "object_set": self.object_set, "scenes": len(self),
            "planned": self.n_planned, "complete": self.complete, "levels": self.levels(),
            "shards": {"total": len(self.shards), "finished": len(self._available),
                       "failing": len(failed)},
            "problems": report.problems if report else [],
            "objects": {"in_set": len(self.set_manifest), "set_real": set_real,
                        "set_stand_in": len(self.set_manifest) - set_real, "used": len(used),
                        "used_real": sum(used.values()),
                        "used_stand_in": len(used) - sum(used.values()), "instances": instances,
                        "meshes_stored": len(set(used) & set(self.meshes)),
                        "mesh_bytes": sum({e["sha256"]: e.get("bytes") or 0 for e in self.meshes.values()}.values())},
            "grasps": {"total": n_grasps, "scenes_with_grasps": scenes_with,
                       "per_scene": n_grasps / scenes_with if scenes_with else 0.0,
                       "per_object": n_grasps / objects_with if objects_with else 0.0,
                       "collision_free": n_free,
                       "collision_free_fraction": n_free / n_grasps if n_grasps else 0.0},
            "config": self.config.to_json(), "stats": stats,
        }


def open_dataset(path: str | os.PathLike) -> Dataset:
    """Open a dataset folder (or one shard file); DataError naming the file when it is not one."""
    return Dataset(path)
