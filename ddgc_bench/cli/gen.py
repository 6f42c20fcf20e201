"""``ddgc-bench gen``: make (or resume) a cluttered-scene dataset."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console

from ddgc_bench.cli.checks import scheduler_usable
from ddgc_bench.cli.command import Command
from ddgc_bench.cli.options import friction_option
from ddgc_bench.cli.progress import Counter
from ddgc_bench.signals import terminate_as_interrupt

out = Console(soft_wrap=True, highlight=False)


def parse_levels(text: str) -> tuple[int, ...]:
    """``"1,2,3,4"`` → ``(1, 2, 3, 4)``; InputError naming the option otherwise."""
    from ddgc_bench.errors import InputError

    try:
        levels = tuple(int(t) for t in text.replace(" ", "").split(",") if t)
    except ValueError:
        levels = ()
    if not levels or any(k < 1 for k in levels):
        raise InputError(f"--levels {text!r}: give comma-separated object counts >= 1, "
                         "e.g. --levels 1,2,3,4")
    return levels


def default_out(set_name: str) -> Path:
    """``datasets/<set>`` (a TOML set file: its file stem)."""
    name = Path(set_name).stem if set_name.endswith(".toml") else set_name
    return Path("datasets") / name


def _check(set_name: str, levels: str, workers: int | None, scheduler: str | None,
           grasp_standoffs: str = "0.02,0.08", grasps: bool = True, friction: float | None = None,
           **_) -> None:
    from ddgc_bench.config import DEFAULT_QUALITY, check_friction
    from ddgc_bench.errors import InputError
    from ddgc_bench.objects.names import check_set_name

    if friction is not None and check_friction(friction) != DEFAULT_QUALITY.mu and not grasps:
        raise InputError(f"--friction {friction:g}: only the grasp labels use it; leave it out with "
                         "--no-grasps")

    if workers is not None and scheduler:
        raise InputError(f"--workers {workers} --scheduler {scheduler}: give either --workers or "
                         "--scheduler, not both")
    check_set_name(set_name)
    scheduler_usable(scheduler)
    parse_levels(levels)
    parse_standoffs(grasp_standoffs)


@click.command("gen", cls=Command, precheck=_check)
@click.option("--set", "set_name", default="egad-val", metavar="NAME|FILE.toml",
              help="Named object set or a TOML set file (see `ddgc-bench objects sets`).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Dataset folder.  [default: datasets/<set>]")
@click.option("--scenes-per-level", default=100, type=click.IntRange(1), help="Scenes per level.")
@click.option("--levels", default="1,2,3,4", metavar="K,K,...",
              help="Objects per scene, one level after the other.")
@click.option("--seed", default=0, type=click.IntRange(0),
              help="Root seed; scene i's seed derives from (seed, i).")
@click.option("--image-size", default=256, type=click.IntRange(16, 4096),
              help="Rendered image width and height, pixels.")
@click.option("--scenes-per-shard", default=10, type=click.IntRange(1),
              help="Scenes per HDF5 shard (the unit of work and of resuming).")
@click.option("--workers", type=click.IntRange(1), default=None,
              help="Local worker processes.  [default: the CPUs, at most 8]")
@click.option("--scheduler", metavar="ADDRESS", default=None,
              help="Run the shard jobs on this Dask scheduler (tcp://host:8786) instead; its workers "
                   "need no shared disk (one thread each: dask worker ADDRESS --nthreads 1).")
@click.option("--grasps/--no-grasps", default=True,
              help="Also store each object's grasps, transferred into the scene and labelled.")
@click.option("--renderer", type=click.Choice(["tiny", "egl", "auto"]), default="tiny",
              help="tiny: PyBullet's software renderer (same images on every machine); egl: the "
                   "hardware renderer (error if absent); auto: egl where it works, else tiny.")
@click.option("--grasp-directions", default=64, type=click.IntRange(1),
              help="Canonical grasps: approach directions per object (x rolls x standoffs x 3 spreads).")
@click.option("--grasp-rolls", default=8, type=click.IntRange(1),
              help="Canonical grasps: roll angles about each approach direction.")
@click.option("--grasp-standoffs", default="0.02,0.08", metavar="M,M,...",
              help="Canonical grasps: palm-to-surface standoffs, metres (the paper: 2 and 8 cm).")
@friction_option("the grasps' ε (canonical grasps and in-scene labels)")
@click.option("--overwrite", is_flag=True,
              help="Delete the dataset already in --out (its manifest and shards) first.")
def gen(set_name: str, out_dir: Path | None, scenes_per_level: int, levels: str, seed: int,
        image_size: int, scenes_per_shard: int, workers: int | None, scheduler: str | None,
        grasps: bool, renderer: str, grasp_directions: int, grasp_rolls: int, grasp_standoffs: str,
        friction: float, overwrite: bool) -> None:
    """Generate cluttered-scene shards (RGB, depth, masks, poses, grasps) into an HDF5 dataset.

    Running the same command again resumes an interrupted run: finished shards (checksums in
    manifest.json) are kept, the rest are made. The same --seed gives the same scenes whatever
    --workers or --scheduler.
    """
    from ddgc_bench.data import GenConfig, generate_dataset
    from ddgc_bench.data.build import WORKER_PRELOAD
    from ddgc_bench.jobs.executors import make_executor

    out_dir = out_dir or default_out(set_name)
    config = GenConfig(object_set=set_name, levels=parse_levels(levels),
                       scenes_per_level=scenes_per_level, seed=seed, image_size=image_size,
                       scenes_per_shard=scenes_per_shard, grasps=grasps,
                       grasp_params=_grasp_params(grasp_directions, grasp_rolls,
                                                 parse_standoffs(grasp_standoffs)),
                       scene={"renderer": renderer} if renderer != "tiny" else {}, friction=friction)
    executor = make_executor(workers, scheduler, preload=WORKER_PRELOAD)
    with terminate_as_interrupt(), \
            Counter(f"{out_dir}:", units={"grasps": "objects", "scenes": "scenes"}) as bar:
        summary = generate_dataset(out_dir, config, executor, overwrite=overwrite,
                                   on_start=bar.start, on_advance=bar.advance)
    n_shards = len(summary.made) + len(summary.skipped)
    rate = f", {summary.scenes_per_second:.2f} scenes/s" if summary.scenes_made else ""
    grasps = (f"; canonical grasps of {summary.grasp_objects} objects in "
              f"{summary.grasp_seconds:.1f} s" if summary.grasp_objects else "")
    out.print(f"{out_dir}: {summary.n_scenes} scenes in {n_shards} shards; made "
              f"{len(summary.made)} shards ({summary.scenes_made} scenes) in "
              f"{summary.scene_seconds:.1f} s{rate} with {summary.executor}{grasps}; kept "
              f"{len(summary.skipped)} from an earlier run; {summary.seconds:.1f} s in all",
              markup=False)
    counts = {k: v for k, v in summary.stats.items() if k != "scenes"}
    if counts:
        out.print("generation: " + ", ".join(f"{k.replace('_', ' ')} {_fmt(v)}"
                                             for k, v in sorted(counts.items())), markup=False)
    out.print(f"next: ddgc-bench info {out_dir} · ddgc-bench verify {out_dir} · "
              f"ddgc-bench show {out_dir} --scene 0 --out scene.png", markup=False)


def parse_standoffs(text: str) -> tuple[float, ...]:
    """``"0.02,0.08"`` → ``(0.02, 0.08)`` metres; InputError naming the option otherwise."""
    from ddgc_bench.errors import InputError

    try:
        values = tuple(float(t) for t in text.replace(" ", "").split(",") if t)
    except ValueError:
        values = ()
    if not values or any(not (0.0 <= v < 0.5) for v in values):
        raise InputError(f"--grasp-standoffs {text!r}: give comma-separated distances in metres "
                         "in [0, 0.5), e.g. --grasp-standoffs 0.02,0.08")
    return values


def _grasp_params(directions: int, rolls: int, standoffs: tuple[float, ...] | None = None) -> dict:
    """Grasp-sampling overrides; empty at the defaults so default datasets keep their config."""
    from ddgc_bench.grasps.canonical import CanonicalParams

    d = CanonicalParams()
    return {k: (list(v) if isinstance(v, tuple) else v)
            for k, v in (("n_directions", directions), ("n_rolls", rolls), ("standoffs", standoffs))
            if v is not None and v != getattr(d, k)}


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)
