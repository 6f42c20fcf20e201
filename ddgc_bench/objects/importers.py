"""Importers of the real object sets from a user's disk into the object library.

Layouts recognised (searched recursively under the given folder):

* EGAD: mesh files (``.obj``, ``.ply``, ``.stl``); stems ``A0`` .. ``G6`` are the evaluation set
  (``egad:val:A0``), every other stem is a training object (``egad:train:<stem>``).
  ``*_simplified`` copies are ignored. Metres (units checked: ``auto``).
* KIT: ``<Name>_5k.obj`` / ``_25k`` / ``_800`` / ``_Orig`` per object (preferred in that order),
  usually in ``<Name>/`` folders; millimetres (detected from the extent). Id ``kit:<Name>``.
* YCB: ``<id>_<name>/google_16k/textured.obj`` with ``texture_map.png``; metres. Id
  ``ycb:<id>_<name>``. The textured visual mesh is kept, moved into the sanitised frame.

Each object is sanitised and written to ``<home>/objects/<source>/<name>/`` as ``mesh.obj`` and
``provenance.json`` (atomically, provenance last). A bad object is skipped and listed in the
summary, which also lists every repair made (unit conversion, hole filling, decimation, ...); when
nothing at all could be imported, :class:`NothingImportedError` says why. Re-running skips
objects whose source file and settings are unchanged. ``max_faces`` decimates dense meshes before
sanitising; an :class:`ImportProgress` follows the import object by object.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from ddgc_bench.errors import DdgcBenchError, InputError, MeshError, unknown_name_error
from ddgc_bench.io import atomic_write_bytes, atomic_write_text, sha256_file
from ddgc_bench.version import __version__

from .decimate import check_max_faces
from .sanitize import SANITIZE_VERSION, load_and_sanitize
from .sources import MESH_FILE, PROVENANCE_FILE, library_root

log = logging.getLogger(__name__)

PROVENANCE_SCHEMA = 1
IMPORT_SOURCES = ("egad", "kit", "ycb")
_EGAD_EVAL = re.compile(r"^[A-G][0-6]$")
_KIT_MESH = re.compile(r"^(?P<name>.+)_(?P<res>5k|25k|800|Orig)\.obj$")
_KIT_PREFERENCE = ("5k", "25k", "800", "Orig")
_YCB_DIR = re.compile(r"^\d{3}_\w+$")


@dataclass(frozen=True)
class _Candidate:
    object_id: str
    rel_dir: str  # folder under <home>/objects/<source>/
    mesh_file: Path
    units: str
    texture: Path | None = None


@dataclass
class ImportSummary:
    """What an import did.

    imported: ids written (new or changed). unchanged: ids already up to date.
    skipped: ``(name, reason)`` for each object that could not be used.
    repairs: id → what loading and sanitising changed (as in provenance.json's ``sanitize``),
        for each imported object that needed any.
    """

    source: str
    path: Path
    imported: list[str] = field(default_factory=list)
    unchanged: list[str] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    repairs: dict[str, list[str]] = field(default_factory=dict)

    @property
    def n_ok(self) -> int:
        return len(self.imported) + len(self.unchanged)

    def lines(self) -> list[str]:
        out = [f"{self.source}: {len(self.imported)} imported, {len(self.unchanged)} unchanged, "
               f"{len(self.skipped)} skipped (from {self.path})"]
        out += [f"  repaired {oid}: {'; '.join(acts)}" for oid, acts in self.repairs.items()]
        out += [f"  skipped {name}: {reason}" for name, reason in self.skipped]
        return out


class NothingImportedError(MeshError):
    """Every object found was skipped: one line naming the folder, the first reason, what to do.

    ``summary`` holds the full :class:`ImportSummary` (every object and its reason).
    """

    def __init__(self, summary: ImportSummary) -> None:
        name, reason = summary.skipped[0]
        n = len(summary.skipped)
        super().__init__(
            f"{summary.path}: nothing imported, all {n} {summary.source} object(s) were skipped "
            f"(first: {name}: {reason}); fix or replace those meshes, or give the folder that "
            f"holds the {summary.source} meshes (see 'ddgc-bench objects import --help')")
        self.summary = summary


class ImportProgress:
    """Hooks to follow an import (the CLI draws a progress bar with them); here they do nothing."""

    def start(self, total: int) -> None:
        """The import found ``total`` objects."""

    def stage(self, line: str) -> None:
        """A stage of a large mesh begins (``"<file>: <stage> (<n> faces)"``)."""

    def done(self, object_id: str) -> None:
        """One object is finished (imported, unchanged or skipped)."""


def _discover_egad(root: Path) -> list[_Candidate]:
    by_stem: dict[str, Path] = {}
    for p in sorted(root.rglob("*")):
        if p.suffix.lower() not in (".obj", ".ply", ".stl") or not p.is_file():
            continue
        if p.stem.endswith("_simplified"):
            continue
        prev = by_stem.get(p.stem)
        if prev is None or (p.suffix.lower() == ".obj" and prev.suffix.lower() != ".obj"):
            by_stem[p.stem] = p
    out = []
    for stem, p in sorted(by_stem.items()):
        split = "val" if _EGAD_EVAL.match(stem) else "train"
        out.append(_Candidate(f"egad:{split}:{stem}", f"{split}/{stem}", p, "auto"))
    return out


def _discover_kit(root: Path) -> list[_Candidate]:
    found: dict[str, dict[str, Path]] = {}
    for p in sorted(root.rglob("*.obj")):
        m = _KIT_MESH.match(p.name)
        if m:
            found.setdefault(m.group("name"), {}).setdefault(m.group("res"), p)
    out = []
    for name, variants in sorted(found.items()):
        best = next(variants[r] for r in _KIT_PREFERENCE if r in variants)
        out.append(_Candidate(f"kit:{name}", name, best, "auto"))
    return out


def _discover_ycb(root: Path) -> list[_Candidate]:
    out = []
    dirs = [root] if _YCB_DIR.match(root.name) else sorted(root.iterdir())
    for d in dirs:
        if not d.is_dir() or not _YCB_DIR.match(d.name):
            continue
        mesh = d / "google_16k" / "textured.obj"
        if not mesh.is_file():
            alt = d / "google_16k" / "textured_simplified.obj"
            mesh = alt if alt.is_file() else mesh
        tex = d / "google_16k" / "texture_map.png"
        out.append(_Candidate(f"ycb:{d.name}", d.name, mesh, "auto",
                              tex if tex.is_file() else None))
    return out


_DISCOVER = {"egad": _discover_egad, "kit": _discover_kit, "ycb": _discover_ycb}


def _source_digest(c: _Candidate, max_faces: int | None) -> str:
    parts = {"mesh": sha256_file(c.mesh_file), "units": c.units,
             "sanitize": SANITIZE_VERSION, "schema": PROVENANCE_SCHEMA,
             "texture": sha256_file(c.texture) if c.texture else None}
    if max_faces is not None:  # only then, so earlier imports stay up to date
        parts["max_faces"] = int(max_faces)
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def _up_to_date(folder: Path, digest: str) -> bool:
    prov = folder / PROVENANCE_FILE
    if not (prov.is_file() and (folder / MESH_FILE).is_file()):
        return False
    try:
        return json.loads(prov.read_text(encoding="utf-8")).get("source_digest") == digest
    except (OSError, ValueError):
        return False


def _write_visual(c: _Candidate, folder: Path, factor: list[float], offset: list[float]) -> str | None:
    """Keep the textured visual mesh, moved into the sanitised frame; None when there is none."""
    try:
        visual = trimesh.load(str(c.mesh_file), force="mesh", process=False)
        if not isinstance(visual.visual, trimesh.visual.TextureVisuals):
            return None
        visual.vertices = np.asarray(visual.vertices) * np.asarray(factor) + np.asarray(offset)
        text, files = trimesh.exchange.obj.export_obj(
            visual, include_texture=True, return_texture=True, mtl_name="visual.mtl")
    except Exception as exc:  # noqa: BLE001 - the visual is optional
        log.warning("%s: textured visual mesh not kept (%s)", c.mesh_file, exc)
        return None
    vis_dir = folder / "visual"
    for fname, data in files.items():
        atomic_write_bytes(vis_dir / fname, data)
    atomic_write_text(vis_dir / "visual.obj", text)
    return "visual/visual.obj"


def _import_one(source: str, c: _Candidate, folder: Path, digest: str, max_faces: int | None,
                progress: ImportProgress) -> list[str]:
    """Sanitise and write one object; return what was repaired."""
    mesh = load_and_sanitize(c.mesh_file, units=c.units, max_faces=max_faces,
                             on_stage=progress.stage)
    atomic_write_text(folder / MESH_FILE, trimesh.exchange.obj.export_obj(
        mesh, include_normals=False, include_texture=False, digits=10))
    prov = {
        "schema": PROVENANCE_SCHEMA, "id": c.object_id, "source": source, "real": True,
        "original_file": str(c.mesh_file), "units_given": c.units,
        "scale_applied": mesh.metadata.get("scale"), "com_offset": mesh.metadata.get("com_offset"),
        "sanitize": mesh.metadata.get("sanitize", []), "n_vertices": len(mesh.vertices),
        "n_faces": len(mesh.faces), "extents_m": [float(x) for x in mesh.extents],
        "source_digest": digest, "package_version": __version__,
        "max_faces": max_faces,
    }
    if c.texture is not None:
        shutil.copyfile(c.texture, folder / ".texture.tmp")
        (folder / ".texture.tmp").replace(folder / c.texture.name)
        prov["texture"] = c.texture.name
        visual = _write_visual(c, folder, mesh.metadata["scale"], mesh.metadata["com_offset"])
        if visual:
            prov["visual_mesh"] = visual
    atomic_write_text(folder / PROVENANCE_FILE, json.dumps(prov, indent=1, sort_keys=True))
    return list(prov["sanitize"])


def import_objects(source: str, path: str | Path, *, overwrite: bool = False,
                   max_faces: int | None = None,
                   progress: ImportProgress | None = None) -> ImportSummary:
    """Import the real objects of ``source`` (``egad``, ``kit``, ``ycb``) found under ``path``.

    max_faces: decimate meshes with more faces than this before sanitising (None: never; see
        :mod:`ddgc_bench.objects.decimate`). Objects imported with another value are re-imported.
    progress: hooks called as the import goes (:class:`ImportProgress`).

    Returns an :class:`ImportSummary`. Raises InputError for an unknown source, a missing folder,
    a folder with no object of that layout or a bad ``max_faces``; a bad object is skipped and
    reported instead, and :class:`NothingImportedError` (a MeshError) when every object was.
    """
    if source not in _DISCOVER:
        raise unknown_name_error("object source", source, IMPORT_SOURCES)
    if max_faces is not None:
        check_max_faces(max_faces)
    progress = progress or ImportProgress()
    root = Path(path)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder; give the folder that holds the {source} meshes")
    candidates = _DISCOVER[source](root)
    if not candidates:
        raise InputError(f"{root}: no {source} objects found in the expected layout "
                         f"(see 'ddgc-bench objects import --help')")
    summary = ImportSummary(source=source, path=root)
    lib = library_root(source)
    progress.start(len(candidates))
    for c in candidates:
        name = c.object_id.split(":", 1)[1]
        folder = lib / c.rel_dir
        try:
            if not c.mesh_file.is_file():
                raise MeshError(f"{c.mesh_file}: file not found")
            digest = _source_digest(c, max_faces)
            if not overwrite and _up_to_date(folder, digest):
                summary.unchanged.append(c.object_id)
            else:
                repairs = _import_one(source, c, folder, digest, max_faces, progress)
                summary.imported.append(c.object_id)
                if repairs:
                    summary.repairs[c.object_id] = repairs
        except (DdgcBenchError, OSError) as exc:
            reason = str(exc) if isinstance(exc, DdgcBenchError) else f"{c.mesh_file}: {exc}"
            # INFO, not WARNING: the summary lists every skipped object with its reason.
            log.info("skipping %s: %s", name, reason)
            summary.skipped.append((name, reason))
        progress.done(c.object_id)
    log.info("%s", summary.lines()[0])
    if summary.n_ok == 0:
        raise NothingImportedError(summary)
    return summary
