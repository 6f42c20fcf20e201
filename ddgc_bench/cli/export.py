"""``ddgc-bench export``: a dataset or a run in other tools' formats."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console

from ddgc_bench.cli.checks import dataset_exists
from ddgc_bench.cli.command import Command

out = Console(soft_wrap=True, highlight=False)

FORMATS = ("graspit-world", "acronym", "csv", "parquet")


def _scene_list(text: str | None) -> list[int] | None:
    from ddgc_bench.errors import InputError

    if not text:
        return None
    try:
        scenes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--scenes {text!r}: expected scene indices separated by commas, e.g. 0,3,7") from None
    if not scenes or min(scenes) < 0:
        raise InputError(f"--scenes {text!r}: expected scene indices >= 0, e.g. 0,3,7")
    return scenes


def _check(fmt: str, data: Path | None, run: Path | None, scenes: str | None = None, **_) -> None:
    """What each format needs, and the paths, before anything heavy is imported."""
    from ddgc_bench.errors import InputError

    _scene_list(scenes)
    if run is not None and not (run / "run.json").is_file():
        raise InputError(f"--run {run}: no run.json there; give a folder made by `ddgc-bench run` or "
                         "`ddgc-bench score`")
    if data is not None:
        dataset_exists(data, "--data")
    if fmt == "acronym" and data is None:
        raise InputError("--format acronym: give --data (the dataset whose grasps to export)")
    if fmt == "graspit-world" and data is None and run is None:
        raise InputError("--format graspit-world: give --data (a dataset), --run (a run folder: its "
                         "dataset with the hand at its top grasps), or both")
    if fmt in ("csv", "parquet"):
        if data is None and run is None:
            raise InputError(f"--format {fmt}: give --run (a table of its grasps), --data (a table of the "
                             "dataset's grasp labels), or both")
        if fmt == "parquet":
            import importlib.util

            if importlib.util.find_spec("pyarrow") is None:  # as exports.tables.require_pyarrow
                raise InputError("--format parquet needs pyarrow, which is not installed: `pip install "
                                 "pyarrow` (or use --format csv)")


@click.command("export", cls=Command, precheck=_check)
@click.option("--format", "fmt", type=click.Choice(FORMATS), required=True,
              help="graspit-world: GraspIt! world files per scene (mm, quaternions w x y z); acronym: "
                   "per-object grasp sets in ACRONYM's HDF5 layout with the hand's DOFs; csv | "
                   "parquet: flat tables of a run's grasps and/or a dataset's labels.")
@click.option("--data", type=click.Path(path_type=Path), default=None, help="Dataset folder made by `ddgc-bench gen`.")
@click.option("--run", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run folder (from `ddgc-bench run` or `ddgc-bench score`).")
@click.option("--scenes", default=None, metavar="LIST",
              help="graspit-world, acronym: only these scene indices, e.g. 0,3,7.  [default: all]")
@click.option("--grasps-per-target", default=1, type=click.IntRange(1),
              help="graspit-world with --run: one world per target and each of its best N stored grasps.")
@click.option("--source", type=click.Choice(["canonical", "in-scene"]), default="canonical",
              help="acronym: each object's canonical grasps (one file per object) or its grasps "
                   "labelled in each scene (one file per object and scene).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output folder.")
def export(fmt: str, data: Path | None, run: Path | None, scenes: str | None, grasps_per_target: int,
           source: str, out_dir: Path) -> None:
    """Write a dataset or a run in another tool's format (README: Exports).

    \b
    ddgc-bench export --format graspit-world --run results/ddgc-egad-val --out export/graspit
    ddgc-bench export --format acronym --data datasets/egad-val --out export/acronym
    ddgc-bench export --format csv --run results/ddgc-egad-val --data datasets/egad-val --out export/tables
    """
    wanted = _scene_list(scenes)
    if fmt == "graspit-world":
        from ddgc_bench.report.exports.graspit import export_graspit_worlds

        index = export_graspit_worlds(out_dir, data, run, wanted, grasps_per_target)
        with_robot = sum(1 for w in index["worlds"] if w["target"] is not None)
        out.print(f"{out_dir}: {len(index['worlds'])} GraspIt! worlds ({with_robot} with the hand at a grasp), "
                  f"{len(index['objects'])} object bodies; copy worlds/ and models/ into $GRASPIT", markup=False)
    elif fmt == "acronym":
        from ddgc_bench.report.exports.acronym import export_acronym

        files = export_acronym(out_dir, data, source, wanted)
        out.print(f"{out_dir}: {len(files)} ACRONYM-style grasp files ({source} grasps) and their meshes",
                  markup=False)
    else:
        from ddgc_bench.report.exports.tables import labels_table, run_table, write_table

        suffix = "csv" if fmt == "csv" else "parquet"
        for what, table in (("grasps", run_table(run) if run is not None else None),
                            ("labels", labels_table(data) if data is not None else None)):
            if table is None:
                continue
            path = write_table(table, out_dir / f"{what}.{suffix}", fmt)
            rows = len(next(iter(table.values()), []))
            out.print(f"{path}: {rows} rows, {len(table)} columns", markup=False)
