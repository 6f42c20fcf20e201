"""``ddgc-bench run``: benchmark a grasp method on every target of a dataset."""

from __future__ import annotations

import json
from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from ddgc_bench.cli.checks import dataset_exists, scheduler_usable, workers_or_scheduler
from ddgc_bench.cli.command import Command
from ddgc_bench.cli.options import dataset_options, friction_option, method_option
from ddgc_bench.config import DEFAULT_QUALITY
from ddgc_bench.cli.progress import Counter
from ddgc_bench.signals import terminate_as_interrupt

out = Console(soft_wrap=True, highlight=False)


def _options(pairs: tuple[str, ...]) -> dict:
    """``("steps=2000", "strong=true")`` → ``{"steps": 2000, "strong": True}`` (values parsed as JSON)."""
    from ddgc_bench.errors import InputError

    opts = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise InputError(f"--option {pair!r}: expected KEY=VALUE, e.g. --option steps=2000")
        try:
            opts[key] = json.loads(value)
        except ValueError:
            opts[key] = value
    return opts


def _dataset(set_name: str, data: Path | None) -> Path:
    return data or Path("datasets") / set_name


def _check(method: str, set_name: str, data: Path | None, workers: int, scheduler: str | None,
           quality: str = "exact", friction: float | None = None, **_) -> None:
    """The names and paths, before the method's module (torch, numba...) is imported."""
    from ddgc_bench.config import quality_config
    from ddgc_bench.methods.registry import require_method

    quality_config(quality, friction=friction)
    workers_or_scheduler(workers, scheduler)
    require_method(method)
    scheduler_usable(scheduler)
    dataset_exists(_dataset(set_name, data), "--data", f"--set {set_name}")


@click.command("run", cls=Command, precheck=_check)
@method_option
@dataset_options
@click.option("--grasps", "n_grasps", default=100, type=click.IntRange(1), help="Grasps per target (paper: 100).")
@click.option("--limit", default=None, type=click.IntRange(1), help="Only the first K targets.")
@click.option("--scenes-per-level", default=None, type=click.IntRange(1),
              help="Only the first K scenes of each level (a subset with every clutter level).")
@click.option("--seed", default=0, type=click.IntRange(0), help="Run seed; each target's stream derives from it.")
@click.option("--top-k", default=10, type=click.IntRange(1), help="Grasps averaged in the top-k figures.")
@click.option("--targets-per-shard", default=4, type=click.IntRange(1), help="Targets per resumable unit of work.")
@click.option("--quality", default="exact", metavar="NAME", show_default=True,
              help="What grasps are ranked by and ε computed with: exact (GraspIt!'s ε, exact hull, "
                   "8-edge point contacts), graspit (what GraspIt! computes for the BH8-280: soft "
                   "20-edge contacts with curvature torsion and its own qhull call, failures "
                   "included; about 50 ms a grasp more), paper-code (the DDGC / "
                   "Multi-FinGAN evaluation code's value, ranked descending; ε exact). Every run also "
                   "stores the paper-code value of each grasp.")
@friction_option("ε (each contact's friction cone)")
@click.option("--option", "options", multiple=True, metavar="KEY=VALUE",
              help="Method option (repeatable), e.g. --option steps=20000.")
@click.option("--checkpoint", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Model checkpoint for a learned method (ddgc, multifingan); same as --option "
                   "checkpoint=PATH.  [default: the checkpoint shipped with the method]")
@click.option("--workers", type=click.IntRange(1), default=1, help="Local worker processes.")
@click.option("--scheduler", metavar="ADDRESS", default=None, help="Run the shards on this Dask scheduler (tcp://host:8786) instead; its workers "
                   "need no shared disk (one thread each: dask worker ADDRESS --nthreads 1).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Results folder.  [default: results/<method>-<set>]")
@click.option("--retry-failed", is_flag=True, default=False,
              help="On a resume, also run again the finished shards that hold a failed target.")
def run(method: str, set_name: str, data: Path | None, n_grasps: int, limit: int | None,
        scenes_per_level: int | None, seed: int,
        top_k: int, targets_per_shard: int, options: tuple[str, ...], checkpoint: Path | None, workers: int,
        scheduler: str | None, out_dir: Path | None, quality: str = "exact",
        friction: float = DEFAULT_QUALITY.mu, retry_failed: bool = False) -> None:
    """Generate N grasps per target with METHOD, close, filter, score and rank them.

    Results (per target: top-k epsilon, top-k interpenetration, timing for 10 and N grasps,
    fraction below the table and collision-free, spreads) go to --out with the config, seeds,
    package versions and git commit. Running the same command again resumes.
    """
    from ddgc_bench.methods import load_method_class
    from ddgc_bench.jobs.executors import make_executor
    from ddgc_bench.runner.run import RunConfig, aggregate, load_records, run_benchmark

    load_method_class(method)
    data = _dataset(set_name, data)
    out_dir = out_dir or Path("results") / f"{method}-{set_name}"
    method_options = _options(options)
    if checkpoint is not None:
        method_options["checkpoint"] = str(checkpoint.resolve())
    config = RunConfig(method=method, data=str(data.resolve()), method_options=method_options,
                       n_grasps=n_grasps, limit=limit, scenes_per_level=scenes_per_level,
                       seed=seed, top_k=top_k,
                       targets_per_shard=targets_per_shard, quality=quality, friction=friction)
    from ddgc_bench.data.reader import open_dataset

    with open_dataset(data) as ds:
        set_label = ds.object_set
    with terminate_as_interrupt(), Counter(f"{method}:", units={"targets": "targets"}) as bar:
        summary = run_benchmark(out_dir, config, make_executor(workers, scheduler), on_shard=bar.advance,
                                on_planned=lambda n, done: bar.start("targets", n, done),
                                retry_failed=retry_failed)
    agg = aggregate(load_records(out_dir))
    table = Table("figure", "value", title=f"{method} on {set_label}: {agg['ok']} targets scored, "
                                           f"{agg['failures']} failed")
    for key, label in figure_labels(top_k, n_grasps, config.n_timing).items():
        if key in agg:
            table.add_row(label, "—" if agg[key] is None else f"{agg[key]:.4g}")
    out.print(table)
    for f in summary.failures[:10]:
        out.print(f"failed: scene {f['scene']} target {f['target']} ({f['object_id']}): {f['failure']}",
                  markup=False)
    if summary.failures and agg["ok"]:
        out.print("a failure with a passing cause (memory, a killed worker) is tried again by the same "
                  "command with --retry-failed", markup=False)
    out.print(f"{out_dir}: {summary.shards_done_now} shards run now, {summary.shards_done_before} "
              f"kept from before, {summary.seconds:.1f} s", markup=False)
    if agg["targets"] and not agg["ok"]:
        from ddgc_bench.methods.contract import MethodError

        raise MethodError(f"{method}: all {agg['targets']} targets failed (listed above, kept in "
                          f"{out_dir}); fix the method or its --option values and run into a new --out, "
                          "or, where the cause has passed, run the same command with --retry-failed")


def figure_labels(top_k: int, n_grasps: int, n_timing: int) -> dict[str, str]:
    """The run table's rows, ``{aggregate key: label}``; one timing row when N is the timing's
    own number of grasps (the two timings then measure the same thing)."""
    labels = {"top_k_epsilon": f"top-{top_k} epsilon (mean)",
              "top_k_paper_code": f"top-{top_k} paper-code value (mean; compatibility)",
              "top_k_interpenetration_cm3": f"top-{top_k} interpenetration (cm³)",
              "time_n_timing_s": f"time for {n_timing} grasps (s)",
              "time_n_grasps_s": f"time for {n_grasps} grasps (s)",
              "fraction_collision_free": "fraction collision-free",
              "fraction_below_table": "fraction below the table"}
    if n_grasps == n_timing:
        del labels["time_n_grasps_s"]
    return labels
