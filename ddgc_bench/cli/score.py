"""``ddgc-bench score``: score grasps given as a file against a dataset, as ``run`` scores a method's."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from ddgc_bench.cli.checks import dataset_exists
from ddgc_bench.cli.command import Command
from ddgc_bench.cli.options import friction_option
from ddgc_bench.cli.progress import Counter
from ddgc_bench.signals import terminate_as_interrupt

out = Console(soft_wrap=True, highlight=False)

#: the grasps file types, by suffix (ddgc_bench.runner.grasp_files.FORMATS; here without numpy)
SUFFIXES = (".npz", ".h5", ".hdf5", ".csv")


def _check(data: Path, grasps: Path, quality: str = "exact", friction: float | None = None, **_) -> None:
    """Names and paths, before numpy, h5py or trimesh are imported."""
    from ddgc_bench.config import quality_config
    from ddgc_bench.errors import InputError

    quality_config(quality, friction=friction)
    if grasps.suffix.lower() not in SUFFIXES:
        raise InputError(f"--grasps {grasps}: unknown grasps file type {grasps.suffix or '(no suffix)'!r}; "
                         "give a .npz, .h5/.hdf5 or .csv file (README: Scoring your own grasps)")
    if not grasps.is_file():
        raise InputError(f"--grasps {grasps}: no such file")
    dataset_exists(data, "--data")


@click.command("score", cls=Command, precheck=_check)
@click.option("--data", type=click.Path(path_type=Path), required=True,
              help="Dataset folder made by `ddgc-bench gen` that the grasps were made for.")
@click.option("--grasps", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Grasps file (.npz, .h5/.hdf5 or .csv): one grasp per row with scene, target "
                   "(or object_id), world_T_hand, DOFs, optional score and closing.")
@click.option("--name", default=None, metavar="NAME",
              help="The method's name in the results and the report: file:NAME.  [default: the file's stem]")
@click.option("--closing", type=click.Choice(["open", "from_dofs", "none"]), default=None,
              help="How the harness brings the fingers on: open (close from fully open, the "
                   "default), from_dofs (from the file's flexions), none (the DOFs are final). "
                   "[default: the file's closing, else open]")
@click.option("--top-k", default=10, type=click.IntRange(1), help="Grasps averaged in the top-k figures.")
@click.option("--quality", default="exact", metavar="NAME",
              help="What grasps are ranked by and ε computed with, as for `run`: exact, graspit, paper-code.")
@friction_option("ε (each contact's friction cone), as in `run`")
@click.option("--targets-per-shard", default=4, type=click.IntRange(1), help="Targets per resumable unit of work.")
@click.option("--workers", type=click.IntRange(1), default=1, help="Local worker processes.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Results folder (read by `ddgc-bench report` like a run folder).  [default: results/file-<name>]")
def score(data: Path, grasps: Path, name: str | None, closing: str | None, top_k: int, quality: str,
          friction: float, targets_per_shard: int, workers: int, out_dir: Path | None) -> None:
    """Score the grasps of a file with the benchmark harness, exactly as `run` scores a method's.

    Each target's grasps (the rows with its scene and target, in file order) are checked as a
    method's output is (shapes, rigid poses, DOFs within the hand's limits), closed, filtered
    for collisions, scored and ranked; the results folder holds the same records as a run's,
    with the method file:NAME and the file's sha256 in its configuration. Running the same
    command again resumes.
    """
    from ddgc_bench.jobs.executors import make_executor
    from ddgc_bench.runner.offline import score_file, summarise_records
    from ddgc_bench.runner.run import load_records

    name = name or grasps.stem
    out_dir = out_dir or Path("results") / f"file-{name}"
    with terminate_as_interrupt(), Counter(f"file:{name}:", units={"targets": "targets"}) as bar:
        summary = score_file(out_dir, grasps, data, name=name, closing=closing, top_k=top_k, quality=quality,
                             targets_per_shard=targets_per_shard, executor=make_executor(workers), friction=friction,
                             on_planned=lambda n, done: bar.start("targets", n, done), on_shard=bar.advance)
    agg = summarise_records(load_records(out_dir))
    table = Table("figure", "value", title=f"file:{name}: {agg['ok']} targets scored, "
                                           f"{agg['targets'] - agg['ok']} failed, {summary.n_grasps} grasps")
    for key, label in (("top_k_epsilon", f"top-{top_k} epsilon (mean)"),
                       ("top_k_paper_code", f"top-{top_k} paper-code value (mean; compatibility)"),
                       ("top_k_interpenetration_cm3", f"top-{top_k} interpenetration (cm³)"),
                       ("fraction_collision_free", "fraction collision-free"),
                       ("fraction_below_table", "fraction below the table")):
        table.add_row(label, "—" if agg[key] is None else f"{agg[key]:.4g}")
    out.print(table)
    for f in summary.failures[:10]:
        out.print(f"failed: scene {f['scene']} target {f['target']} ({f['object_id']}): {f['failure']}",
                  markup=False)
    left = summary.dataset_targets - summary.n_targets
    out.print(f"{out_dir}: {summary.shards_done_now} shards scored now, {summary.shards_done_before} kept "
              f"from before, {summary.seconds:.1f} s"
              + (f"; {left} of the dataset's {summary.dataset_targets} targets have no grasps in the file "
                 "and are not scored" if left else ""), markup=False)
