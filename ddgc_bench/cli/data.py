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


def _check_verify_path(path: Path, **_) -> None:
    from ddgc_bench.runner.verify import is_results_folder

    if not is_results_folder(path):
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


@click.command("verify", cls=Command, precheck=_check_verify_path)
@click.argument("path", type=_PATH)
def verify(path: Path) -> None:
    """Check a dataset's schema and checksums, or a results folder's (run, score, clear) and that
    its dataset is the one it was made on; name each corrupt or missing file (exit 4 if any)."""
    from ddgc_bench.data import verify_dataset
    from ddgc_bench.errors import DataError
    from ddgc_bench.runner.verify import describe, is_results_folder, verify_results

    if is_results_folder(path):
        folder = verify_results(path)
        ok, problems = _print_check(folder.notes, folder.problems, describe(folder))
        if not ok:
            raise DataError(f"{path}: {problems} problem(s); run the folder's own command again to "
                            "redo a corrupt or missing unit (`ddgc-bench report` prints it), with --data "
                            "naming the dataset it was made on")
        return
    report = verify_dataset(path)
    ok, problems = _print_check(report.notes, report.problems, f"OK {path}: {report.shards_ok} shards, "
                                f"{report.scenes_ok} scenes, schema and checksums verified")
    if not ok:
        raise DataError(f"{path}: {problems} problem(s) in {report.shards - report.shards_ok} of "
                        f"{report.shards} shards; run the same `ddgc-bench gen` command again to remake them")


def _print_check(notes: list[str], problems: list[str], ok_line: str) -> tuple[bool, int]:
    """Print a check's notes and problems (``FAIL ...``), and ``ok_line`` when there are none
    -> (ok, number of problems)."""
    for note in notes:
        out.print(f"note: {note}", markup=False)
    for problem in problems:
        out.print(f"FAIL {problem}", markup=False)
    if not problems:
        out.print(ok_line, markup=False)
    return not problems, len(problems)


#: ``show``'s formats by the suffix of ``--out`` (any other suffix: the PNG montage).
SHOW_FORMATS = {".glb": "glb", ".html": "html", ".htm": "html"}


def show_format(path: Path) -> str:
    """``"png"``, ``"glb"`` or ``"html"``: what ``show --out path`` writes; InputError for a
    3D format it does not write."""
    from ddgc_bench.errors import InputError

    suffix = path.suffix.lower()
    if suffix == ".gltf":
        raise InputError(f"--out {path}: show writes binary glTF (.glb), not .gltf; "
                         "name the file .glb, or .html for the viewer page")
    return SHOW_FORMATS.get(suffix, "png")


def show_outputs(out_paths: tuple[Path, ...], three_d: bool) -> tuple[Path, ...]:
    """The files ``show`` writes, each once in the order given: ``--out`` paths, and with
    ``--3d`` the GLB and the viewer page beside each of them (``scene.png`` → ``scene.glb``,
    ``scene.html``)."""
    paths = list(out_paths)
    if three_d:
        paths += [p.with_suffix(s) for p in out_paths for s in (".glb", ".html")]
    return tuple(dict.fromkeys(paths))


def _check_show(path: Path, out_paths: tuple[Path, ...], three_d: bool = False, **_) -> None:
    dataset_exists(path)
    for out_path in show_outputs(out_paths, three_d):
        show_format(out_path)
        output_file_writable(out_path)


@click.command("show", cls=Command, precheck=_check_show)
@click.argument("path", type=_PATH)
@click.option("--scene", "index", default=0, type=click.IntRange(0), help="Scene index.")
@click.option("--out", "out_paths", type=click.Path(dir_okay=False, path_type=Path), multiple=True,
              default=["scene.png"],
              help="File to write; its suffix says what: .glb a binary glTF 2.0 of the scene (table, "
                   "objects, the grasps as posed hands; nodes table, object-<k>, grasp-<i> with ε in "
                   "their extras), .html one page with that scene and a WebGL viewer (works "
                   "offline), any other the PNG. Repeat it to write several.")
@click.option("--grasps", "n_grasps", default=2, type=click.IntRange(0),
              help="Grasps to show, spread over the objects (collision-free first): in the PNG "
                   "see-through with an outline, green collision-free, red in collision; in 3D "
                   "the posed hand in the same colours.")
@click.option("--3d", "three_d", is_flag=True,
              help="Also write the scene in 3D beside each --out: the same name with .glb and "
                   ".html (scene.png -> scene.glb, scene.html).")
def show(path: Path, index: int, out_paths: tuple[Path, ...], n_grasps: int, three_d: bool) -> None:
    """Write a PNG of one scene: the RGB with a few grasps, the instance masks, the depth, and a
    legend of the colours; or the scene in 3D (--out scene.glb, --out scene.html)."""
    from ddgc_bench.data import open_dataset
    from ddgc_bench.errors import InputError
    from ddgc_bench.io import atomic_write_bytes, atomic_write_text

    out_paths = show_outputs(out_paths, three_d)
    formats = [show_format(p) for p in out_paths]
    with open_dataset(path) as ds:
        if index not in set(ds.indices):
            raise InputError(f"--scene {index}: {path} has scenes "
                             f"{ds.indices[0] if ds.indices else 0}..{ds.n_planned - 1}"
                             + ("" if ds.complete else " (some not made yet)"))
        scene = ds.scene(index)
        grasps = scene.grasps if (scene.grasps and n_grasps > 0) else None
        if {"glb", "html"} & set(formats):
            glb, page = _scene_3d(scene, ds, grasps, n_grasps, path)
    for out_path, fmt in zip(out_paths, formats):
        if fmt == "png":
            _write_png(scene, out_path, n_grasps)
        elif fmt == "glb":
            atomic_write_bytes(out_path, glb)
        else:
            atomic_write_text(out_path, page)
    n = sum(len(g["collision_free"] if isinstance(g, dict) else g.collision_free)
            for g in scene.grasps.values())
    out.print(f"scene {index} (level {scene.level}, seed {scene.seed}): "
              f"{', '.join(scene.object_ids)}; {n} grasps → {', '.join(map(str, out_paths))}",
              markup=False)


def _write_png(scene, out_path: Path, n_grasps: int) -> None:
    from ddgc_bench.rendering import save_png
    from ddgc_bench.scenes.preview import scene_png

    grasps = scene.grasps if (scene.grasps and n_grasps > 0) else None
    save_png(out_path, scene_png(scene, grasps, max_grasps=n_grasps, legend=True))


def _scene_3d(scene, ds, grasps, n_grasps: int, path: Path) -> tuple[bytes, str]:
    """The GLB and the viewer page of ``scene``, with the meshes of dataset ``ds`` (those it
    stores; else its object set on this machine)."""
    from ddgc_bench.errors import DdgcBenchError, InputError
    from ddgc_bench.scenes.scene3d import scene_3d_files

    try:
        objset = ds.objects()
        meshes = [objset.get(oid).mesh() for oid in scene.object_ids]
    except DdgcBenchError as exc:
        raise InputError(f"scene {scene.index} of {path}: {exc}; the 3D scene needs the object set "
                         "and meshes the dataset was made from on this machine (a PNG does not)") from None
    return scene_3d_files(scene, meshes, grasps, n_grasps,
                          info={"dataset": str(path.resolve())},
                          title=f"{path.name} scene {scene.index}")
