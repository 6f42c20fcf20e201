"""``ddgc-bench objects``: list, show and import objects and object sets."""

from __future__ import annotations

import json
from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from ddgc_bench.cli.command import Group
from ddgc_bench.cli.progress import track

out = Console(soft_wrap=True)
IMPORT_SOURCES = ("egad", "kit", "ycb")


@click.group(cls=Group)
def objects() -> None:
    """Object sources and named sets (train, egad-val, kit, egad-val+kit, or a TOML file)."""


@objects.command("sets")
def sets_cmd() -> None:
    """List the named object sets."""
    from ddgc_bench.objects import list_sets

    table = Table("set", "description")
    for name, desc in list_sets().items():
        table.add_row(name, desc)
    out.print(table)


@objects.command("list")
@click.option("--set", "set_name", default="egad-val", metavar="NAME|FILE.toml",
              help="Named object set or a TOML set file (see `ddgc-bench objects sets`).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON lines instead of a table.")
def list_cmd(set_name: str, as_json: bool) -> None:
    """List the objects of a set with id, source (real/stand-in) and dimensions."""
    from ddgc_bench.objects import get_object_set

    objset = get_object_set(set_name)
    rows = []
    for rec in track(objset, len(objset), f"loading {objset.name}", unit="objects"):
        ext = rec.extents * 1000.0
        rows.append({"id": rec.id, "source": rec.source, "real": rec.real,
                     "stands_in_for": rec.stands_in_for,
                     "extents_mm": [round(float(e), 1) for e in ext]})
    if as_json:
        for row in rows:
            click.echo(json.dumps(row))
        return
    summary = objset.provenance_summary()
    table = Table("#", "id", "source", "kind", "stands in for", "x × y × z (mm)",
                  title=f"{objset.name}: {summary['n']} objects ({summary['real']} real, "
                        f"{summary['stand_in']} stand-in)")
    for i, row in enumerate(rows):
        x, y, z = row["extents_mm"]
        table.add_row(str(i), row["id"], row["source"], "real" if row["real"] else "stand-in",
                      row["stands_in_for"] or "", f"{x:.1f} × {y:.1f} × {z:.1f}")
    out.print(table)


def _check_show(out_path: Path, **_) -> None:
    from ddgc_bench.cli.checks import output_file_writable

    output_file_writable(out_path)


@objects.command("show", precheck=_check_show)
@click.argument("object_id")
@click.option("--set", "set_name", default=None, metavar="NAME|FILE.toml",
              help="Look the id up in this set (also finds a stand-in by the id it stands in for).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), default="object.png",
              help="PNG file to write.")
@click.option("--size", default=320, type=click.IntRange(64, 2048), help="Pixels per view.")
def show_cmd(object_id: str, set_name: str | None, out_path: Path, size: int) -> None:
    """Describe one object and write a PNG rendering of it (three 45° views)."""
    from ddgc_bench.objects import get_object_set, record_for_id
    from ddgc_bench.rendering import mesh_preview, save_png

    rec = get_object_set(set_name).get(object_id) if set_name else record_for_id(object_id)
    mesh = rec.mesh()
    poses, probs = rec.stable_poses()
    resting = mesh.copy().apply_transform(poses[0])  # shown in its most likely resting pose
    save_png(out_path, mesh_preview(resting.vertices, resting.faces, size=size))
    ext = rec.extents * 1000.0
    table = Table(show_header=False, title=rec.id)
    for key, val in [("source", f"{rec.source} ({'real' if rec.real else 'stand-in'})"),
                     ("stands in for", rec.stands_in_for or "-"),
                     ("extents (mm)", " × ".join(f"{e:.1f}" for e in ext)),
                     ("volume (cm³)", f"{rec.volume * 1e6:.2f}"),
                     ("max radius (mm)", f"{rec.max_radius * 1000:.1f}"),
                     ("vertices / faces", f"{len(mesh.vertices)} / {len(mesh.faces)}"),
                     ("stable poses", f"{len(probs)} (most likely p = {probs.max():.2f})"),
                     ("provenance", json.dumps(rec.provenance, default=str)),
                     ("picture", str(out_path))]:
        table.add_row(key, val)
    out.print(table)


@objects.command("import")
@click.argument("source", type=click.Choice(IMPORT_SOURCES))
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--overwrite", is_flag=True, help="Re-import objects that are already up to date.")
@click.option("--max-faces", type=click.IntRange(min=100), default=None, metavar="N",
              help="Decimate (quadric edge collapse) meshes with more than N faces to N faces "
                   "before sanitising; e.g. 100000. Default: keep every face.")
def import_cmd(source: str, path: Path, overwrite: bool, max_faces: int | None) -> None:
    """Import a real object set from disk into the library (sanitised, with provenance).

    \b
    egad: a folder of EGAD .obj files (train set and/or the evaluation set A0..G6)
    kit:  the KIT object models folder, one sub-folder per object (<Name>_5k.obj etc., millimetres)
    ycb:  the YCB folder with <id>_<name>/google_16k/textured.obj
    Objects that cannot be used are skipped, listed, and nothing else is lost; when none can be
    used the command fails (exit code 3) with the first reason. Every repair (unit conversion,
    hole filling, dropped pieces, decimation, ...) is listed, and recorded in provenance.json.

    \b
    Large meshes: sanitising takes about 5 s and 0.2 GB of memory per 100,000 faces. A mesh
    over 200,000 faces (ImportConfig.large_mesh_faces in ddgc_bench/config.py) gets a warning
    and a status line per stage; --max-faces N simplifies such meshes to N faces first (a
    620,000-face mesh: 36 s and 1.1 GB whole, 12 s and 0.6 GB with --max-faces 100000).
    """
    from ddgc_bench.cli.console import err_console
    from ddgc_bench.cli.progress import Counter
    from ddgc_bench.objects import ImportProgress, NothingImportedError, import_objects
    from ddgc_bench.paths import home_dir

    class _Bar(ImportProgress):
        def __init__(self, counter: Counter) -> None:
            self.counter = counter

        def start(self, total: int) -> None:
            self.counter.start("meshes", total)

        def stage(self, line: str) -> None:
            err_console.print(f"  {line}", markup=False, highlight=False, soft_wrap=True)

        def done(self, object_id: str) -> None:
            self.counter.advance(1)

    def show(summary) -> None:
        for line in summary.lines():
            out.print(line, markup=False, highlight=False)

    try:
        with Counter(f"import {source}") as counter:
            summary = import_objects(source, path, overwrite=overwrite, max_faces=max_faces,
                                     progress=_Bar(counter))
    except NothingImportedError as exc:
        show(exc.summary)
        raise
    show(summary)
    out.print(f"library: {home_dir() / 'objects' / source}", markup=False, highlight=False)
