"""``ddgc-bench score``: grasps from a file scored against a dataset by the harness of ``run``.

The grasps of each target (the file's rows with that scene and target, in file order) go through
exactly what ``run`` does with a method's return value: the output check
(:func:`~ddgc_bench.methods.contract.check_output`: shapes, rigid poses, DOFs within the hand's
limits), then :func:`~ddgc_bench.runner.evaluate.score_grasps` (closing, collision rejection, ε
of ``--quality``, ranking, top-k), and the same target record. The results folder is a run folder
(``run.json`` of schema ``ddgc-bench-run`` and ``targets-<i>.json`` shards, committed through
:mod:`ddgc_bench.jobs.ledger`), so ``ddgc-bench report`` reads it beside runs. Its method is
``file:<name>``; its configuration key holds the grasps file's path and sha256, so another
file's content is never mixed into the folder (a rerun keeps finished shards, a changed file is
refused). What a file cannot say stays empty: the method's timings are None (the report shows
"—"), ``info`` is ``{}``; a record adds ``file_rows`` (the file's row of each grasp, in the
record's grasp order) and ``method_score`` where the file gives scores.

Only the targets the file names are scored; every row is checked against the dataset before
anything is scored or written (a scene or target not in the dataset, an object id not in its
scene, a non-rigid pose, a DOF outside the limits: one line naming the file and row).
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ddgc_bench.config import DEFAULT_QUALITY
from ddgc_bench.errors import DataError, InputError
from ddgc_bench.runner.grasp_files import GraspTable, read_grasp_file

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ScoreConfig:
    """What a scored folder is a function of (a change needs a new output folder)."""

    name: str
    data: str
    grasps_file: str
    grasps_sha256: str
    closing: str = "open"
    top_k: int = 10
    quality: str = "exact"
    targets_per_shard: int = 4
    #: μ of the hand–object contacts in ε (``--friction``; see ``RunConfig.friction``)
    friction: float = DEFAULT_QUALITY.mu

    @property
    def method(self) -> str:
        return f"file:{self.name}"

    def check(self) -> None:
        from ddgc_bench.config import quality_config

        quality_config(self.quality, friction=self.friction)
        if self.top_k < 1:
            raise InputError(f"--top-k {self.top_k}: must be at least 1")
        if self.targets_per_shard < 1:
            raise InputError(f"--targets-per-shard {self.targets_per_shard}: must be at least 1")
        if not self.name or any(c in self.name for c in "/\\ "):
            raise InputError(f"--name {self.name!r}: give a short name without spaces or slashes")

    def key(self, n_grasps: int) -> dict:
        """``run.json``'s ``config``: the run keys the report reads (``method``, ``data``,
        ``n_grasps`` = the most grasps of one target, ``seed`` 0: nothing is drawn,
        ``top_k``, ``targets_per_shard``, ``quality``; ``friction`` where not the harness's, as
        in ``RunConfig.key``) and the file's identity."""
        return {"method": self.method, "data": self.data, "grasps_file": self.grasps_file,
                "grasps_sha256": self.grasps_sha256, "closing": self.closing, "n_grasps": int(n_grasps),
                "seed": 0, "top_k": self.top_k, "targets_per_shard": self.targets_per_shard,
                "quality": self.quality, "method_options": {},
                **({} if self.friction == DEFAULT_QUALITY.mu else {"friction": self.friction})}


@dataclass(frozen=True)
class TargetGrasps:
    """One target's grasps from the file: rows ``(m,)``, poses ``(m, 4, 4)``, DOFs ``(m, D)``."""

    scene: int
    target: int
    rows: tuple[int, ...]
    world_T_hand: np.ndarray
    dofs: np.ndarray
    score: np.ndarray | None = None


def plan_scoring(table: GraspTable, dataset, closing: str, method: str, hand=None) -> list[TargetGrasps]:
    """The file's rows grouped by target, targets in dataset order, every row checked against
    ``dataset`` and by the output check for ``hand`` (default the BH8-280; see the module
    notes); InputError naming the row."""
    from ddgc_bench.data.manifest import scene_level
    from ddgc_bench.methods.contract import MethodError, MethodOutput, _hand, check_output

    hand = _hand(hand)

    available = set(dataset.indices)
    targets = np.full(len(table), -1, dtype=np.int64)
    ids_of: dict[int, list[str]] = {}
    for r, s in enumerate(table.scene.tolist()):
        if s not in available:
            span = f"scenes {min(available)}..{max(available)}" if available else "no scenes"
            raise InputError(f"{table.path} row {r}: scene {s} is not in the dataset {dataset.path} "
                             f"(it holds {span}); give the dataset the grasps were made for")
        level = scene_level(dataset.config, s)
        if table.target is not None:
            t = int(table.target[r])
            if t >= level:
                raise InputError(f"{table.path} row {r}: scene {s} has {level} object(s), target {t} is not "
                                 f"one of them (targets are 0..{level - 1})")
        else:
            if s not in ids_of:
                ids_of[s] = list(dataset.scene(s, images=False, grasps=False).object_ids)
            ids = ids_of[s]
            oid = str(table.object_id[r])
            if ids.count(oid) != 1:
                why = "is not in it" if oid not in ids else "is in it more than once; give target indices"
                raise InputError(f"{table.path} row {r}: object {oid!r} {why} (scene {s} holds "
                                 f"{', '.join(ids)})")
            t = ids.index(oid)
        targets[r] = t
    try:
        check_output(MethodOutput(table.world_T_hand, table.dofs, closing), len(table), method, hand=hand)
    except MethodError as exc:
        raise InputError(f"{table.path} row {_first_bad_row(table, hand)}: {exc}") from None
    groups: dict[tuple[int, int], list[int]] = {}
    for r, key in enumerate(zip(table.scene.tolist(), targets.tolist())):
        groups.setdefault(key, []).append(r)
    order = {s: i for i, s in enumerate(dataset.indices)}
    return [TargetGrasps(s, t, tuple(rows), table.world_T_hand[rows], table.dofs[rows],
                         None if table.score is None else table.score[rows])
            for (s, t), rows in sorted(groups.items(), key=lambda kv: (order[kv[0][0]], kv[0][1]))]


def _first_bad_row(table: GraspTable, hand) -> int:
    """The first row that the output check refuses (non-finite, non-rigid, DOFs off limits)."""
    from ddgc_bench.config import DOF_LIMIT_SLACK
    from ddgc_bench.geometry.se3 import is_rigid

    T, d = table.world_T_hand, table.dofs
    bad = ~(np.isfinite(T).all(axis=(1, 2)) & np.isfinite(d).all(axis=1))
    bad |= ~is_rigid(np.nan_to_num(T))
    bad |= ((d < hand.dof_lower - DOF_LIMIT_SLACK) | (d > hand.dof_upper + DOF_LIMIT_SLACK)).any(axis=1)
    return int(np.argmax(bad)) if bad.any() else 0


# --------------------------------------------------------------------------- one shard (worker)

@dataclass(frozen=True)
class ScoreShardJob:
    """One shard: the grasps of a fixed list of targets of one dataset."""

    index: int
    config: ScoreConfig
    targets: tuple[TargetGrasps, ...]


def score_target(config: ScoreConfig, dataset, scene, item: TargetGrasps) -> dict:
    """Score one target's grasps from the file; the record ``run``'s
    :func:`~ddgc_bench.runner.run.evaluate_target` writes (timings None, ``info`` empty) plus
    ``file_rows`` and, where given, ``method_score``. A harness failure is the target's record."""
    from ddgc_bench.config import quality_config
    from ddgc_bench.methods.conformance import scene_input_from
    from ddgc_bench.methods.contract import MethodOutput, check_output
    from ddgc_bench.runner.evaluate import score_grasps
    from ddgc_bench.runner.run import _geometry

    target = item.target
    record: dict[str, Any] = {"scene": int(scene.index), "target": int(target), "level": int(scene.level),
                              "object_id": scene.object_ids[target],
                              "object_real": bool(scene.object_real[target]), "quality": config.quality,
                              "file_rows": list(item.rows)}
    if item.score is not None:
        record["method_score"] = [float(v) for v in item.score]
    out = check_output(MethodOutput(item.world_T_hand, item.dofs, config.closing), len(item.rows), config.method)
    t0 = time.perf_counter()
    try:
        objset = dataset.objects()
        geometry = [_geometry(objset, oid) for oid in scene.object_ids]
        inp = scene_input_from(scene, [g.mesh for g in geometry], target)
        scores = score_grasps(inp, out, geometry, top_k=config.top_k, method=config.method,
                              quality=quality_config(config.quality, friction=config.friction),
                              rank_by="paper-code" if config.quality == "paper-code" else "epsilon")
    except Exception as exc:  # noqa: BLE001 - one target, never the whole scoring
        log.warning("scoring failed on scene %d target %d: %s", scene.index, target, exc)
        return {**record, "ok": False, "failure": f"harness: {type(exc).__name__}: {exc}"}
    # as run's evaluate_target: the k best grasps as scored (final pose and DOFs)
    top = [{"world_T_hand": np.round(out.world_T_hand[i], 7).tolist(),
            "dofs": np.round(scores.dofs[i], 7).tolist(),
            "epsilon": float(scores.epsilon[i]), "score": float(scores.score[i]),
            "paper_code": None if not np.isfinite(scores.paper_code[i]) else float(scores.paper_code[i])}
           for i in scores.rank[:config.top_k]]
    return {**record, "ok": True, "time_n_timing_s": None, "time_n_grasps_s": None,
            "harness_s": time.perf_counter() - t0, "info": {}, **scores.summary(), "top_grasps": top}


def _unshippable(todo: list) -> list:
    """``score``'s jobs name the dataset and grasps file by path: they run on workers that share
    this machine's disk only (``--workers``), never shipped to a cluster."""
    raise InputError("score runs in this process or on local --workers only, which read the dataset "
                     "and the grasps file from this machine's disk")


def score_shard(job: ScoreShardJob) -> list[dict]:
    """Score every target of a shard (module level, so executors can pickle it)."""
    from ddgc_bench.data.reader import open_dataset

    with open_dataset(job.config.data) as ds:
        return [score_target(job.config, ds, ds.scene(item.scene, images=False, grasps=False), item)
                for item in job.targets]


# --------------------------------------------------------------------------- the folder (parent)

@dataclass
class ScoreSummary:
    """What a scoring did: targets, shards done now and before, failures, grasps, the folder."""

    out: Path
    n_targets: int
    n_grasps: int
    shards_total: int
    shards_done_before: int
    shards_done_now: int
    failures: list[dict]
    seconds: float
    dataset_targets: int


def score_file(out: str | os.PathLike, grasps: str | os.PathLike, data: str | os.PathLike, *,
               name: str | None = None, closing: str | None = None, top_k: int = 10,
               quality: str = "exact", targets_per_shard: int = 4, executor=None,
               on_planned: Callable[[int, int], None] | None = None,
               on_shard: Callable[[int], None] | None = None,
               friction: float = DEFAULT_QUALITY.mu) -> ScoreSummary:
    """Score the grasps file ``grasps`` against dataset ``data`` into folder ``out`` (resumable;
    see the module notes). ``name``: the method is ``file:<name>`` (default the file's stem);
    ``closing``: overrides nothing, it must agree with the file's where both give one (default
    the file's, else ``open``); ``friction``: the contacts' μ in ε. The dataset is verified first
    and ``out`` locked for the call."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.data.verify import require_intact
    from ddgc_bench.io import sha256_file
    from ddgc_bench.lock import folder_lock
    from ddgc_bench.runner.dataset_ref import dataset_path

    grasps, data = Path(grasps), Path(data)
    table = read_grasp_file(grasps)
    if closing is not None and table.closing is not None and closing != table.closing:
        raise InputError(f"{grasps}: the file says closing {table.closing!r}, --closing says {closing!r}; "
                         "give one of the two")
    config = ScoreConfig(name=name or grasps.stem, data=dataset_path(data), grasps_file=str(grasps.resolve()),
                         grasps_sha256=sha256_file(grasps), closing=closing or table.closing or "open",
                         top_k=top_k, quality=quality, targets_per_shard=targets_per_shard,
                         friction=float(friction))
    config.check()
    require_intact(config.data)
    with open_dataset(config.data) as ds:
        items = plan_scoring(table, ds, config.closing, config.method)
        from ddgc_bench.data.manifest import scene_level
        from ddgc_bench.runner.dataset_ref import dataset_record

        dataset_info = dataset_record(ds, config.data)

        dataset_targets = sum(scene_level(ds.config, i) for i in ds.indices)
    with folder_lock(out, "score"):
        return _score(Path(out), config, items, dataset_info, dataset_targets, executor, on_planned, on_shard)


def _score(out: Path, config: ScoreConfig, items: list[TargetGrasps], dataset_info: dict,
           dataset_targets: int, executor, on_planned, on_shard) -> ScoreSummary:
    from ddgc_bench.io import atomic_write_bytes, atomic_write_text, check_writable
    from ddgc_bench.jobs.ledger import adopt_finished, commit_unit
    from ddgc_bench.runner.dataset_ref import follow_dataset
    from ddgc_bench.runner.run import (RUN_FILE, RUN_SCHEMA, RUN_SCHEMA_VERSION, execute_units, key_changes,
                                       load_records, load_run, new_document, record_placements)

    t_start = time.perf_counter()
    per = config.targets_per_shard
    key = config.key(max(len(it.rows) for it in items))
    shards = [{"index": i, "file": f"targets-{i:05d}.json", "sha256": None,
               "targets": [[it.scene, it.target] for it in items[s:s + per]]}
              for i, s in enumerate(range(0, len(items), per))]
    if (out / RUN_FILE).exists():
        doc = load_run(out)
        as_stored = json.loads(json.dumps(key))  # tuples as lists, as the document holds them
        follow_dataset(out, doc, as_stored, dataset_info, lambda: record_placements(out, doc["shards"]))
        if doc["config"] != as_stored:
            raise InputError(f"{out}: holds results of another configuration ({key_changes(doc['config'], key)}); "
                             "choose another --out or delete the folder")
        adopt_finished(out, shards, doc["shards"], "index", RUN_FILE, redo="scored again")
    else:
        check_writable(out)
        doc = new_document(RUN_SCHEMA, RUN_SCHEMA_VERSION, key, dataset_info,
                           {"source": "file", "format": Path(config.grasps_file).suffix}, config.quality,
                           config.friction)
    doc["shards"] = shards

    def write_doc() -> None:
        atomic_write_text(out / RUN_FILE, json.dumps(doc, indent=1, sort_keys=True))

    write_doc()
    before = sum(1 for s in shards if s["sha256"])
    if on_planned:
        on_planned(len(items), sum(len(s["targets"]) for s in shards if s["sha256"]))
    todo = [ScoreShardJob(s["index"], config, tuple(items[s["index"] * per:(s["index"] + 1) * per]))
            for s in shards if not s["sha256"]]

    def commit(job: ScoreShardJob, records: list[dict]) -> None:
        data = json.dumps({"shard": job.index, "records": records}, sort_keys=True).encode("utf-8")
        commit_unit(out / shards[job.index]["file"], data, shards[job.index], write_doc, atomic_write_bytes)
        if on_shard:
            on_shard(len(job.targets))

    now = execute_units(executor, score_shard, todo, _unshippable, {}, config.data, commit, doc=doc)
    records = load_records(out)
    if not records:
        raise DataError(f"{out}: no target was scored")
    return ScoreSummary(out, len(items), sum(len(it.rows) for it in items), len(shards), before, now,
                        [r for r in records if not r["ok"]], time.perf_counter() - t_start, dataset_targets)


def summarise_records(records: list[dict]) -> dict:
    """Means over the scored targets (the figures ``score`` prints): ``targets``, ``ok``,
    ``top_k_epsilon``, ``top_k_paper_code``, ``top_k_interpenetration_cm3`` (over targets with
    a usable grasp), ``fraction_collision_free``, ``fraction_below_table``."""
    ok = [r for r in records if r["ok"]]
    out: dict[str, Any] = {"targets": len(records), "ok": len(ok)}
    for key in ("top_k_epsilon", "top_k_paper_code", "top_k_interpenetration_cm3",
                "fraction_collision_free", "fraction_below_table"):
        vals = [r[key] for r in ok if r.get(key) is not None]
        out[key] = float(np.mean(vals)) if vals else None
    return out
