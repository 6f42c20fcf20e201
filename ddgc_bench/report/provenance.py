"""What stands behind every number: the exact commands, seeds, versions, commits, and objects."""

from __future__ import annotations

import json
import shlex
from collections import Counter
from pathlib import Path

from ddgc_bench.config import DEFAULT_QUALITY
from ddgc_bench.report.tables import RunResult, folder_friction
from ddgc_bench.runner.dataset_ref import shown_path


def friction_argv(config: dict, option: str = "--friction") -> list[str]:
    """``["--friction", "0.5"]`` for a folder or dataset configuration at another μ than the
    harness's, else ``[]`` (the command's default)."""
    mu = folder_friction(config)
    return [option, f"{mu:g}"] if mu != DEFAULT_QUALITY.mu else []


def _q(*parts) -> str:
    return " ".join(shlex.quote(str(p)) for p in parts)


def run_command(r: RunResult) -> str:
    """The ``ddgc-bench run`` command that makes (or resumes) this run folder exactly; for a
    folder made by ``ddgc-bench score`` (its config names a grasps file), that command."""
    c = r.config
    if c.get("grasps_file"):
        argv = ["ddgc-bench", "score", "--data", c["data"], "--grasps", c["grasps_file"],
                "--name", c["method"].removeprefix("file:"), "--top-k", c["top_k"],
                "--targets-per-shard", c["targets_per_shard"]]
        argv += ["--quality", c["quality"]] if c.get("quality", "exact") != "exact" else []
        argv += ["--closing", c["closing"]] if c.get("closing", "open") != "open" else []
        return _q(*argv, *friction_argv(c), "--out", r.path)
    argv = ["ddgc-bench", "run", "--method", c["method"], "--data", c["data"], "--grasps", c["n_grasps"],
            "--seed", c["seed"], "--top-k", c["top_k"], "--targets-per-shard", c["targets_per_shard"]]
    if c.get("limit"):
        argv += ["--limit", c["limit"]]
    if c.get("scenes_per_level"):
        argv += ["--scenes-per-level", c["scenes_per_level"]]
    if c.get("quality", "exact") != "exact":
        argv += ["--quality", c["quality"]]
    argv += friction_argv(c)
    for k, v in sorted((c.get("method_options") or {}).items()):
        argv += ["--option", f"{k}={v if isinstance(v, str) else json.dumps(v)}"]
    argv += ["--out", r.path]
    return _q(*argv)


def command_note(r: RunResult) -> str | None:
    """What the command cannot say: settings only the library sets."""
    n = r.config.get("n_timing", 10)
    if r.config.get("grasps_file"):
        return (f"grasps scored from a file (sha256 {str(r.config.get('grasps_sha256'))[:12]}); no "
                "method ran, so there are no sampling times")
    if n != 10:
        return (f"timed with {n} grasps (RunConfig.n_timing, set through the library; the CLI "
                "always times 10), so the command above does not resume this folder")
    return None


def gen_command(dataset_path: str) -> tuple[str | None, dict | None]:
    """The ``ddgc-bench gen`` command and config of a dataset, from its manifest (None, None when
    the dataset is not there any more)."""
    from ddgc_bench.data.schema import MANIFEST_FILE

    path = Path(dataset_path) / MANIFEST_FILE
    try:
        config = json.loads(path.read_text())["config"]
    except (OSError, ValueError, KeyError):
        return None, None
    argv = ["ddgc-bench", "gen", "--set", config["object_set"], "--levels",
            ",".join(str(k) for k in config["levels"]), "--scenes-per-level", config["scenes_per_level"],
            "--seed", config["seed"], "--image-size", config["image_size"],
            "--scenes-per-shard", config["scenes_per_shard"]]
    if not config.get("grasps", True):
        argv.append("--no-grasps")
    argv += friction_argv(config)
    renderer = (config.get("scene") or {}).get("renderer")
    if renderer:
        argv += ["--renderer", renderer]
    argv += ["--out", shown_path(dataset_path)]
    return _q(*argv), config


def wall_time(sittings: list[dict] | None, finished: int | None = None) -> dict:
    """What a job folder records of its invocations (:class:`~ddgc_bench.jobs.ledger.Sitting`):
    ``{"seconds": their wall seconds added up (None: none recorded, a folder made before they
    were), "sittings": how many, "on": where they ran, each once, "units": the units they made
    (at most ``finished``, the folder's finished units), "finished"}``; ``units < finished``
    where some were made before sittings were recorded."""
    items = [e for e in sittings or [] if isinstance(e, dict) and isinstance(e.get("seconds"), (int, float))]
    units = sum(int(e.get("units") or 0) for e in items)
    return {"seconds": float(sum(e["seconds"] for e in items)) if items else None, "sittings": len(items),
            "on": list(dict.fromkeys(str(e.get("on", "?")) for e in items)),
            "units": units if finished is None else min(units, finished), "finished": finished}


def dataset_wall_time(dataset_path: str) -> dict:
    """:func:`wall_time` of the ``gen`` sittings a dataset's manifest records."""
    from ddgc_bench.data.schema import MANIFEST_FILE

    try:
        doc = json.loads((Path(dataset_path) / MANIFEST_FILE).read_text())
        sittings, finished = doc.get("sittings"), sum(1 for e in doc["shards"] if e.get("sha256"))
    except (OSError, ValueError, AttributeError, KeyError, TypeError):
        sittings, finished = None, None
    return wall_time(sittings, finished)


def compute_time(records: list[dict]) -> dict:
    """Seconds the finished targets' work took, added up over the targets whatever ran them in
    parallel: ``method`` (its timed requests), ``scoring`` (the harness), and ``targets``."""
    ok = [rec for rec in records if rec.get("ok")]
    method = sum(float(rec.get("time_n_timing_s") or 0.0) + float(rec.get("time_n_grasps_s") or 0.0) for rec in ok)
    return {"method": method, "scoring": sum(float(rec.get("harness_s") or 0.0) for rec in ok), "targets": len(ok)}


def objects_used(r: RunResult) -> dict:
    """Real meshes vs stand-ins, in the dataset's object set and among the run's targets."""
    manifest = r.doc["dataset"].get("object_set_manifest") or []
    real = sum(1 for o in manifest if o.get("real"))
    targets = Counter(bool(rec.get("object_real")) for rec in r.records)
    distinct = {rec["object_id"] for rec in r.records}
    stands_in = Counter(str(o.get("stands_in_for")).split(":")[0] for o in manifest
                        if not o.get("real") and o.get("stands_in_for"))
    return {"set": r.object_set, "set_objects": len(manifest), "set_real": real,
            "set_stand_in": len(manifest) - real, "stand_ins_for": dict(stands_in),
            "targets_real": targets[True], "targets_stand_in": targets[False],
            "distinct_target_objects": len(distinct)}


def run_provenance(r: RunResult) -> dict:
    """Everything a reader needs to redo one run folder."""
    gen, gen_config = gen_command(r.dataset_path)
    c = r.config
    return {"path": str(r.path), "method": r.method, "label": r.label, "object_set": r.object_set,
            "command": run_command(r), "command_note": command_note(r),
            "seed": c["seed"], "n_grasps": c["n_grasps"], "quality": r.quality, "friction": r.friction,
            "n_timing": c.get("n_timing", 10), "top_k": c["top_k"], "limit": c.get("limit"),
            "scenes_per_level": c.get("scenes_per_level"),
            "method_options": c.get("method_options") or {}, "method_config": r.doc.get("method_config"),
            "created": r.doc.get("created"), "git_commit": r.doc.get("git_commit"),
            "versions": r.doc.get("versions", {}),
            "shards_finished": r.shards_finished, "shards_total": r.shards_total,
            "complete": r.shards_finished == r.shards_total,
            "targets": len(r.records), "failures": sum(1 for rec in r.records if not rec["ok"]),
            "scenes": len({rec["scene"] for rec in r.records}),
            "dataset": {"path": shown_path(r.dataset_path), "scenes": r.doc["dataset"].get("scenes"),
                        "gen_command": gen, "seed": gen_config["seed"] if gen_config else None,
                        "friction": (folder_friction(gen_config)  # the μ of its grasp labels
                                     if gen_config and gen_config.get("grasps", True) else None),
                        "levels": gen_config["levels"] if gen_config else None,
                        "scenes_per_level": gen_config["scenes_per_level"] if gen_config else None},
            "objects": objects_used(r),
            "time": {"wall": wall_time(r.doc.get("sittings"), r.shards_finished),
                     "compute": compute_time(r.records),
                     "gen_wall": dataset_wall_time(r.dataset_path)}}
