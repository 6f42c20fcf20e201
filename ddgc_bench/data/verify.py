"""Check a dataset: manifest, every shard's presence and sha256, and each scene against the schema."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import h5py

from ddgc_bench.errors import DataError

from . import schema
from .manifest import load_manifest
from .reader import open_shard_file
from .shards import sha256_file


@dataclass
class VerifyReport:
    """problems: one line per corrupt, missing or malformed shard (each names the file);
    notes: things that are not errors (files in the folder that the manifest does not list)."""

    path: Path
    shards: int = 0
    shards_ok: int = 0
    scenes_ok: int = 0
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def _check_scene(g: h5py.Group, where: str) -> list[str]:
    """Schema problems of one scene group (names, dtypes, shapes; no pixel is read)."""
    bad = [f"{where}: missing dataset '{n}'" for n in schema.SCENE_DATASETS if n not in g]
    bad += [f"{where}: missing attribute '{a}'" for a in schema.SCENE_ATTRS if a not in g.attrs]
    if bad:
        return bad
    depth = g[schema.D_DEPTH]
    if depth.ndim != 2:
        return [f"{where}: depth has shape {depth.shape}, expected (H, W)"]
    h, w = depth.shape
    for name, (dtype, trail, _) in schema.IMAGES.items():
        d = g[name]
        if d.shape != (h, w, *trail) or d.dtype != dtype:
            bad.append(f"{where}: {name} is {d.dtype}{d.shape}, expected "
                       f"{dtype.__name__}{(h, w, *trail)}")
    k = g[schema.D_OBJECT_IDS].shape[0]
    if k != int(g.attrs[schema.A_LEVEL]):
        bad.append(f"{where}: {k} objects, level says {int(g.attrs[schema.A_LEVEL])}")
    for name, (dtype, shape) in schema.ARRAYS.items():
        want = tuple(k if s == "K" else s for s in shape)
        if g[name].shape != want:
            bad.append(f"{where}: {name} has shape {g[name].shape}, expected {want}")
    if schema.G_OBJECTS in g:
        for key, og in g[schema.G_OBJECTS].items():
            gg = og.get(schema.G_GRASPS)
            if gg is None or not key.isdigit() or int(key) >= k:
                bad.append(f"{where}: malformed objects/{key}")
                continue
            n = int(gg.attrs.get(schema.A_N, -1))
            for name, (_, trail) in schema.GRASP_FIELDS.items():
                if name not in gg or gg[name].shape != (n, *trail):
                    bad.append(f"{where}: objects/{key}/grasps/{name} missing or not "
                               f"{(n, *trail)}")
    return bad


def _check_shard(path: Path, start: int, stop: int) -> list[str]:
    try:
        f, attrs = open_shard_file(path)
    except DataError as exc:
        return [str(exc)]
    with f:
        if (attrs.get(schema.A_SCENE_START), attrs.get(schema.A_SCENE_STOP)) != (start, stop):
            return [f"{path}: holds scenes {attrs.get(schema.A_SCENE_START)}.."
                    f"{attrs.get(schema.A_SCENE_STOP)}, expected {start}..{stop} (foreign)"]
        scenes = f.get(schema.G_SCENES)
        if scenes is None:
            return [f"{path}: no /{schema.G_SCENES} group"]
        bad = []
        for i in range(start, stop):
            key = schema.scene_key(i)
            if key not in scenes:
                bad.append(f"{path}: scene {i} missing")
            else:
                bad += _check_scene(scenes[key], f"{path} scene {i}")
        return bad


def verify_dataset(path: str | os.PathLike, checksums: bool = True) -> VerifyReport:
    """Verify the dataset folder ``path``; the report names each corrupt or missing shard.

    A folder without a readable manifest raises DataError (nothing else can be checked).
    """
    directory = Path(path)
    manifest = load_manifest(directory)
    report = VerifyReport(directory, shards=len(manifest.shards))
    listed = set()
    for entry in manifest.shards:
        p = directory / entry["file"]
        listed.add(p.name)
        start, stop = entry["scenes"]
        if not entry["sha256"]:
            report.problems.append(f"{p}: missing (not made yet); run the same `ddgc-bench gen` "
                                   "command again")
            continue
        if not p.is_file():
            report.problems.append(f"{p}: missing; run the same `ddgc-bench gen` command again "
                                   "to remake it")
            continue
        if checksums and sha256_file(p) != entry["sha256"]:
            report.problems.append(f"{p}: corrupt (sha256 differs from the manifest); run the "
                                   "same `ddgc-bench gen` command again to remake it")
            continue
        bad = _check_shard(p, start, stop)
        if bad:
            report.problems += bad
            continue
        report.shards_ok += 1
        report.scenes_ok += stop - start
    for p in sorted(directory.glob(schema.SHARD_GLOB)):
        if p.name not in listed:
            report.notes.append(f"{p}: not listed in the manifest (ignored)")
    return report
