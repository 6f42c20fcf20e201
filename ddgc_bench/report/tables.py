"""Run results → the report's numbers: cells of method × object set, with seeded bootstrap CIs.

A *cell* pools the scored targets of every run of one method configuration on one object set.
Each figure is the mean over those targets (failed targets are counted and shown, not averaged),
with a percentile bootstrap confidence interval over targets. Fractions of grasps (collision-free,
below the table, force closure) are over all returned grasps: per-target fractions weighted by
the grasps each target returned, resampled by target. A method or set without results is a cell
with status ``"not run"`` and no numbers, never zeros.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddgc_bench.config import DEFAULT_QUALITY
from ddgc_bench.errors import InputError
from ddgc_bench.report.paper import PAPER_METHODS, PAPER_SETS, TABLE1_ROWS

#: per-target means reported per cell (Table I rows, then the time for all N grasps)
MEAN_KEYS = (*TABLE1_ROWS, "time_n_grasps_s")
#: per-target means of the paper code's value, over the targets that have it (runs made before
#: it existed do not): shown beside the ε rows, never pooled into them
COMPAT_KEYS = ("top_k_paper_code",)
#: per-target fractions of returned grasps
FRACTION_KEYS = ("fraction_collision_free", "fraction_below_table", "fraction_force_closure")
#: finger-spread histogram bins, degrees (the paper's 18° bins, over the BH8-280's 0–180°)
SPREAD_BIN_EDGES_DEG = tuple(range(0, 181, 18))
NOT_RUN = "not run"


class ResultFolder:
    """What run and clear folders share: their document (``doc``) and its configuration."""

    doc: dict

    @property
    def config(self) -> dict:
        return self.doc["config"]

    @property
    def method(self) -> str:
        return self.config["method"]

    @property
    def label(self) -> str:
        return method_label(self.config)

    @property
    def quality(self) -> str:
        """The ``--quality`` (folders made before the option existed: ``"exact"``)."""
        return str(self.config.get("quality", "exact"))

    @property
    def friction(self) -> float:
        """The contacts' μ in ε (``--friction``; folders made at the harness's μ, or before the
        option existed, do not record it)."""
        return folder_friction(self.config)

    @property
    def object_set(self) -> str:
        return str(self.doc["dataset"]["object_set"])

    @property
    def dataset_path(self) -> str:
        """Where the folder's dataset is: the path it records, or, where nothing is there any
        more, the ``--data`` it was given, read from the working directory, when the dataset
        there is the same one (:func:`~ddgc_bench.runner.dataset_ref.locate_dataset`)."""
        from ddgc_bench.runner.dataset_ref import locate_dataset

        ds = self.doc["dataset"]
        return locate_dataset(str(ds["path"]), str(self.config.get("data") or ""), ds.get("identity"))


@dataclass
class RunResult(ResultFolder):
    """One run folder: its ``run.json`` (``doc``) and finished target records."""

    path: Path
    doc: dict
    records: list[dict]

    @property
    def shards_finished(self) -> int:
        return sum(1 for s in self.doc.get("shards", []) if s.get("sha256"))

    @property
    def shards_total(self) -> int:
        return len(self.doc.get("shards", []))


def folder_friction(config: dict) -> float:
    """The μ of a results folder's configuration key (absent: the harness's)."""
    return float(config.get("friction", DEFAULT_QUALITY.mu))


def method_label(config: dict) -> str:
    """``"graspit"``, or ``"graspit (steps=20000)"`` for a run with method options, and
    ``"graspit (quality=graspit)"`` for a run of another quality than ``exact``, ``"graspit
    (friction=0.5)"`` for one at another μ than the harness's (so runs of different qualities or
    frictions are never pooled into one cell)."""
    opts = config.get("method_options") or {}
    inner = ", ".join(f"{k}={json.dumps(v) if not isinstance(v, str) else v}" for k, v in sorted(opts.items()))
    if config.get("quality", "exact") != "exact":
        inner = ", ".join(filter(None, [inner, f"quality={config['quality']}"]))
    if folder_friction(config) != DEFAULT_QUALITY.mu:
        inner = ", ".join(filter(None, [inner, f"friction={folder_friction(config):g}"]))
    if not inner:
        return config["method"]
    return f"{config['method']} ({inner})"


def _run_folders(path: Path) -> list[Path]:
    from ddgc_bench.runner.run import RUN_FILE

    if not path.exists():
        raise InputError(f"{path}: no such results folder; give folders made by `ddgc-bench run`")
    if (path / RUN_FILE).is_file():
        return [path]
    if path.is_dir():
        found = sorted(p.parent for p in path.glob(f"*/{RUN_FILE}"))
        if found:
            return found
    raise InputError(f"{path}: no {RUN_FILE} there or in its subfolders; give folders made by "
                     "`ddgc-bench run`")


def load_results(paths, quality: str | None = None) -> list[RunResult]:
    """Read run folders (a folder without ``run.json`` stands for its run subfolders).

    The same folder given twice is read once; two runs of one method configuration that scored
    the same target of the same dataset are refused (they would count it twice). ``quality``
    (one of :data:`~ddgc_bench.config.QUALITIES`): every run must have been made with it.
    """
    from ddgc_bench.config import quality_config
    from ddgc_bench.runner.run import load_records, load_run

    if quality is not None:
        quality_config(quality)  # an unknown name -> did-you-mean

    if not paths:
        raise InputError("no results given; pass run folders made by `ddgc-bench run`")
    seen: set[Path] = set()
    results = []
    for p in paths:
        for folder in _run_folders(Path(p)):
            if folder.resolve() in seen:
                continue
            seen.add(folder.resolve())
            r = RunResult(folder, load_run(folder), load_records(folder))
            if quality is not None and r.quality != quality:
                raise InputError(f"{folder}: scored with --quality {r.quality}, not {quality}; leave it "
                                 f"out, or rerun it with `ddgc-bench run ... --quality {quality}` into "
                                 "another --out")
            results.append(r)
    owner: dict[tuple, Path] = {}
    for r in results:
        for rec in r.records:
            key = (r.label, r.dataset_path, rec["scene"], rec["target"])
            if key in owner:
                raise InputError(f"{owner[key]} and {r.path}: both scored scene {rec['scene']} target "
                                 f"{rec['target']} with {r.label}; give only one of them")
            owner[key] = r.path
    return results


def columns(results: list[RunResult]) -> tuple[list[str], list[str]]:
    """Method labels and object sets in report order: the paper's (with or without results),
    then the others found, sorted."""
    labels = sorted({r.label for r in results})
    methods: list[str] = []
    for base in PAPER_METHODS:
        mine = [lab for lab in labels if lab == base or lab.startswith(base + " (")]
        methods.extend(mine or [base])
    methods.extend(lab for lab in labels if lab not in methods)
    found = sorted({r.object_set for r in results} - set(PAPER_SETS))
    return methods, [*PAPER_SETS, *found]


# --------------------------------------------------------------------------- statistics

def cell_rng(seed: int, *key) -> np.random.Generator:
    """The bootstrap stream of one figure: a function of the report seed and the figure's name,
    so a CI does not change when other runs are added to the report."""
    digest = zlib.crc32(json.dumps([str(k) for k in key]).encode())
    return np.random.default_rng(np.random.SeedSequence([int(seed), digest]))


def bootstrap_mean(values, rng: np.random.Generator, n_boot: int = 2000, weights=None,
                   confidence: float = 0.95) -> dict:
    """Mean of ``values (n,)`` (weighted by ``weights (n,)`` if given) and its percentile
    bootstrap CI from ``n_boot`` resamples of the n items: ``{"mean", "ci": [lo, hi], "n"}``.
    ``mean`` is None for no items (or zero total weight)."""
    x = np.asarray(values, np.float64)
    w = np.ones_like(x) if weights is None else np.asarray(weights, np.float64)
    n = len(x)
    if n == 0 or w.sum() <= 0:
        return {"mean": None, "ci": None, "n": n}
    mean = float((w * x).sum() / w.sum())
    idx = rng.integers(0, n, size=(n_boot, n))
    num, den = (w * x)[idx].sum(axis=1), w[idx].sum(axis=1)
    boot = num[den > 0] / den[den > 0]
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(boot, [alpha, 1.0 - alpha])
    # quantiles of identical resamples can differ from the mean by rounding only
    return {"mean": mean, "ci": [float(min(lo, mean)), float(max(hi, mean))], "n": n}


def summarise(records: list[dict], rng_key: tuple, seed: int, n_boot: int) -> dict:
    """The figures of one cell (see the module notes) from its target records."""
    ok = [r for r in records if r["ok"]]
    out: dict = {"status": "ok" if ok else "failed", "targets": len(ok),
                 "failures": len(records) - len(ok),
                 "scenes": len({(r.get("_dataset"), r["scene"]) for r in records}),
                 "grasps": int(sum(r.get("n_grasps", len(r.get("epsilon", []))) for r in ok))}
    for key in MEAN_KEYS:  # a None (no usable grasp: no interpenetration) is left out of its mean
        out[key] = bootstrap_mean([r[key] for r in ok if r.get(key) is not None],
                                  cell_rng(seed, *rng_key, key), n_boot)
    for key in COMPAT_KEYS:
        out[key] = bootstrap_mean([r[key] for r in ok if key in r], cell_rng(seed, *rng_key, key), n_boot)
    n = [r.get("n_grasps", len(r.get("epsilon", []))) for r in ok]
    for key in FRACTION_KEYS:
        out[key] = bootstrap_mean([r[key] for r in ok], cell_rng(seed, *rng_key, key), n_boot, weights=n)
    return out


def _not_run() -> dict:
    return {"status": NOT_RUN, "targets": 0, "failures": 0, "scenes": 0, "grasps": 0,
            **{k: None for k in (*MEAN_KEYS, *COMPAT_KEYS, *FRACTION_KEYS)}}


def _tagged(r: RunResult) -> list[dict]:
    return [{**rec, "_dataset": r.dataset_path} for rec in r.records]


def cell_table(results: list[RunResult], seed: int = 0, n_boot: int = 2000) -> list[dict]:
    """One cell per method label × object set (see :func:`columns`), each
    ``{"method", "object_set", "runs": [folders], "n_grasps": [N...], "top_k": [k...],
    "quality": [the runs' --quality], "status", "targets", "failures", "scenes", "grasps",
    <figure>: {"mean", "ci", "n"} | None}``."""
    methods, sets = columns(results)
    cells = []
    for m in methods:
        for s in sets:
            runs = [r for r in results if r.label == m and r.object_set == s]
            records = [rec for r in runs for rec in _tagged(r)]
            cell = summarise(records, (m, s), seed, n_boot) if runs else _not_run()
            cells.append({"method": m, "object_set": s, "runs": [str(r.path) for r in runs],
                          "n_grasps": sorted({r.config["n_grasps"] for r in runs}),
                          "top_k": sorted({r.config["top_k"] for r in runs}),
                          "quality": sorted({r.quality for r in runs}),
                          "n_timing": sorted({r.config.get("n_timing", 10) for r in runs}), **cell})
    return cells


def by_level(results: list[RunResult], seed: int = 0, n_boot: int = 2000) -> list[dict]:
    """Fig. 4a data: per method label × object set with results, top-k ε per scene level:
    ``{"method", "object_set", "levels": [{"level", "targets", "mean", "ci"}]}``."""
    methods, sets = columns(results)
    series = []
    for m in methods:
        for s in sets:
            ok = [rec for r in results if r.label == m and r.object_set == s for rec in r.records if rec["ok"]]
            if not ok:
                continue
            levels = []
            for level in sorted({rec["level"] for rec in ok}):
                vals = [rec["top_k_epsilon"] for rec in ok if rec["level"] == level]
                st = bootstrap_mean(vals, cell_rng(seed, m, s, "level", level), n_boot)
                levels.append({"level": int(level), "targets": st["n"], "mean": st["mean"], "ci": st["ci"]})
            series.append({"method": m, "object_set": s, "levels": levels})
    return series


def spread_histograms(results: list[RunResult]) -> list[dict]:
    """Fig. 4b data: per method label with results, the fraction of all its returned grasps
    (every set) in each 18° spread bin: ``{"method", "grasps", "bin_edges_deg", "fraction"}``."""
    methods, _ = columns(results)
    edges = np.asarray(SPREAD_BIN_EDGES_DEG, np.float64)
    out = []
    for m in methods:
        spreads = [s for r in results if r.label == m for rec in r.records if rec["ok"]
                   for s in rec.get("spread", [])]
        if not any(r.label == m for r in results):
            continue
        deg = np.degrees(np.asarray(spreads, np.float64))
        counts, _ = np.histogram(np.clip(deg, edges[0], edges[-1]), bins=edges)
        frac = (counts / len(deg)).tolist() if len(deg) else [0.0] * (len(edges) - 1)
        out.append({"method": m, "grasps": int(len(deg)), "bin_edges_deg": edges.tolist(),
                    "fraction": [float(f) for f in frac]})
    return out
