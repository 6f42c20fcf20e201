"""``ddgc-bench run``: every target of a dataset through one method and the harness, resumably.

A run folder holds ``run.json`` (config, versions, git commit, dataset provenance, the target
shards with the sha256 of each finished shard file) and one ``targets-<i>.json`` per shard. Shards
are independent jobs (local processes or Dask); each is written atomically and only then entered in
``run.json``, so after Ctrl-C or kill -9 the same command redoes only unfinished shards. Every
target's random stream derives from (run seed, scene index, target index), never from worker order.

The method's configuration is checked in this process before any shard runs (its options, and
its ``validate_inputs`` hook: a learned method loads and checks its checkpoint), so a bad one is
the run's one-line error and nothing is written; the sha256 of each input file goes into the run
key (``config.method_inputs`` in ``run.json``), so a checkpoint rewritten at the same path is
another configuration, refused on resume. A method failing on one target is that target's
record; a grasp the harness cannot score is that grasp's (see :func:`score_grasps`).

On workers that share this machine's disk (this process, ``--workers N``) a shard job names the
dataset by path. On a Dask cluster (``executor.shares_files`` False: no shared disk assumed)
each job carries the scenes of its targets (read here, without their grasp labels); the
dataset's stored object meshes and the method's input files (its ``input_files()``, e.g. the
checkpoint) go to every worker once as bytes, the input files materialised there in a
content-addressed temporary folder and checked against the sha256 ``validate_inputs``
recorded; the records come back here, and only this process writes ``--out``. Both give the
same records, timings aside. Object geometry always comes from the dataset's stored meshes
(``Dataset.objects()``), so no worker needs an object library of its own.
"""

from __future__ import annotations

import json
import logging
import os
import platform
import time
from dataclasses import asdict, dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ddgc_bench.config import DEFAULT_QUALITY
from ddgc_bench.errors import DataError, DdgcBenchError, InputError
from ddgc_bench.io import atomic_write_bytes, atomic_write_text, check_writable
from ddgc_bench.jobs.ledger import Sitting, adopt_finished, commit_unit, read_document, read_units
from ddgc_bench.version import __version__

log = logging.getLogger(__name__)

RUN_SCHEMA = "ddgc-bench-run"
RUN_SCHEMA_VERSION = 1
RUN_FILE = "run.json"


#: run-key fields left out of :meth:`RunConfig.key` at these values, so that runs written before
#: the field existed still resume (an absent one reads as this value)
KEY_DEFAULTS: dict[str, Any] = {"scenes_per_level": None, "quality": "exact", "friction": DEFAULT_QUALITY.mu}


@dataclass(frozen=True)
class RunConfig:
    """What a run is a function of (any change needs a new output folder)."""

    method: str
    data: str
    method_options: dict = field(default_factory=dict)
    n_grasps: int = 100
    n_timing: int = 10
    limit: int | None = None
    seed: int = 0
    top_k: int = 10
    targets_per_shard: int = 4
    scenes_per_level: int | None = None
    #: ``{role: sha256}`` of the files the method's results depend on (its checkpoint), from
    #: the method's ``validate_inputs``; filled in by :func:`run_benchmark` (a given value is
    #: replaced), so a file changed at the same path is another configuration
    method_inputs: dict = field(default_factory=dict)
    #: the quality the run ranks by and computes ε with, one of :data:`~ddgc_bench.config.QUALITIES`
    #: (``"paper-code"`` ranks by the paper code's value; its ε uses the exact hull). Every run
    #: stores both its ε and the paper-code value of every grasp.
    quality: str = "exact"
    #: μ of the hand–object contacts in ε (``--friction``; default the harness's,
    #: :attr:`~ddgc_bench.config.QualityConfig.mu`)
    friction: float = DEFAULT_QUALITY.mu

    def check(self) -> None:
        from ddgc_bench.config import quality_config

        quality_config(self.quality, friction=self.friction)  # an unknown name -> did-you-mean
        if self.n_grasps < 1:
            raise InputError(f"--grasps {self.n_grasps}: must be at least 1")
        if self.top_k < 1:
            raise InputError(f"--top-k {self.top_k}: must be at least 1")
        if self.limit is not None and self.limit < 1:
            raise InputError(f"--limit {self.limit}: must be at least 1")
        if self.scenes_per_level is not None and self.scenes_per_level < 1:
            raise InputError(f"--scenes-per-level {self.scenes_per_level}: must be at least 1")
        if self.targets_per_shard < 1:
            raise InputError(f"--targets-per-shard {self.targets_per_shard}: must be at least 1")

    def key(self) -> dict:
        """The fields a resumed run must match (an unset ``scenes_per_level``, empty
        ``method_inputs``, the default ``quality`` and the harness's ``friction`` are left out,
        so runs written before they existed still resume)."""
        return {k: v for k, v in asdict(self).items()
                if not (k in KEY_DEFAULTS and v == KEY_DEFAULTS[k]) and not (k == "method_inputs" and not v)}


def package_versions() -> dict[str, str]:
    """Versions of the packages behind the numbers."""
    out = {"python": platform.python_version(), "ddgc-bench": __version__}
    for dist in ("numpy", "scipy", "trimesh", "pybullet", "python-fcl", "manifold3d", "h5py", "torch"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def target_seed(seed: int, scene_index: int, target: int) -> np.random.SeedSequence:
    """The random stream of one target: a function of the run seed and the target's identity."""
    return np.random.SeedSequence([int(seed), int(scene_index), int(target)])


def plan_targets(dataset, limit: int | None = None,
                 scenes_per_level: int | None = None) -> list[tuple[int, int]]:
    """``(scene index, target object index)`` for every object of every available scene, in
    dataset order; ``scenes_per_level``: only the first K scenes of each level (a stratified
    subset); then cut to the first ``limit``."""
    from ddgc_bench.data.manifest import scene_level

    seen: dict[int, int] = {}
    targets = []
    for i in dataset.indices:
        level = scene_level(dataset.config, i)
        seen[level] = seen.get(level, 0) + 1
        if scenes_per_level is None or seen[level] <= scenes_per_level:
            targets.extend((i, k) for k in range(level))
    return targets[:limit] if limit else targets


# --------------------------------------------------------------------------- one shard (worker)

_worker_cache: dict[str, Any] = {}


def _method_key(config: RunConfig) -> str:
    return json.dumps([config.method, config.method_options, config.method_inputs], sort_keys=True)


def configured_method(config: RunConfig) -> tuple[Any, dict[str, str]]:
    """Build the method of ``config`` and check its configuration (its ``validate_inputs``
    hook, where it has one): ``(method, {role: sha256 of each input file})``. A configuration
    that cannot work (bad options, a missing, unreadable or foreign checkpoint) raises its
    one-line :class:`~ddgc_bench.errors.DdgcBenchError`: the run's error, never a target's."""
    from ddgc_bench.methods import get_method

    try:
        method = get_method(config.method, **config.method_options)
        check = getattr(method, "validate_inputs", None)
        inputs = dict(check()) if callable(check) else {}
    except DdgcBenchError:
        raise
    except Exception as exc:  # a plug-in's own check failing is still a configuration error
        raise InputError(f"method '{config.method}' with options {config.method_options}: its "
                         f"configuration check failed ({type(exc).__name__}: {exc}); fix the "
                         "--option values") from None
    return method, inputs


def _method(config: RunConfig):
    """The method of ``config`` in this process, built and checked once; raises (stopping the
    run) when its input files are not the ones the run was planned with."""
    key = _method_key(config)
    if _worker_cache.get("method_key") != key:
        method, inputs = configured_method(config)
        if config.method_inputs and inputs != config.method_inputs:
            changed = ", ".join(f"{role} sha256 {config.method_inputs.get(role, '-')[:12]} when the "
                                f"run started, {sha[:12]} now" for role, sha in inputs.items()
                                if config.method_inputs.get(role) != sha)
            raise InputError(f"method '{config.method}': an input file changed during the run "
                             f"({changed}); put the file back, or run into a new --out")
        _worker_cache.update(method=method, method_key=key)
    return _worker_cache["method"]


def _scene_objects(dataset, scene) -> Any:
    """The object set of ``dataset`` in this process (its ``objects()``: the stored meshes),
    after checking that it holds every object of ``scene`` (an object the dataset does not store,
    missing on a worker without the meshes imported on the client: the run's one-line error, not
    a failed target)."""
    import socket

    from ddgc_bench.data.manifest import set_difference

    name = dataset.config.object_set
    objset = dataset.objects()
    for oid in scene.object_ids:
        try:
            objset.get(oid)
        except DdgcBenchError:
            expected = getattr(dataset, "set_manifest", None)
            what = set_difference(objset.manifest(), expected) if expected else "another object library"
            raise DataError(f"scene {scene.index}: object {oid} of the dataset is not in object set "
                            f"'{name}' on {socket.gethostname()} ({what}); import the same objects on "
                            "every worker (`ddgc-bench objects import`, or one DDGC_BENCH_HOME on a "
                            "shared disk)") from None
    return objset


def _geometry(object_set, object_id: str):
    """The harness's geometry of ``object_id`` of ``object_set``, once per process and mesh."""
    from ddgc_bench.metrics.scene import object_geometry

    geo = _worker_cache.setdefault("geometry", {})
    rec = object_set.get(object_id)
    key = (object_id, rec.content_key)
    if key not in geo:
        geo[key] = object_geometry(rec.mesh(), rec.content_key)
    return geo[key]


def evaluate_target(config: RunConfig, dataset, scene, target: int) -> dict:
    """Run the method on one target and score it; failures are returned as records, not raised."""
    from ddgc_bench.methods.conformance import scene_input_from
    from ddgc_bench.methods.contract import MethodError, check_output
    from ddgc_bench.config import quality_config
    from ddgc_bench.runner.evaluate import score_grasps

    record: dict[str, Any] = {"scene": int(scene.index), "target": int(target), "level": int(scene.level),
                              "object_id": scene.object_ids[target],
                              "object_real": bool(scene.object_real[target]), "quality": config.quality}
    method = _method(config)  # outside the try: a configuration error stops the run, uncached
    objset = _scene_objects(dataset, scene)  # a missing object stops the run too
    try:
        geometry = [_geometry(objset, oid) for oid in scene.object_ids]
        inp = scene_input_from(scene, [g.mesh for g in geometry], target)
        ss = target_seed(config.seed, scene.index, target)
        timing_rng, main_rng = (np.random.default_rng(s) for s in ss.spawn(2))
        if _worker_cache.get("warm") != _worker_cache.get("method_key"):
            # once per process, untimed: model loading and JIT compilation are not sampling time
            method.sample(inp, 1, np.random.default_rng(0))
            _worker_cache["warm"] = _worker_cache.get("method_key")
        t0 = time.perf_counter()
        check_output(method.sample(inp, config.n_timing, timing_rng), config.n_timing, config.method)
        t1 = time.perf_counter()
        out = check_output(method.sample(inp, config.n_grasps, main_rng), config.n_grasps, config.method)
        t2 = time.perf_counter()
    except MethodError as exc:
        return {**record, "ok": False, "failure": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a method's bug is this target's failure, not the run's
        log.warning("method %s failed on scene %d target %d: %s", config.method, scene.index, target, exc)
        return {**record, "ok": False, "failure": f"{type(exc).__name__}: {exc}"}
    try:  # a grasp the harness cannot score fails alone (score_grasps); anything else, the target
        scores = score_grasps(inp, out, geometry, top_k=config.top_k, method=config.method,
                              quality=quality_config(config.quality, friction=config.friction),
                              rank_by="paper-code" if config.quality == "paper-code" else "epsilon")
    except Exception as exc:  # noqa: BLE001 - never the run
        log.warning("scoring failed on scene %d target %d: %s", scene.index, target, exc)
        return {**record, "ok": False, "failure": f"harness: {type(exc).__name__}: {exc}"}
    # the k best grasps as scored (final pose and DOFs), for renders and later inspection
    top = [{"world_T_hand": np.round(out.world_T_hand[i], 7).tolist(),
            "dofs": np.round(scores.dofs[i], 7).tolist(),
            "epsilon": float(scores.epsilon[i]), "score": float(scores.score[i]),
            "paper_code": None if not np.isfinite(scores.paper_code[i]) else float(scores.paper_code[i])}
           for i in scores.rank[:config.top_k]]
    return {**record, "ok": True, "time_n_timing_s": t1 - t0, "time_n_grasps_s": t2 - t1,
            "harness_s": time.perf_counter() - t2, "info": out.info, **scores.summary(),
            "top_grasps": top}


@dataclass(frozen=True)
class DatasetFacts:
    """What a target's evaluation needs of its dataset besides the scene (a worker without the
    dataset's files gets these): its configuration, its object-set manifest, its stored meshes'
    manifest entries, and on the worker their files (``mesh_data``, ``{sha256: bytes}``, sent
    once as a shared value)."""

    config: Any
    set_manifest: list
    meshes: dict = field(default_factory=dict)
    mesh_data: dict | None = None

    def objects(self):
        """The object set the scenes' geometry comes from, as ``Dataset.objects()``."""
        from ddgc_bench.data.meshes import dataset_objects

        return dataset_objects(self.config.object_set, self.meshes, None, self.mesh_data)

    @classmethod
    def of(cls, ds) -> DatasetFacts:
        """The facts of an open dataset ``ds``."""
        return cls(ds.config, list(ds.set_manifest), dict(ds.meshes))

    def on_worker(self, shared: dict | None) -> DatasetFacts:
        """These facts with the mesh files sent as the shared value :data:`MESHES_SHARED`."""
        from ddgc_bench.data.meshes import MESHES_SHARED

        return replace(self, mesh_data=(shared or {}).get(MESHES_SHARED))


@dataclass(frozen=True)
class RunShardJob:
    """One shard: a fixed list of targets of one dataset.

    scenes: None (the worker opens ``config.data``), or the scenes of the targets without their
    grasp labels, with ``dataset`` their dataset's :class:`DatasetFacts` (a worker that does not
    share the client's disk)."""

    index: int
    config: RunConfig
    targets: tuple[tuple[int, int], ...]
    scenes: tuple | None = None
    dataset: DatasetFacts | None = None


#: prefix of the shared values that carry a method's input files: ``input:<option>``
INPUT_PREFIX = "input:"


def execute_units(executor, work: Callable, todo: list, ship: Callable, input_files: dict[str, str],
                  data: str | os.PathLike, commit: Callable, doc: dict | None = None) -> int:
    """Run ``work(job, shared)`` for each job of ``todo`` on ``executor`` (serial when None) and
    ``commit(job, result)`` each result as it comes back -> the number committed. On workers
    without this machine's disk (``executor.shares_files`` False) the jobs go as ``ship(todo)``
    yields them (carrying what they read) and the method's input files and the dataset's meshes
    as shared bytes (:func:`shipped_values`). ``doc``: the job's document, which gets this
    call's :class:`~ddgc_bench.jobs.ledger.Sitting` (brought up to date before each commit
    saves it) when there is work to do."""
    from ddgc_bench.jobs.executors import SerialExecutor, executor_description

    sitting = (Sitting(doc.setdefault("sittings", []), executor_description(executor))
               if doc is not None and todo else None)
    executor = executor or SerialExecutor()
    now = 0
    with executor:
        jobs, shared = todo, None
        if todo and not getattr(executor, "shares_files", True):
            jobs = ship(todo)
            shared = shipped_values(input_files, data)
        for job, result in executor.run(work, jobs, shared=shared):
            if sitting is not None:
                sitting.tick(1)
            commit(job, result)
            now += 1
    return now


def shipped_values(input_files: dict[str, str], data: str | os.PathLike) -> dict:
    """The shared values of jobs on workers without this machine's disk: the method's input
    files ``{"input:<option>": (file name, bytes)}`` (``input_files``: ``{option: path}``) and
    the stored meshes of dataset ``data``, ``{MESHES_SHARED: {sha256: bytes}}`` where it has any."""
    from ddgc_bench.data.meshes import MESHES_SHARED, read_mesh_files
    from ddgc_bench.data.reader import open_dataset

    shared: dict = {f"{INPUT_PREFIX}{option}": (Path(path).name, Path(path).read_bytes())
                    for option, path in sorted(input_files.items())}
    with open_dataset(data) as ds:
        if ds.meshes:
            shared[MESHES_SHARED] = read_mesh_files(ds.path, ds.meshes)
    return shared


def method_input_files(method) -> dict[str, str]:
    """``{option: path}`` of the files the method reads (its optional ``input_files()`` hook)."""
    hook = getattr(method, "input_files", None)
    return {str(k): str(v) for k, v in (hook() if callable(hook) else {}).items()}


def _localised(config: RunConfig, shared: dict | None) -> RunConfig:
    """``config`` with each option whose file came as shared bytes pointing at this process's
    copy (``<tmp>/ddgc-bench-inputs/<sha256>/<name>``, written once, atomically)."""
    import tempfile

    from ddgc_bench.io import sha256_bytes, sha256_file

    files = {k[len(INPUT_PREFIX):]: v for k, v in (shared or {}).items() if k.startswith(INPUT_PREFIX)}
    if not files:
        return config
    options = dict(config.method_options)
    for option, (name, data) in sorted(files.items()):
        sha = sha256_bytes(data)
        path = Path(tempfile.gettempdir()) / "ddgc-bench-inputs" / sha / Path(name).name
        if not (path.is_file() and sha256_file(path) == sha):
            atomic_write_bytes(path, data)
        options[option] = str(path)
    return replace(config, method_options=options)


def run_shard(job: RunShardJob, shared: dict | None = None) -> list[dict]:
    """Evaluate every target of a shard (module level, so executors can pickle it). shared: the
    method's input files as ``{"input:<option>": (file name, bytes)}``, for workers without the
    client's disk."""
    from ddgc_bench.data.reader import open_dataset

    config = _localised(job.config, shared)
    if job.scenes is not None:
        by_index = {int(s.index): s for s in job.scenes}
        facts = job.dataset.on_worker(shared)
        return [evaluate_target(config, facts, by_index[i], k) for i, k in job.targets]
    records = []
    with open_dataset(config.data) as ds:
        for scene_index, target in job.targets:
            scene = ds.scene(scene_index, grasps=False)
            records.append(evaluate_target(config, ds, scene, target))
    return records


def _shipped_jobs(config: RunConfig, todo: list[RunShardJob]):
    """``todo`` with each job carrying its targets' scenes, read as the executor asks for them."""
    from ddgc_bench.data.reader import open_dataset

    with open_dataset(config.data) as ds:
        facts = DatasetFacts.of(ds)
        for job in todo:
            scenes = tuple(ds.scene(i, grasps=False) for i in sorted({i for i, _ in job.targets}))
            yield replace(job, scenes=scenes, dataset=facts)


# --------------------------------------------------------------------------- the run (parent)

def _shard_file(i: int) -> str:
    return f"targets-{i:05d}.json"


def _load_run(out: Path) -> dict | None:
    return read_document(out / RUN_FILE, RUN_SCHEMA, RUN_SCHEMA_VERSION, "run")


@dataclass
class RunSummary:
    """What a run did: shards done now and before, targets, failures, the output folder."""

    out: Path
    n_targets: int
    shards_total: int
    shards_done_before: int
    shards_done_now: int
    failures: list[dict]
    seconds: float


def run_benchmark(out: str | os.PathLike, config: RunConfig, executor=None,
                  on_shard: Callable[[int], None] | None = None,
                  on_planned: Callable[[int, int], None] | None = None,
                  retry_failed: bool = False) -> RunSummary:
    """Run (or resume) a benchmark into folder ``out``; see the module notes. ``on_planned(targets,
    done before)`` once the run is planned and its configuration checked (e.g. to start a progress
    bar); ``on_shard(targets)`` after each shard written. ``retry_failed``: finished shards that
    hold a failed target are run again (a failure from a passing cause: memory, a killed
    worker), the others kept.

    Before anything is scored the dataset is verified (DataError naming a corrupt or foreign
    shard or an edited manifest, and the command that repairs it), and ``out`` is locked for
    the call (LockError when another process writes it).
    """
    from ddgc_bench.data.verify import require_intact
    from ddgc_bench.lock import folder_lock
    from ddgc_bench.methods import load_method_class

    config.check()
    load_method_class(config.method)  # unknown method -> did-you-mean before any work
    require_intact(config.data)
    with folder_lock(out, "run"):
        return _run_benchmark(out, config, executor, on_shard, on_planned, retry_failed)


def _run_benchmark(out: str | os.PathLike, config: RunConfig, executor=None,
                   on_shard: Callable[[int], None] | None = None,
                   on_planned: Callable[[int, int], None] | None = None,
                   retry_failed: bool = False) -> RunSummary:
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.runner.dataset_ref import dataset_record, follow_dataset

    out = Path(out)
    t_start = time.perf_counter()
    with open_dataset(config.data) as ds:
        targets = plan_targets(ds, config.limit, config.scenes_per_level)
        dataset_info = dataset_record(ds, config.data)
    if not targets:
        raise DataError(f"{config.data}: the dataset holds no scenes yet; run `ddgc-bench gen` first")
    config, method_config, input_files = _configure(config)
    per = config.targets_per_shard
    shards = [{"index": i, "file": _shard_file(i), "targets": [list(t) for t in targets[s:s + per]],
               "sha256": None} for i, s in enumerate(range(0, len(targets), per))]
    doc = _load_run(out)
    if doc is not None:
        wanted = json.loads(json.dumps(config.key()))
        follow_dataset(out, doc, wanted, dataset_info, lambda: record_placements(out, doc["shards"]))
        if doc["config"] != wanted:
            raise _other_configuration(out, doc["config"], wanted)
        adopt_finished(out, shards, doc["shards"], "index", RUN_FILE)
        if retry_failed:
            _forget_failed(out, shards)
    else:
        check_writable(out)
        doc = new_document(RUN_SCHEMA, RUN_SCHEMA_VERSION, config.key(), dataset_info, method_config,
                           config.quality, config.friction)
    doc.setdefault("quality", _quality_doc(config.quality, config.friction))
    doc["shards"] = shards

    def write_doc() -> None:
        atomic_write_text(out / RUN_FILE, json.dumps(doc, indent=1, sort_keys=True))

    write_doc()
    before = sum(1 for s in shards if s["sha256"])
    if on_planned:
        on_planned(len(targets), sum(len(s["targets"]) for s in shards if s["sha256"]))
    todo = [RunShardJob(s["index"], config, tuple(map(tuple, s["targets"]))) for s in shards if not s["sha256"]]

    def commit(job: RunShardJob, records: list[dict]) -> None:
        data = json.dumps({"shard": job.index, "records": records}, sort_keys=True).encode("utf-8")
        commit_unit(out / _shard_file(job.index), data, shards[job.index], write_doc, atomic_write_bytes)
        if on_shard:
            on_shard(len(job.targets))

    now = execute_units(executor, run_shard, todo, lambda t: _shipped_jobs(config, t), input_files,
                        config.data, commit, doc=doc)
    records = load_records(out)
    failures = [r for r in records if not r["ok"]]
    return RunSummary(out, len(targets), len(shards), before, now, failures, time.perf_counter() - t_start)


def _forget_failed(out: Path, shards: list[dict]) -> None:
    """Mark the finished shards of ``shards`` that hold a failed target as unfinished (their
    files stay until the new ones replace them)."""
    for s in shards:
        if s["sha256"]:
            failed = [r for r in json.loads((out / s["file"]).read_bytes())["records"] if not r["ok"]]
            if failed:
                log.info("%s: %d failed target(s); running the shard again", out / s["file"], len(failed))
                s["sha256"] = None


def record_placements(out: str | os.PathLike, shards: list[dict],
                      verified: bool = False) -> list[tuple[int, int, str]]:
    """``(scene, target, object id)`` of every target record in the intact finished shards
    ``shards`` (``run.json``'s list) of run folder ``out``: what a resume on a moved dataset
    checks the dataset against. ``verified``: the caller has checked the shards' sha256."""
    from ddgc_bench.jobs.ledger import unit_problem

    out = Path(out)
    found = []
    for s in shards:
        if s.get("sha256") and (verified or unit_problem(out / s["file"], s["sha256"], RUN_FILE) is None):
            found += [(r["scene"], r["target"], r["object_id"])
                      for r in json.loads((out / s["file"]).read_bytes())["records"]]
    return found


def new_document(schema: str, version: int, key: dict, dataset_info: dict, method_config: dict,
                 quality: str, friction: float | None = None) -> dict:
    """A new results folder's document (``run.json``, ``clear.json``): schema, the configuration
    key, provenance (time, git commit, package versions), the dataset, the method's config and
    the quality it is scored with (at contact friction ``friction``; None: the harness's). The
    job adds its list of units."""
    from ddgc_bench.data.manifest import git_commit, now_iso

    return {"schema": schema, "schema_version": version, "config": key, "created": now_iso(),
            "git_commit": git_commit(), "versions": package_versions(), "dataset": dataset_info,
            "method_config": method_config, "quality": _quality_doc(quality, friction)}


def _quality_doc(name: str, friction: float | None = None) -> dict:
    """``run.json``'s ``quality``: the run's quality, the ε conventions (``epsilon.mu``: the
    contacts' friction) and the paper-code constants its records were scored with."""
    from ddgc_bench.config import DEFAULT_PAPER_CODE, quality_config

    return {"name": name, "epsilon": asdict(quality_config(name, friction=friction)),
            "paper_code": asdict(DEFAULT_PAPER_CODE)}


def _configure(config: RunConfig) -> tuple[RunConfig, dict, dict[str, str]]:
    """Check the method's configuration before any shard runs (see :func:`configured_method`):
    ``(config with its method_inputs, the method's config_dict, {option: path} of its input
    files)``. The checked method is kept for this process's own shards."""
    method, inputs = configured_method(config)
    config = replace(config, method_inputs=inputs)
    _worker_cache.update(method=method, method_key=_method_key(config))
    return config, method.config_dict(), method_input_files(method)


def _other_configuration(out: Path, there: dict, now: dict) -> InputError:
    """The error for resuming ``out`` with another run key. A changed input file (the
    checkpoint rewritten at the same path) is named as such: its results are kept, not mixed
    with new ones; the user picks a new --out for the new file or deletes the folder to redo it."""
    diff = [k for k in sorted(set(there) | set(now)) if there.get(k) != now.get(k)]
    if diff == ["method_inputs"]:
        old, new = there.get("method_inputs") or {}, now.get("method_inputs") or {}
        changed = ", ".join(f"{role}: sha256 {old.get(role, 'not recorded')[:12]} there, {sha[:12]} now"
                            for role, sha in sorted(new.items()) if old.get(role) != sha)
        why = "the file at that path changed" if old else "made before input files were recorded"
        return InputError(f"{out}: holds results of other method input files ({changed}: {why}); "
                          "choose another --out for the new file, or delete the folder to redo the "
                          "run with it")
    return InputError(f"{out}: holds a run with another configuration ({key_changes(there, now, ('method_inputs',))}); "
                      "choose another --out or delete the folder")


def key_changes(there: dict, now: dict, leave_out: tuple[str, ...] = ()) -> str:
    """``"k: A there, B now, ..."`` for each field of two results-folder keys that differs (an
    absent field shown as its :data:`KEY_DEFAULTS` value), those in ``leave_out`` left out."""
    diff = [k for k in sorted(set(there) | set(now)) if there.get(k) != now.get(k) and k not in leave_out]
    return ", ".join(f"{k}: {there.get(k, KEY_DEFAULTS.get(k))!r} there, {now.get(k, KEY_DEFAULTS.get(k))!r} now"
                     for k in diff)


def load_run(out: str | os.PathLike) -> dict:
    """The ``run.json`` of a run folder (DataError when it is not one)."""
    doc = _load_run(Path(out))
    if doc is None:
        raise DataError(f"{out}: no {RUN_FILE}; not a ddgc-bench run folder")
    return doc


def load_records(out: str | os.PathLike) -> list[dict]:
    """All finished target records of a run, in target order."""
    units = read_units(Path(out), load_run(out)["shards"], "rerun the same `ddgc-bench run` to redo it")
    return [r for data in units for r in json.loads(data)["records"]]


def aggregate(records: list[dict]) -> dict:
    """Mean figures over the successful targets (the Table I quantities)."""
    ok = [r for r in records if r["ok"]]
    if not ok:
        return {"targets": len(records), "ok": 0, "failures": len(records)}

    def mean(key):
        return float(np.mean([r[key] for r in ok]))

    # a target without a usable grasp has no top-k interpenetration (runner.evaluate, step 6)
    pen = [r["top_k_interpenetration_cm3"] for r in ok if r.get("top_k_interpenetration_cm3") is not None]

    with_pc = [r["top_k_paper_code"] for r in ok if "top_k_paper_code" in r]
    return {"targets": len(records), "ok": len(ok), "failures": len(records) - len(ok),
            "top_k_epsilon": mean("top_k_epsilon"),
            **({"top_k_paper_code": float(np.mean(with_pc))} if with_pc else {}),
            "top_k_interpenetration_cm3": float(np.mean(pen)) if pen else None,
            "interpenetration_targets": len(pen),
            "time_n_timing_s": mean("time_n_timing_s"), "time_n_grasps_s": mean("time_n_grasps_s"),
            "fraction_collision_free": mean("fraction_collision_free"),
            "fraction_below_table": mean("fraction_below_table")}
