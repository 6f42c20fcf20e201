"""``ddgc-bench clear``: the clearance protocol (the paper's Table II) in simulation."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from ddgc_bench.cli.checks import dataset_exists, scheduler_usable, workers_or_scheduler
from ddgc_bench.cli.command import Command
from ddgc_bench.cli.options import dataset_options, friction_option, method_option
from ddgc_bench.cli.progress import Counter
from ddgc_bench.cli.run import _dataset, _options
from ddgc_bench.signals import terminate_as_interrupt

out = Console(soft_wrap=True, highlight=False)


def _levels(text: str) -> tuple[int, ...]:
    from ddgc_bench.errors import InputError

    try:
        levels = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        levels = ()
    if not levels or any(k < 1 for k in levels):
        raise InputError(f"--levels {text}: give positive object counts separated by commas, e.g. --levels 4")
    return levels


def _check(method: str, set_name: str, data: Path | None, workers: int, scheduler: str | None,
           levels: str, quality: str = "exact", friction: float | None = None, **_) -> None:
    """The names and paths, before the method's module (torch, numba...) is imported."""
    from ddgc_bench.config import quality_config
    from ddgc_bench.errors import InputError
    from ddgc_bench.methods.registry import require_method

    quality_config(quality, friction=friction)
    if quality == "paper-code":
        raise InputError("--quality paper-code: the clearance protocol ranks grasps by ε; choose "
                         "exact or graspit")
    workers_or_scheduler(workers, scheduler)
    _levels(levels)
    require_method(method)
    scheduler_usable(scheduler)
    dataset_exists(_dataset(set_name, data), "--data", f"--set {set_name}")


@click.command("clear", cls=Command, precheck=_check)
@method_option
@dataset_options
@click.option("--budget-factor", default=2.0, type=click.FloatRange(min=0, min_open=True),
              help="Attempts per scene = this × its objects, rounded up (paper: 2, 8 attempts for 4 objects).")
@click.option("--grasps", "n_grasps", default=100, type=click.IntRange(1),
              help="Grasps asked for per remaining object and attempt (as `run`'s default).")
@click.option("--levels", default="4", metavar="K[,K...]",
              help="Clear the scenes with these numbers of objects (paper: 4).")
@click.option("--scenes-per-level", default=None, type=click.IntRange(1),
              help="Only the first K scenes of each level.  [default: all]")
@click.option("--seed", default=0, type=click.IntRange(0),
              help="Run seed; each attempt's streams derive from (seed, scene, attempt).")
@click.option("--quality", default="exact", metavar="NAME",
              help="The ε grasps are ranked by: exact or graspit (see `ddgc-bench run --help`).")
@friction_option("the ε that chooses each grasp and in the physics that executes it", positive=True)
@click.option("--option", "options", multiple=True, metavar="KEY=VALUE",
              help="Method option (repeatable), e.g. --option steps=20000.")
@click.option("--checkpoint", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Model checkpoint for a learned method (ddgc, multifingan); same as --option "
                   "checkpoint=PATH.  [default: the checkpoint shipped with the method]")
@click.option("--workers", type=click.IntRange(1), default=1, help="Local worker processes (scenes in parallel).")
@click.option("--scheduler", metavar="ADDRESS", default=None, help="Run the scenes on this Dask scheduler instead.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Results folder.  [default: results/clear-<method>-<set>]")
def clear(method: str, set_name: str, data: Path | None, budget_factor: float, n_grasps: int,
          levels: str, scenes_per_level: int | None, seed: int, quality: str, friction: float,
          options: tuple[str, ...], checkpoint: Path | None, workers: int, scheduler: str | None,
          out_dir: Path | None) -> None:
    """Clear scenes with METHOD: attempt after attempt, execute its best grasp in simulation.

    Per attempt: render the scene as it is now, ask METHOD for grasps on every remaining object,
    score them as `run` does, execute the collision-free grasp of highest epsilon in the dynamic
    simulation (approach, close, lift, hold, shake) and remove the object if it is held; disturbed
    neighbours (and a failed target) are put back where they were, as in the paper. Records per
    attempt: target, grasp, epsilon, result, failure kind, times. Running the same command again
    resumes (finished scenes are kept).
    """
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.jobs.executors import make_executor
    from ddgc_bench.methods import load_method_class
    from ddgc_bench.runner.clearance import ClearConfig, clear_benchmark, load_episodes, summarise_episodes

    load_method_class(method)
    data = _dataset(set_name, data)
    out_dir = out_dir or Path("results") / f"clear-{method}-{set_name}"
    method_options = _options(options)
    if checkpoint is not None:
        method_options["checkpoint"] = str(checkpoint.resolve())
    config = ClearConfig(method=method, data=str(data.resolve()), method_options=method_options,
                         n_grasps=n_grasps, budget_factor=budget_factor, levels=_levels(levels),
                         scenes_per_level=scenes_per_level, seed=seed, quality=quality, friction=friction)
    with open_dataset(data) as ds:
        set_label = ds.object_set
    with terminate_as_interrupt(), Counter(f"clear {method}:", units={"scenes": "scenes"}) as bar:
        summary = clear_benchmark(out_dir, config, make_executor(workers, scheduler), on_scene=bar.advance,
                                  on_planned=lambda n, done: bar.start("scenes", n, done))
    fig = summarise_episodes(load_episodes(out_dir))
    table = Table("figure", "value", title=f"{method} clearing {set_label}: {fig['scenes']} scenes, "
                                           f"{fig['attempts']} attempts")
    for key, label, pct in (("clearance_rate", "clearance rate (%)", True),
                            ("grasp_success_rate", "grasp success rate (%)", True),
                            ("time_per_attempt_s", "time per attempt (s)", False),
                            ("time_n_timing_s", "time for 10 grasps (s)", False)):
        v = fig[key]
        table.add_row(label, "—" if v is None else (f"{100 * v:.1f}" if pct else f"{v:.3g}"))
    table.add_row("objects removed", f"{fig['removed']} of {fig['objects']}")
    table.add_row("outcomes", ", ".join(f"{k} {n}" for k, n in fig["outcomes"].items()) or "—")
    out.print(table)
    if fig["errors"]:
        out.print(f"{fig['errors']} scenes ended in an error (logged; left out of the rates)", markup=False)
    out.print(f"{out_dir}: {summary.scenes_done_now} scenes run now, {summary.scenes_done_before} "
              f"kept from before, {summary.seconds:.1f} s", markup=False)
