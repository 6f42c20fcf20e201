"""``ddgc-bench info | verify | show``: look into a generated dataset."""

from __future__ import annotations

import json
from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from ddgc_bench.cli.checks import dataset_exists, output_file_writable
from ddgc_bench.cli.command import Command

out = Console(soft_wrap=True, highlight=False)

_PATH = click.Path(path_type=Path)


def _check_path(path: Path, **_) -> None:
    dataset_exists(path)


@click.command("info", cls=Command, precheck=_check_path)
@click.argument("path", type=_PATH)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def info(path: Path, as_json: bool) -> None:
    """Summarise a dataset: scenes per level, objects (real / stand-in), grasps, collision-free."""
    from ddgc_bench.data import open_dataset

    with open_dataset(path) as ds:
        s = ds.summary()
    if as_json:
        click.echo(json.dumps(s, indent=1))
        return
    o, g = s["objects"], s["grasps"]
    state = "complete" if s["complete"] else f"INCOMPLETE ({s['planned'] - s['scenes']} missing)"
    if s["problems"]:
        state = (f"{s['shards']['failing']} of {s['shards']['finished']} shards FAIL verification "
                 f"(checksum, range or configuration); run `ddgc-bench verify {path}`")
    table = Table(show_header=False, title=f"{path}: {s['scenes']} scenes, {state}")
    table.add_row("object set", f"{s['object_set']}: {o['in_set']} objects ({o['set_real']} real, "
                                f"{o['set_stand_in']} stand-in)")
    table.add_row("scenes per level", ", ".join(f"{k} object{'s' * (int(k) > 1)}: {n}"
                                                for k, n in s["levels"].items()))
    table.add_row("shards", f"{s['shards']['finished']} of {s['shards']['total']} finished")
    table.add_row("objects used", f"{o['used']} unique ({o['used_real']} real, "
                                  f"{o['used_stand_in']} stand-in), {o['instances']} placements; "
                                  f"{o['meshes_stored']} meshes stored ({o['mesh_bytes'] / 1e6:.2f} MB)")
    if g["scenes_with_grasps"]:
        table.add_row("grasps", f"{g['total']} ({g['per_scene']:.1f} per scene, "
                                f"{g['per_object']:.1f} per object)")
        table.add_row("collision-free", f"{g['collision_free']} ({100 * g['collision_free_fraction']:.1f} %)")
    else:
        table.add_row("grasps", "none stored")
    cfg = s["config"]
    table.add_row("config", f"seed {cfg['seed']}, image {cfg['image_size']} px, "
                            f"{cfg['scenes_per_shard']} scenes per shard")
    stats = {k: v for k, v in s["stats"].items() if k != "scenes"}
    if stats:
        table.add_row("generation", ", ".join(
            f"{k.replace('_', ' ')} {v:.4g}" if isinstance(v, float) else f"{k.replace('_', ' ')} {v}"
            for k, v in sorted(stats.items())))
    out.print(table)


@click.command("verify", cls=Command, precheck=_check_path)
@click.argument("path", type=_PATH)
def verify(path: Path) -> None:
    """Check a dataset's schema and checksums; name each corrupt or missing shard (exit 4 if any)."""
    from ddgc_bench.data import verify_dataset
    from ddgc_bench.errors import DataError

    report = verify_dataset(path)
    for note in report.notes:
        out.print(f"note: {note}", markup=False)
    for problem in report.problems:
        out.print(f"FAIL {problem}", markup=False)
    if report.ok:
        out.print(f"OK {path}: {report.shards_ok} shards, {report.scenes_ok} scenes, schema and "
                  "checksums verified", markup=False)
        return
    raise DataError(f"{path}: {len(report.problems)} problem(s) in "
                    f"{report.shards - report.shards_ok} of {report.shards} shards; run the same "
                    "`ddgc-bench gen` command again to remake them")


def _check_show(path: Path, out_path: Path, **_) -> None:
    dataset_exists(path)
    output_file_writable(out_path)


@click.command("show", cls=Command, precheck=_check_show)
@click.argument("path", type=_PATH)
@click.option("--scene", "index", default=0, type=click.IntRange(0), help="Scene index.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path),
              default="scene.png", help="PNG file to write.")
@click.option("--grasps", "n_grasps", default=2, type=click.IntRange(0),
              help="Grasps to draw, spread over the objects (collision-free first), see-through "
                   "with an outline: green collision-free, red in collision.")
def show(path: Path, index: int, out_path: Path, n_grasps: int) -> None:
    """Write a PNG of one scene: the RGB with a few grasps, the instance masks, the depth, and a
    legend of the colours."""
    from ddgc_bench.data import open_dataset
    from ddgc_bench.errors import InputError

    with open_dataset(path) as ds:
        if index not in set(ds.indices):
            raise InputError(f"--scene {index}: {path} has scenes "
                             f"{ds.indices[0] if ds.indices else 0}..{ds.n_planned - 1}"
                             + ("" if ds.complete else " (some not made yet)"))
        scene = ds.scene(index)
    _write_png(scene, out_path, n_grasps)
    n = sum(len(g["collision_free"] if isinstance(g, dict) else g.collision_free)
            for g in scene.grasps.values())
    out.print(f"scene {index} (level {scene.level}, seed {scene.seed}): "
              f"{', '.join(scene.object_ids)}; {n} grasps → {out_path}", markup=False)


def _write_png(scene, out_path: Path, n_grasps: int) -> None:
    from ddgc_bench.rendering import save_png
    from ddgc_bench.scenes.preview import scene_png

    grasps = scene.grasps if (scene.grasps and n_grasps > 0) else None
    save_png(out_path, scene_png(scene, grasps, max_grasps=n_grasps, legend=True))
