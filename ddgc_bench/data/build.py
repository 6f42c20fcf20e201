"""Make (or resume) a dataset: plan the shards, run the missing ones on an executor, write each
finished shard atomically and record it in the manifest.

Only this process writes to the output folder. The manifest is rewritten (atomically) after every
finished shard, so after a crash, Ctrl-C or ``kill -9`` it lists exactly the shards that are
complete on disk, and running the same command again makes only the rest.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ddgc_bench.errors import DataError, InputError
from ddgc_bench.io import check_writable, sha256_bytes
from ddgc_bench.jobs.executors import SerialExecutor, executor_description
from ddgc_bench.jobs.ledger import Sitting, commit_unit, unit_problem
from ddgc_bench.lock import folder_lock

from . import schema
from .canonical import CANONICAL_DIR, CANONICAL_GLOB, canonical_file, read_canonical
from .manifest import (GenConfig, Manifest, describe_mismatch, load_manifest, now_iso,
                       scene_level, scene_seed, set_digest)
from .meshes import MESH_DIR, MESH_GLOB, mesh_file, mesh_job
from .schema import MANIFEST_SCHEMA_VERSION
from .shards import (ShardJob, make_shard, merge_stats, open_shard_file, read_shard_stats,
                     shard_object_ids, write_shard)
from .verify import shard_disagreements, shard_identity

log = logging.getLogger(__name__)

#: modules a fork-server worker imports once, before any job
WORKER_PRELOAD = ("ddgc_bench.data.shards", "ddgc_bench.objects", "h5py", "trimesh")


@dataclass
class BuildSummary:
    """What :func:`generate_dataset` did.

    made / skipped: shard indices made now / kept from an earlier run; regenerated: files found
    corrupt, missing or unrecorded, with the reason; seconds: the whole call, of which
    grasp_seconds the canonical grasps of grasp_objects objects and scene_seconds the shards;
    stats: generation counters summed over all finished shards (placement retries, redraws, ...).
    """

    path: Path
    n_scenes: int
    made: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    regenerated: list[str] = field(default_factory=list)
    scenes_made: int = 0
    seconds: float = 0.0
    scene_seconds: float = 0.0
    grasp_objects: int = 0
    grasp_seconds: float = 0.0
    stats: dict = field(default_factory=dict)
    executor: str = ""

    @property
    def scenes_per_second(self) -> float:
        """Scenes made per second of the scene phase (after the canonical grasps)."""
        return self.scenes_made / self.scene_seconds if self.scene_seconds > 0 else 0.0


def scene_config_for(config: GenConfig) -> Any:
    """The scene generator's ``SceneConfig`` for ``config`` (None when the generator takes none)."""
    try:
        from ddgc_bench.scenes.generate import SceneConfig
    except ImportError:
        return None
    names = {f.name for f in dataclasses.fields(SceneConfig)}
    values = {k: v for k, v in config.scene.items() if k in names}
    if "image_size" in names:
        values["image_size"] = config.image_size
    unknown = sorted(set(config.scene) - names)
    if unknown:
        raise InputError(f"unknown scene settings {', '.join(unknown)}; known: "
                         f"{', '.join(sorted(names))}")
    return SceneConfig(**values)


def _fill_settings(config: GenConfig, scene_fn: Callable | None) -> GenConfig:
    """``config`` with every scene-generator setting and grasp parameter filled in (so that a
    changed default shows up as a configuration change on resume)."""
    from .grasping import canonical_params
    from .manifest import GRASP_LABELS

    if config.grasps:
        config = dataclasses.replace(config, grasp_params=canonical_params(config.grasp_params),
                                     grasp_labels=GRASP_LABELS)
    if scene_fn is not None:
        return config
    sc = scene_config_for(config)
    if sc is None:
        return config
    full = {k: v for k, v in dataclasses.asdict(sc).items() if k != "image_size"}
    return dataclasses.replace(config, scene=_jsonable(full))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def _remove_own_files(directory: Path) -> None:
    """Delete what ``gen`` writes in ``directory`` (manifest, shards, canonical grasp files,
    mesh files, temporary files) only."""
    for pattern in (schema.MANIFEST_FILE, schema.SHARD_GLOB, CANONICAL_GLOB, MESH_GLOB, *_TEMP_GLOBS):
        for p in directory.glob(pattern):
            p.unlink()


#: the temporary files of gen's atomic writes
_TEMP_GLOBS = (f".{schema.SHARD_GLOB}.*.tmp", f".{schema.MANIFEST_FILE}.*.tmp",
               f"{CANONICAL_DIR}/.*.tmp", f"{MESH_DIR}/.*.tmp")


def _remove_temp_files(directory: Path) -> None:
    for pattern in _TEMP_GLOBS:
        for p in directory.glob(pattern):
            with contextlib.suppress(OSError):
                p.unlink()
                log.info("removed %s left by an interrupted run", p)


def _shard_problem(path: Path, entry: dict, identity: dict) -> str | None:
    """Why the recorded shard file ``path`` cannot be kept (None: it can): missing, another
    sha256 than recorded, or another index, range or configuration than the manifest."""
    problem = unit_problem(path, entry["sha256"], "the manifest")
    if problem is not None:
        return problem
    try:
        f, attrs = open_shard_file(path)
    except DataError as exc:
        return str(exc).removeprefix(f"{path}: ")
    f.close()
    bad = shard_disagreements(path, attrs, entry, identity)
    return bad[0].removeprefix(f"{path}: ").split("; ")[0] if bad else None


def _check_shard_files(manifest: Manifest, directory: Path,
                       restat: bool = False) -> tuple[list[int], list[str]]:
    """Shards whose file is present with the recorded checksum and records what the manifest
    says (index, range, configuration); reset the rest. restat: the entries' counters and times
    were not written by ``gen`` (a rebuilt manifest), read them from the kept files. Returns
    (kept, warnings naming each file that is regenerated and why)."""
    kept, notes = [], []
    identity = manifest.identity()
    for entry in manifest.shards:
        path = directory / entry["file"]
        if entry["sha256"]:
            problem = _shard_problem(path, entry, identity)
            if problem is None:
                kept.append(entry["index"])
                if restat:
                    entry.update(read_shard_stats(path), bytes=path.stat().st_size)
                continue
            notes.append(f"{path}: {problem}, regenerating it")
        elif path.exists():
            notes.append(f"{path}: not recorded in the manifest (foreign or left by an "
                         "interrupted run), regenerating it")
        entry.update(sha256=None, bytes=None, stats=None, finished=None)
    return kept, notes


def _recorded_identities(directory: Path) -> list[dict]:
    """The dataset identity each readable shard file in ``directory`` records."""
    out = []
    for path in sorted(directory.glob(schema.SHARD_GLOB)):
        try:
            f, attrs = open_shard_file(path)
        except DataError:
            continue
        f.close()
        identity = shard_identity(attrs)
        if identity is not None:
            out.append(identity)
    return out


def _open_manifest(directory: Path, config: GenConfig, set_name: str, set_manifest: list[dict],
                   overwrite: bool) -> tuple[Manifest, bool]:
    """The manifest to resume, and whether it was rebuilt (the one on disk was edited: its
    digest or layout is off, or all its shards record another configuration than it does)."""
    new = Manifest.new(config, set_name, set_manifest)
    if overwrite:
        _remove_own_files(directory)
        return new, False
    if not (directory / schema.MANIFEST_FILE).exists():
        return new, False
    try:
        old = load_manifest(directory)
    except DataError as exc:
        raise DataError(f"{exc} (or pick another --out)") from None
    recorded = _recorded_identities(directory)
    edited = list(old.problems)
    if recorded and all(r == recorded[0] for r in recorded) and recorded[0] != old.identity():
        edited.append(f"{directory / schema.MANIFEST_FILE}: its configuration is not the one its "
                      f"shards record ({describe_mismatch(old.identity(), recorded[0])})")
    if not edited:
        diff = describe_mismatch(old.identity(), new.identity())
        if diff:
            raise InputError(f"{directory} already holds a dataset with another configuration "
                             f"({diff}); pick another --out or pass --overwrite")
        old.package_version, old.git_commit = new.package_version, new.git_commit
        old.schema_version = MANIFEST_SCHEMA_VERSION  # an older dataset gets its meshes (at the end)
        return old, False
    # the manifest is not to be trusted: the shard files say what the folder holds
    if recorded and new.identity() not in recorded:
        common = max(recorded, key=lambda r: sum(r == x for x in recorded))
        raise InputError(f"{directory} already holds a dataset with another configuration, as "
                         f"its shards record it ({describe_mismatch(common, new.identity())}); "
                         "pick another --out or pass --overwrite")
    for note in edited:
        log.warning("%s; rebuilding the manifest from the shard files", note)
    by_file = {e.get("file"): e for e in old.shards if isinstance(e, dict)}
    for entry in new.shards:  # a recorded checksum is still needed to keep a file
        entry["sha256"] = by_file.get(entry["file"], {}).get("sha256") or None
    return new, True


def plan_jobs(manifest: Manifest, todo: list[int], scene_config: Any = None,
              scene_fn: Callable | None = None, canonical_dir: str | None = None) -> list[ShardJob]:
    """The jobs that make shards ``todo`` of ``manifest``, each given the dataset's canonical
    grasp files (read from ``canonical_dir`` where set, else sent as shared bytes) and the
    content keys of the meshes it stores."""
    cfg = manifest.config
    attrs = {schema.A_PACKAGE_VERSION: manifest.package_version,
             schema.A_GIT_COMMIT: manifest.git_commit, schema.A_CREATED: now_iso(),
             schema.A_CONFIG: cfg.to_json(), schema.A_OBJECT_SET: manifest.set_name,
             schema.A_OBJECT_SET_MANIFEST: manifest.set_manifest}
    digest = set_digest(manifest.set_manifest)
    canonical = ({oid: (e["key"], e["sha256"]) for oid, e in sorted(manifest.canonical.items())}
                 if cfg.grasps else {})
    meshes = {oid: e["content_key"] for oid, e in sorted(manifest.meshes.items())}
    jobs = []
    for i in todo:
        start, stop = manifest.shards[i]["scenes"]
        scenes = tuple((k, scene_level(cfg, k), scene_seed(cfg.seed, k)) for k in range(start, stop))
        jobs.append(ShardJob(i, scenes, cfg.object_set, digest, attrs, scene_config, scene_fn,
                             cfg.grasps, cfg.grasp_params, canonical=canonical,
                             canonical_dir=canonical_dir, meshes=meshes, friction=cfg.friction))
    return jobs


def _canonical_jobs(manifest: Manifest, objset, todo_scenes: int,
                    only: set[str] | None = None) -> list[tuple[str, str, int, dict, float]]:
    """One job per object of the set that the artifact lacks, when the remaining scenes will use
    most of the set (a large set with few scenes makes its objects' grasps on demand in the
    shard jobs instead, and the dataset's artifact gets them from there); ``only``: these object
    ids, whatever the number of scenes."""
    if not manifest.config.grasps:
        return []
    placements = todo_scenes * sum(manifest.config.levels) / len(manifest.config.levels)
    if only is None and len(objset) > placements:
        return []
    digest = set_digest(manifest.set_manifest)
    params, friction = manifest.config.grasp_params, manifest.config.friction
    return [(manifest.config.object_set, digest, i, params, friction) for i, rec in enumerate(objset)
            if rec.id not in manifest.canonical and (only is None or rec.id in only)]


def _check_artifact(entries: dict, directory: Path, what: str) -> list[str]:
    """Drop the artifact ``entries`` (the manifest's canonical grasps or meshes) whose file is
    missing or corrupt (they are made again); returns a warning line per dropped file."""
    notes = []
    for oid, entry in sorted(entries.items()):
        path = directory / entry["file"]
        problem = unit_problem(path, entry.get("sha256"), "the manifest")
        if problem is not None:
            notes.append(f"{path}: {problem}, remaking the {what} of {oid}")
            del entries[oid]
    return notes


def _commit_canonical(directory: Path, manifest: Manifest, object_id: str, key: str, data: bytes,
                      n_grasps: int) -> None:
    """Write one canonical grasp file atomically, then record it (with its sha256) in the manifest."""
    entry = {"file": canonical_file(key), "key": key}

    def save() -> None:
        manifest.canonical[object_id] = entry
        manifest.save(directory)

    commit_unit(directory / entry["file"], data, entry, save, write_shard, grasps=int(n_grasps))


def _commit_mesh(directory: Path, manifest: Manifest, object_id: str, entry: dict, data: bytes) -> None:
    """Write one object's mesh file atomically (named by its sha256), then record it in the
    manifest; an object already recorded is left as it is."""
    if object_id in manifest.meshes:
        return
    entry = {"file": mesh_file(sha256_bytes(data)), **entry}

    def save() -> None:
        manifest.meshes[object_id] = entry
        manifest.save(directory)

    commit_unit(directory / entry["file"], data, entry, save, write_shard, bytes=len(data))


def _used_objects(manifest: Manifest, directory: Path) -> set[str]:
    """The object ids the finished shards' scenes hold."""
    return set().union(*(shard_object_ids(directory / e["file"]) for e in manifest.finished()))


def _run_canonical(ex, jobs: list, directory: Path, manifest: Manifest, summary: BuildSummary,
                   on_start, on_advance) -> None:
    """Make the canonical grasps of ``jobs`` (one job per object) into the artifact."""
    from .grasping import canonical_job

    t1 = time.perf_counter()
    if on_start is not None:
        on_start("grasps", len(jobs), 0)
    for _, result in ex.run(canonical_job, jobs):
        if result.mesh is not None:
            _commit_mesh(directory, manifest, result.object_id, *result.mesh)
        _commit_canonical(directory, manifest, result.object_id, result.key, result.data, result.n)
        summary.grasp_objects += 1
        if on_advance is not None:
            on_advance(1)
    summary.grasp_seconds += time.perf_counter() - t1


def _complete_canonical(ex, directory: Path, manifest: Manifest, objset, used: set[str],
                        summary: BuildSummary, on_start, on_advance) -> None:
    """Once every shard is made: the artifact holds exactly the objects the scenes use, ``used``
    (those missing are made, e.g. for a dataset made before datasets carried the artifact; those
    made up front but used by no scene are removed), so it is the same whatever was resumed."""
    missing = _canonical_jobs(manifest, objset, 0, only=used - set(manifest.canonical))
    if missing:
        log.info("%s: making the canonical grasps of %d objects for the dataset's artifact",
                 directory, len(missing))
        _run_canonical(ex, missing, directory, manifest, summary, on_start, on_advance)
    unused = sorted(set(manifest.canonical) - used)
    if unused:
        files = [directory / manifest.canonical.pop(oid)["file"] for oid in unused]
        manifest.save(directory)
        for path in files:
            with contextlib.suppress(FileNotFoundError):
                path.unlink()


def _complete_meshes(ex, directory: Path, manifest: Manifest, used: set[str]) -> None:
    """Once every shard is made: the store holds exactly the meshes of the objects the scenes
    use, ``used`` (those missing are made by a job each, e.g. for a dataset made before datasets
    carried them; those of no scene are removed), whatever was resumed."""
    missing = sorted(used - set(manifest.meshes))
    if missing:
        log.info("%s: storing the meshes of %d objects in the dataset", directory, len(missing))
        digest = set_digest(manifest.set_manifest)
        jobs = [(manifest.config.object_set, digest, oid) for oid in missing]
        for _, (oid, entry, data) in ex.run(mesh_job, jobs):
            _commit_mesh(directory, manifest, oid, entry, data)
    unused = sorted(set(manifest.meshes) - used)
    if unused:
        files = {manifest.meshes.pop(oid)["file"] for oid in unused}
        manifest.save(directory)
        for name in files - {e["file"] for e in manifest.meshes.values()}:
            with contextlib.suppress(FileNotFoundError):
                (directory / name).unlink()


def generate_dataset(out: str | os.PathLike, config: GenConfig, executor=None, *,
                     overwrite: bool = False, scene_fn: Callable | None = None,
                     on_start: Callable[[str, int, int], None] | None = None,
                     on_advance: Callable[[int], None] | None = None) -> BuildSummary:
    """Make the dataset ``config`` describes in folder ``out``, or finish an interrupted one.

    executor: from :func:`ddgc_bench.jobs.executors.make_executor` (default: this process).
    overwrite: delete an existing dataset in ``out`` first (only the files ``gen`` writes).
    scene_fn: the scene generator ``(object_set, level, seed, index=...) -> Scene`` (default
    :func:`ddgc_bench.scenes.generate.generate_scene`; another must be a module-level function).
    Progress: ``on_start(phase, total, done)`` when a phase starts (``"grasps"``: canonical grasps
    per object, ``"scenes"``), ``on_advance(n)`` as work finishes (objects, then scenes).
    With ``config.grasps`` but no grasps package installed, scenes are made without grasps (a
    warning says so).

    Besides the shards the folder gets the dataset's artifacts: each used object's canonical
    grasps (:mod:`.canonical`, with grasps) and its mesh (:mod:`.meshes`), each written
    atomically before the first shard that uses it and, once every shard is made, exactly those
    of the objects the scenes use (an older dataset gets them on its next run).

    The folder is locked for the call (``.ddgc-bench.lock``). A manifest edited by hand (its
    digest or layout off, or all its shards recording another configuration) is rebuilt from the
    shard files; a kept shard must match its recorded sha256 and record the manifest's index,
    scene range and configuration, else it is remade.

    Raises InputError (unknown set, a configuration that differs from the dataset already in
    ``out``, output not writable), LockError (another process writes ``out``), DataError
    (unreadable manifest), OSError ENOSPC (disk full).
    """
    from ddgc_bench.objects import get_object_set

    from .grasping import grasps_available

    t0 = time.perf_counter()
    directory = Path(out)
    objset = get_object_set(config.object_set)
    if config.grasps and not grasps_available():
        log.warning("grasps are not available in this installation; making scenes without them")
        config = dataclasses.replace(config, grasps=False)
    config = _fill_settings(config, scene_fn)
    scene_config = scene_config_for(config) if scene_fn is None else None
    with executor or SerialExecutor() as ex, contextlib.ExitStack() as held:
        check_writable(directory)  # connect (Dask) above, before touching the folder
        held.enter_context(folder_lock(directory, "gen"))  # LockError: another process writes it
        manifest, rebuilt = _open_manifest(directory, config, objset.name, objset.manifest(),
                                           overwrite)
        _remove_temp_files(directory)
        kept, notes = _check_shard_files(manifest, directory, restat=rebuilt)
        for note in notes:
            log.warning("%s", note)
        todo = [e["index"] for e in manifest.shards if e["index"] not in set(kept)]
        if todo:
            manifest.sitting = Sitting(manifest.sittings, executor_description(ex))
        manifest.save(directory)
        summary = BuildSummary(directory, manifest.n_scenes, skipped=kept, regenerated=notes,
                               executor=executor_description(ex))
        done = sum(manifest.shards[i]["scenes"][1] - manifest.shards[i]["scenes"][0] for i in kept)
        for note in (_check_artifact(manifest.canonical, directory, "canonical grasps")
                     + _check_artifact(manifest.meshes, directory, "stored mesh")):
            log.warning("%s", note)
        todo_scenes = manifest.n_scenes - done if todo else 0
        grasp_jobs = _canonical_jobs(manifest, objset, todo_scenes) if todo else []
        if grasp_jobs:
            _run_canonical(ex, grasp_jobs, directory, manifest, summary, on_start, on_advance)
        ship = not getattr(ex, "shares_files", True)
        jobs = plan_jobs(manifest, todo, scene_config, scene_fn,
                         canonical_dir=None if ship else str(directory.resolve()))
        shared = ({oid: read_canonical(directory, e) for oid, e in sorted(manifest.canonical.items())}
                  if ship and config.grasps and manifest.canonical and jobs else None)
        t2 = time.perf_counter()
        if on_start is not None:
            on_start("scenes", manifest.n_scenes, done)
        for job, result in ex.run(make_shard, jobs, shared=shared) if jobs else ():
            entry = manifest.shards[job.index]
            for oid, (key, data, n) in sorted(result.canonical.items()):
                if oid not in manifest.canonical:
                    _commit_canonical(directory, manifest, oid, key, data, n)
            for oid, (mesh_entry, data) in sorted(result.meshes.items()):
                _commit_mesh(directory, manifest, oid, mesh_entry, data)
            if manifest.sitting is not None:
                manifest.sitting.tick(1)
            commit_unit(directory / entry["file"], result.data, entry, lambda: manifest.save(directory),
                        write_shard, bytes=len(result.data), stats=result.stats, finished=now_iso())
            summary.made.append(job.index)
            summary.scenes_made += result.n_scenes
            if on_advance is not None:
                on_advance(result.n_scenes)
        summary.scene_seconds = time.perf_counter() - t2
        if len(manifest.finished()) == len(manifest.shards):
            used = _used_objects(manifest, directory)
            if config.grasps:
                _complete_canonical(ex, directory, manifest, objset, used, summary, on_start, on_advance)
            _complete_meshes(ex, directory, manifest, used)
    for entry in manifest.finished():
        merge_stats(summary.stats, entry["stats"] or {})
    summary.seconds = time.perf_counter() - t0
    return summary
