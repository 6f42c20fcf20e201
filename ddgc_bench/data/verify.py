"""Check a dataset: the manifest against its own digest and layout, every shard's presence and
sha256, what each shard file records (index, scene range, configuration) against the manifest,
each scene against the schema, and every stored canonical grasp file and object mesh against the
sha256 the manifest records."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py

from ddgc_bench.errors import DataError, DdgcBenchError
from ddgc_bench.io import sha256_bytes, sha256_file

from . import schema
from .canonical import CANONICAL_DIR, CANONICAL_GLOB
from .manifest import Manifest, describe_mismatch, identity_of, load_manifest
from .meshes import MESH_DIR, MESH_GLOB
from .shards import open_shard_file, shard_object_ids


@dataclass
class VerifyReport:
    """problems: one line per inconsistency (an edited manifest, a corrupt, missing, foreign or
    malformed shard; each names the file and what repairs it);
    notes: things that are not errors (files in the folder that the manifest does not list)."""

    path: Path
    shards: int = 0
    shards_ok: int = 0
    scenes_ok: int = 0
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: the finished shards (files) that fail a check
    failed: list[Path] = field(default_factory=list)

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


REMAKE = "run the same `ddgc-bench gen` command again to remake it"
REBUILD = "run the same `ddgc-bench gen` command again to rebuild it from the shards"

#: gen options of the identity keys, to name the command that matches a dataset's shards
_GEN_OPTIONS = {"object_set": "--set", "levels": "--levels", "scenes_per_level": "--scenes-per-level",
                "seed": "--seed", "image_size": "--image-size", "scenes_per_shard": "--scenes-per-shard"}


def shard_identity(attrs: dict[str, Any]) -> dict[str, Any] | None:
    """The dataset identity (:func:`~ddgc_bench.data.manifest.identity_of`) a shard file's
    attributes record, or None when they are incomplete."""
    try:
        return identity_of(attrs[schema.A_CONFIG], attrs[schema.A_OBJECT_SET],
                           attrs[schema.A_OBJECT_SET_MANIFEST])
    except (KeyError, TypeError, ValueError, DdgcBenchError):
        return None


def shard_disagreements(path: Path, attrs: dict[str, Any], entry: dict,
                        identity: dict[str, Any]) -> list[str]:
    """What shard file ``path`` (file attributes ``attrs``) records otherwise than its manifest
    ``entry`` and the manifest's ``identity``: index, scene range, configuration, object set."""
    recorded = (attrs.get(schema.A_SCENE_START), attrs.get(schema.A_SCENE_STOP))
    start, stop = entry["scenes"]
    if recorded != (start, stop):
        return [f"{path}: holds scenes {recorded[0]}..{recorded[1]}, the manifest says "
                f"{start}..{stop} (foreign or the manifest was edited); {REMAKE}"]
    if attrs.get(schema.A_SHARD_INDEX) != entry["index"]:
        return [f"{path}: is shard {attrs.get(schema.A_SHARD_INDEX)}, the manifest says "
                f"{entry['index']}; {REMAKE}"]
    own = shard_identity(attrs)
    if own is None:
        return [f"{path}: its configuration attributes are missing or malformed; {REMAKE}"]
    diff = describe_mismatch(own, identity)
    if diff:
        return [f"{path}: made with another configuration than the manifest records (shard ≠ "
                f"manifest: {diff}); {REMAKE}, or the one that made it to rebuild the manifest"]
    return []


def _check_shard(path: Path, entry: dict, identity: dict[str, Any]) -> tuple[list[str], dict | None]:
    """(problems of shard file ``path``, the identity its attributes record)."""
    try:
        f, attrs = open_shard_file(path)
    except DataError as exc:
        return [str(exc)], None
    with f:
        bad = shard_disagreements(path, attrs, entry, identity)
        if bad:
            return bad, shard_identity(attrs)
        scenes = f.get(schema.G_SCENES)
        if scenes is None:
            return [f"{path}: no /{schema.G_SCENES} group; {REMAKE}"], identity
        start, stop = entry["scenes"]
        for i in range(start, stop):
            key = schema.scene_key(i)
            if key not in scenes:
                bad.append(f"{path}: scene {i} missing")
            else:
                bad += _check_scene(scenes[key], f"{path} scene {i}")
        return bad, identity


def _manifest_vs_shards(manifest: Manifest, path: Path, recorded: list[dict]) -> list[str]:
    """A problem line when every shard records one configuration and the manifest another (the
    manifest was edited): it names the options of the command that made the shards."""
    ident = manifest.identity()
    if not recorded or any(r != recorded[0] for r in recorded) or recorded[0] == ident:
        return []
    theirs = recorded[0]
    options = " ".join(f"{_GEN_OPTIONS[k]} {','.join(map(str, v)) if isinstance(v, list) else v}"
                       for k, v in theirs.items() if k in _GEN_OPTIONS and v != ident.get(k))
    command = f"`ddgc-bench gen {options} --out {path.parent}`" if options else \
        "the `ddgc-bench gen` command that made them"
    return [f"{path}: records another configuration than all {len(recorded)} of its shards "
            f"(manifest ≠ shards: {describe_mismatch(ident, theirs)}); {command} rebuilds the "
            "manifest from them"]


def verify_dataset(path: str | os.PathLike, checksums: bool = True,
                   unfinished: bool = True) -> VerifyReport:
    """Verify the dataset folder ``path``; the report names each inconsistency on its own line:
    the manifest against its digest and its layout, every finished shard's presence and sha256,
    the index, scene range and configuration its file records against the manifest, its scenes
    against the schema, and each canonical grasp file and stored object mesh against its sha256
    and content key (notes: objects of the scenes with no stored mesh, unlisted files).
    unfinished: also name shards not made yet.

    A folder without a readable manifest raises DataError (nothing else can be checked).
    """
    directory = Path(path)
    manifest = load_manifest(directory)
    mpath = directory / schema.MANIFEST_FILE
    report = VerifyReport(directory, shards=len(manifest.shards))
    identity = manifest.identity()
    listed, recorded = set(), []
    for entry in manifest.shards:
        p = directory / str(entry.get("file"))
        listed.add(p.name)
        if not entry.get("sha256"):
            if unfinished:
                report.problems.append(f"{p}: missing (not made yet); run the same "
                                       "`ddgc-bench gen` command again")
            continue
        if not p.is_file():
            bad, own = [f"{p}: missing; {REMAKE}"], None
        elif checksums and sha256_file(p) != entry["sha256"]:
            bad, own = [f"{p}: corrupt (sha256 differs from the manifest); {REMAKE}"], None
        else:
            bad, own = _check_shard(p, entry, identity)
        if own is not None:
            recorded.append(own)
        if bad:
            report.problems += bad
            report.failed.append(p)
            continue
        report.shards_ok += 1
        report.scenes_ok += entry["scenes"][1] - entry["scenes"][0]
    report.problems += _canonical_problems(manifest, directory, checksums)
    report.problems += _mesh_problems(manifest, directory, checksums)
    if manifest.config.grasps and not manifest.canonical and report.shards_ok:
        report.notes.append(f"{directory}: no canonical grasp artifact ({CANONICAL_DIR}/, made by "
                            "an older ddgc-bench); the same `ddgc-bench gen` command adds it")
    report.notes += _unstored_objects(manifest, directory, report)
    report.problems += _manifest_vs_shards(manifest, mpath, recorded)
    report.problems += [f"{p}; {REBUILD}" for p in manifest.problems]
    for p in sorted(directory.glob(schema.SHARD_GLOB)):
        if p.name not in listed:
            report.notes.append(f"{p}: not listed in the manifest (ignored)")
    for folder, pattern, entries in ((CANONICAL_DIR, CANONICAL_GLOB, manifest.canonical),
                                     (MESH_DIR, MESH_GLOB, manifest.meshes)):
        artifact = {e["file"] for e in entries.values()}
        for p in sorted(directory.glob(pattern)):
            if f"{folder}/{p.name}" not in artifact:
                report.notes.append(f"{p}: not listed in the manifest (ignored)")
    return report


def _mesh_problems(manifest: Manifest, directory: Path, checksums: bool) -> list[str]:
    """One line per stored object mesh file the manifest lists that is missing, corrupt (its
    sha256) or foreign (not a mesh file, or a mesh of another content key); a file that several
    ids share (the same mesh) is named once, with all of them."""
    from .meshes import RESTORE, mesh_from_bytes

    by_file: dict[str, list[str]] = {}
    for oid, entry in sorted(manifest.meshes.items()):
        by_file.setdefault(entry["file"], []).append(oid)
    bad = []
    for name, oids in sorted(by_file.items()):
        entry, path = manifest.meshes[oids[0]], directory / name
        what = f"mesh of {', '.join(oids)}"
        if not path.is_file():
            bad.append(f"{path}: {what} missing; {RESTORE}")
        elif checksums:
            data = path.read_bytes()
            if sha256_bytes(data) != entry["sha256"]:
                bad.append(f"{path}: {what} corrupt (sha256 differs from the manifest); {RESTORE}")
                continue
            try:
                mesh_from_bytes(data, str(path), entry["content_key"])
            except DdgcBenchError as exc:
                bad.append(str(exc))
    return bad


def _unstored_objects(manifest: Manifest, directory: Path, report: VerifyReport) -> list[str]:
    """A note when objects of the (readable) finished shards' scenes have no stored mesh: they
    are read from this machine's object library (a dataset made before datasets carried their
    meshes, or a gen that has not finished)."""
    used: set[str] = set()
    for entry in manifest.finished():
        path = directory / entry["file"]
        if path not in report.failed:
            used |= shard_object_ids(path)
    missing = sorted(used - set(manifest.meshes))
    if not missing:
        return []
    more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
    return [f"{directory}: {len(missing)} objects of its scenes have no stored mesh ({MESH_DIR}/: "
            f"{', '.join(missing[:3])}{more}), so readers take them from this machine's object "
            "set; the same `ddgc-bench gen` command adds them"]


def _canonical_problems(manifest: Manifest, directory: Path, checksums: bool) -> list[str]:
    """One line per canonical grasp file the manifest lists that is missing, corrupt or
    foreign (the file's own schema and key are read)."""
    from .canonical import grasp_set_from_bytes

    bad = []
    for oid, entry in sorted(manifest.canonical.items()):
        path = directory / entry["file"]
        if not path.is_file():
            bad.append(f"{path}: canonical grasps of {oid} missing; {REMAKE}")
            continue
        if not checksums:
            continue
        data = path.read_bytes()
        if sha256_bytes(data) != entry.get("sha256"):
            bad.append(f"{path}: canonical grasps of {oid} corrupt (sha256 differs from the "
                       f"manifest); {REMAKE}")
            continue
        try:
            gs = grasp_set_from_bytes(data, str(path), entry["key"])
        except DdgcBenchError as exc:
            bad.append(str(exc))
            continue
        if entry.get("grasps") is not None and len(gs) != entry["grasps"]:
            bad.append(f"{path}: holds {len(gs)} grasps, the manifest says {entry['grasps']}; {REMAKE}")
    return bad


def require_intact(path: str | os.PathLike) -> None:
    """Before a dataset is used for numbers: DataError naming its first problem (a corrupt or
    foreign shard, an edited manifest) and the command that repairs it, one line. Shards not made
    yet are no problem (an incomplete dataset is read as far as it goes); a single shard file is
    left to the reader's own checks."""
    directory = Path(path)
    if not directory.is_dir():
        return
    report = verify_dataset(directory, unfinished=False)
    if report.problems:
        more = len(report.problems) - 1
        also = f" ({more} more: `ddgc-bench verify {directory}` lists them)" if more else ""
        raise DataError(f"{report.problems[0]}{also}")
