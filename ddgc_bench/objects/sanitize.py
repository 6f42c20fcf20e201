"""Load mesh files and turn them into clean solids: watertight, outward-facing, metres, COM at 0.

Every bad input ends in one :class:`~ddgc_bench.errors.MeshError` whose one-line message starts
with the file (or object) name and says what is wrong: a missing file, a file that is not a mesh,
an empty or degenerate (flat) mesh, NaN vertices, an absurd scale, a hole that cannot be closed.
Nothing raised inside trimesh or manifold3d escapes.

Sanitising, in order: finite check, merge vertices, drop degenerate and duplicate faces, scale
check, close holes (trimesh's filler, then a fan over each remaining simple boundary loop), fix
winding and normals per component, union overlapping pieces (convex decompositions), keep the
largest piece and the pieces touching it (floating debris is dropped and logged), and translate so
that the centre of mass is the origin. What was done is recorded in ``mesh.metadata["sanitize"]``
(with a unit conversion or scaling done while loading, by :func:`load_and_sanitize`).

Large meshes (over :attr:`ddgc_bench.config.ImportConfig.large_mesh_faces` faces) are warned about
before the slow steps, and each stage is logged and passed to an ``on_stage`` callback; with
``max_faces`` a mesh above that many faces is decimated (:mod:`.decimate`) right after the first
clean-up, before the expensive steps.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import trimesh

from ddgc_bench import config
from ddgc_bench.errors import MeshError

from .decimate import decimate

log = logging.getLogger(__name__)

#: Bump when sanitising changes, so cached sanitised meshes are rebuilt.
SANITIZE_VERSION = 1

#: Accepted largest bounding-box extent after unit conversion, metres.
MIN_EXTENT = 0.005
MAX_EXTENT = 1.0

#: Pieces closer than this to the kept solid stay with it (metres).
TOUCH_GAP = 1.0e-3

UNIT_SCALES = {"m": 1.0, "cm": 0.01, "mm": 0.001}
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def _fail(name: str, what: str) -> MeshError:
    return MeshError(f"{name}: {what}")


def _looks_like_obj_text(path: Path) -> bool:
    """True if an .obj file contains at least one vertex line."""
    try:
        with open(path, "rb") as fh:
            for raw in fh:
                if raw.lstrip().startswith(b"v "):
                    return True
    except OSError:
        return False
    return False


def load_mesh_file(path: str | os.PathLike, scale: float | Sequence[float] | None = None,
                   units: str | None = None) -> trimesh.Trimesh:
    """Read a mesh file into one raw ``trimesh.Trimesh`` in metres (not yet sanitised).

    path: an .obj/.ply/.stl/.off/.glb file; a scene is concatenated into one mesh.
    scale: a factor (or per-axis ``(3,)`` factors) applied after the unit conversion.
    units: ``'m'`` (default), ``'cm'``, ``'mm'``, or ``'auto'``: largest extent ≤ 1 → metres,
        ≥ 5 → millimetres, in between → an error asking for explicit units.

    Raises MeshError (missing, unreadable, not a mesh, empty, NaN vertices, ambiguous units).
    Vertices are not merged here, so NaN vertices are seen rather than silently dropped.
    ``metadata["load_actions"]`` lists a unit conversion or scaling done here (for the record of
    what was changed), ``metadata["scale"]`` the ``(3,)`` factors applied.
    """
    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise _fail(name, "file not found" if not path.exists() else "not a file")
    if path.stat().st_size == 0:
        raise _fail(name, "empty file (0 bytes)")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise _fail(name, f"not a mesh file (suffix {path.suffix!r}; "
                          f"use one of {', '.join(MESH_SUFFIXES)})")
    if path.suffix.lower() == ".obj" and not _looks_like_obj_text(path):
        raise _fail(name, "not a mesh (no 'v' vertex lines in this .obj)")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - any parser failure is one bad-input line
        detail = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise _fail(name, f"not a readable mesh ({detail})") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise _fail(name, "not a mesh (no triangles could be read)")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    if len(vertices) == 0 or len(faces) == 0:
        raise _fail(name, "empty mesh (no faces)")
    if not np.isfinite(vertices).all():
        n_bad = int((~np.isfinite(vertices).all(axis=1)).sum())
        raise _fail(name, f"{n_bad} of {len(vertices)} vertices are NaN or infinite")
    factor, actions = _unit_factor(name, vertices, units)
    if scale is not None:
        s = np.asarray(scale, dtype=np.float64).reshape(-1)
        if s.size not in (1, 3) or not np.isfinite(s).all() or (s <= 0).any():
            raise _fail(name, f"scale must be a positive number or 3 positive numbers, got {scale!r}")
        factor = factor * (s if s.size == 3 else s[0])
        shown = f"{s[0]:g}" if s.size == 1 else "(" + ", ".join(f"{x:g}" for x in s) + ")"
        actions.append(f"scaled ×{shown} as asked")
    mesh = trimesh.Trimesh(vertices * factor, faces, process=False)
    mesh.metadata["file"] = name
    mesh.metadata["load_actions"] = actions
    mesh.metadata["scale"] = (np.broadcast_to(factor, (3,)).tolist())
    return mesh


def _unit_factor(name: str, vertices: np.ndarray, units: str | None) -> tuple[float, list[str]]:
    """The factor to metres for ``units``, and the action to record when it is not 1."""
    if units is None or units == "m":
        return 1.0, []
    if units in UNIT_SCALES:
        return UNIT_SCALES[units], [f"rescaled {units} → m (×{UNIT_SCALES[units]:g})"]
    if units != "auto":
        raise _fail(name, f"unknown units {units!r}; use m, cm, mm or auto")
    extent = float(np.ptp(vertices, axis=0).max())
    if extent <= MAX_EXTENT:
        return 1.0, []
    if extent >= 5.0:
        return 0.001, [f"rescaled mm → m (×0.001; largest extent {extent:.4g} file units, "
                       "so taken as millimetres)"]
    raise _fail(name, f"units are ambiguous (largest extent {extent:.3g} file units); "
                      "give units='m', 'cm' or 'mm'")


def _fan_fill(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Close each simple boundary loop with a fan around its centroid, oriented consistently."""
    edges = mesh.edges  # directed, (3m, 2)
    sorted_edges = np.sort(edges, axis=1)
    boundary_idx = trimesh.grouping.group_rows(sorted_edges, require_count=1)
    if len(boundary_idx) == 0:
        return mesh
    boundary = edges[boundary_idx]
    nxt: dict[int, int] = {}
    for a, b in boundary:
        if int(a) in nxt:  # a vertex on two boundary loops: not a simple loop
            return mesh
        nxt[int(a)] = int(b)
    vertices = [mesh.vertices]
    new_faces = [mesh.faces]
    n_v = len(mesh.vertices)
    seen: set[int] = set()
    for start in list(nxt):
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        cur = nxt.get(start)
        while cur is not None and cur != start:
            if cur in seen:
                return mesh
            loop.append(cur)
            seen.add(cur)
            cur = nxt.get(cur)
        if cur is None:
            return mesh
        centre = mesh.vertices[loop].mean(axis=0)
        vertices.append(centre[None])
        loop_arr = np.asarray(loop)
        # Existing faces traverse the boundary as a->b, so the cap must traverse b->a.
        fan = np.stack([np.roll(loop_arr, -1), loop_arr, np.full(len(loop), n_v)], axis=1)
        new_faces.append(fan)
        n_v += 1
    return trimesh.Trimesh(np.vstack(vertices), np.vstack(new_faces), process=False)


def _clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    mesh.merge_vertices(digits_vertex=9)
    mesh.update_faces(mesh.nondegenerate_faces(height=1e-12))
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    return mesh


def _repair(name: str, mesh: trimesh.Trimesh, actions: list[str]) -> trimesh.Trimesh:
    """Make every component closed; raise MeshError naming the reason when impossible."""
    if mesh.is_watertight:
        return mesh
    trimesh.repair.fill_holes(mesh)
    if not mesh.is_watertight:
        mesh = _clean(_fan_fill(mesh))
    if not mesh.is_watertight:
        n_open = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        n_nonmanifold = int((np.unique(mesh.edges_sorted, axis=0, return_counts=True)[1] > 2).sum())
        why = f"{n_open} open edges" if n_open else f"{n_nonmanifold} edges shared by >2 faces"
        raise _fail(name, f"not watertight and could not be repaired ({why}); "
                          "close the mesh in a mesh editor")
    actions.append("filled holes")
    return mesh


def _orient(name: str, part: trimesh.Trimesh) -> trimesh.Trimesh:
    trimesh.repair.fix_winding(part)
    if not part.is_winding_consistent:
        raise _fail(name, "faces cannot be oriented consistently (non-orientable surface)")
    if part.volume < 0:
        part.invert()
    return part


def _keep_touching(parts: list[trimesh.Trimesh], actions: list[str]) -> list[trimesh.Trimesh]:
    """Keep the largest piece and those within TOUCH_GAP of the kept set."""
    if len(parts) == 1:
        return parts
    order = np.argsort([-p.volume for p in parts])
    parts = [parts[i] for i in order]
    kept = [0]
    pending = list(range(1, len(parts)))
    changed = True
    while changed and pending:
        changed = False
        for j in list(pending):
            for k in kept:
                if not _boxes_close(parts[j], parts[k]):
                    continue
                if _distance(parts[k], parts[j].vertices) <= TOUCH_GAP:
                    kept.append(j)
                    pending.remove(j)
                    changed = True
                    break
    if pending:
        total = sum(p.volume for p in parts)
        dropped = sum(parts[j].volume for j in pending)
        actions.append(f"dropped {len(pending)} separate piece(s), {100 * dropped / total:.1f}% "
                       "of the volume")
    return [parts[k] for k in sorted(kept)]


def _distance(target: trimesh.Trimesh, points: np.ndarray) -> float:
    """Smallest distance from ``points`` ``(p, 3)`` to the surface of ``target`` (metres).

    Only the faces of ``target`` whose boxes come within TOUCH_GAP of the points' box are looked
    at: beyond TOUCH_GAP the exact distance does not matter (``inf`` when there are none). Asking
    trimesh's ``closest_point`` on the whole of a 2-million-face scan for the vertices of a small
    piece beside it built an r-tree of every face and ran out of memory (tens of millions of
    candidate faces); on the faces near the piece it is a small query.
    """
    lo = points.min(axis=0) - TOUCH_GAP
    hi = points.max(axis=0) + TOUCH_GAP
    corners = target.vertices[target.faces]  # (m, 3, 3)
    near = ((corners.max(axis=1) >= lo) & (corners.min(axis=1) <= hi)).all(axis=1)
    if not near.any():
        return float("inf")
    crop = trimesh.Trimesh(target.vertices, target.faces[near], process=False)
    inside = ((points >= crop.bounds[0] - TOUCH_GAP) & (points <= crop.bounds[1] + TOUCH_GAP)).all(axis=1)
    if not inside.any():
        return float("inf")
    _, dist, _ = trimesh.proximity.closest_point(crop, points[inside])
    return float(dist.min())


def _boxes_close(a: trimesh.Trimesh, b: trimesh.Trimesh) -> bool:
    lo = np.maximum(a.bounds[0], b.bounds[0])
    hi = np.minimum(a.bounds[1], b.bounds[1])
    return bool((lo - hi <= TOUCH_GAP).all())


def _union(name: str, parts: list[trimesh.Trimesh], actions: list[str]) -> list[trimesh.Trimesh]:
    """Union overlapping closed pieces into disjoint solids (manifold3d)."""
    if len(parts) == 1:
        return parts
    try:
        merged = trimesh.boolean.union(parts, engine="manifold")
    except Exception as exc:  # noqa: BLE001
        raise _fail(name, f"could not union its {len(parts)} pieces ({str(exc)[:80]})") from None
    out = [p for p in merged.split(only_watertight=False) if len(p.faces) >= 4]
    if len(out) < len(parts):
        actions.append(f"united {len(parts)} overlapping pieces into {len(out)}")
    return out


def sanitize_mesh(mesh: trimesh.Trimesh, name: str, *, convex_parts: bool = False,
                  keep: str = "touching", max_faces: int | None = None,
                  on_stage: Callable[[str], None] | None = None) -> trimesh.Trimesh:
    """Clean a raw mesh (metres) into a watertight solid with its centre of mass at the origin.

    mesh: raw mesh, vertices ``(n, 3) float64`` in metres.
    name: the file or object name used in error messages.
    convex_parts: the pieces are convex (a convex decomposition, e.g. pybullet_data's
        random_urdfs); each piece is replaced by its hull, which also closes open pieces.
    keep: ``'touching'`` keeps the largest piece and the pieces touching it; ``'all'`` keeps all.
    max_faces: decimate a mesh with more faces than this (after merging vertices, before the
        expensive steps; :func:`~ddgc_bench.objects.decimate.decimate`). None: never.
    on_stage: called with a one-line status (``"<name>: <stage> (<n> faces)"``) as each stage of a
        large mesh begins (over :attr:`~ddgc_bench.config.ImportConfig.large_mesh_faces` faces);
        the same lines are logged at INFO. A large mesh is also warned about (WARNING) first.

    Returns a new mesh, ``metadata["sanitize"]`` listing what was done and
    ``metadata["com_offset"]`` the translation applied (metres, ``(3,)``).
    Raises MeshError with a one-line reason.
    """
    actions: list[str] = []
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    if len(vertices) == 0 or len(mesh.faces) == 0:
        raise _fail(name, "empty mesh (no faces)")
    if not np.isfinite(vertices).all():
        raise _fail(name, "vertices contain NaN or infinite values")
    try:
        return _sanitize(mesh, name, actions, convex_parts, keep, max_faces,
                         _Stages(name, len(mesh.faces), max_faces, on_stage))
    except MeshError:
        raise
    except Exception as exc:  # noqa: BLE001 - never a library traceback for bad input
        raise _fail(name, f"could not be sanitised ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0][:100] if str(exc) else ''})") from None


class _Stages:
    """Status lines for the stages of a large mesh: logged, and passed to ``on_stage``."""

    def __init__(self, name: str, n_faces: int, max_faces: int | None,
                 on_stage: Callable[[str], None] | None) -> None:
        limit = config.DEFAULT_IMPORT.large_mesh_faces
        self.name, self.n_faces, self.on_stage = name, n_faces, on_stage
        self.large = n_faces > limit
        if self.large and (max_faces is None or max_faces > limit):
            log.warning("%s: %s faces, over %s (ImportConfig.large_mesh_faces): sanitising is slow "
                        "(about 5 s and 0.2 GB per 100,000 faces); decimate it first with "
                        "max_faces (ddgc-bench objects import --max-faces N)",
                        name, f"{n_faces:,}", f"{limit:,}")

    def __call__(self, stage: str, n_faces: int | None = None) -> None:
        if n_faces is not None:
            self.n_faces = n_faces
        if not self.large:
            return
        line = f"{self.name}: {stage} ({self.n_faces:,} faces)"
        log.info("%s", line)
        if self.on_stage is not None:
            self.on_stage(line)


def _sanitize(mesh: trimesh.Trimesh, name: str, actions: list[str], convex_parts: bool,
              keep: str, max_faces: int | None, stage: _Stages) -> trimesh.Trimesh:
    n_faces_in = len(mesh.faces)
    stage("merging vertices, dropping degenerate faces")
    mesh = _clean(mesh)
    if len(mesh.faces) < n_faces_in:
        actions.append(f"removed {n_faces_in - len(mesh.faces)} degenerate/duplicate faces")
    if len(mesh.faces) < 4:
        raise _fail(name, f"degenerate mesh ({len(mesh.faces)} valid faces)")
    extents = mesh.extents
    extent = float(extents.max())
    if extent > MAX_EXTENT or extent < MIN_EXTENT:
        raise _fail(name, f"absurd scale: largest extent {extent:.4g} m is outside "
                          f"[{MIN_EXTENT}, {MAX_EXTENT}] m; give the right units or scale")
    centred = mesh.vertices - mesh.vertices.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[-1] <= 1e-6 * sv[0] or float(extents.min()) < 1e-6:
        raise _fail(name, "degenerate mesh: flat (all vertices on a plane, zero volume)")
    if max_faces is not None and len(mesh.faces) > max_faces:
        stage(f"decimating to {max_faces:,} faces")
        n_before = len(mesh.faces)
        mesh = _clean(decimate(mesh, max_faces, name))
        actions.append(f"decimated {n_before:,} → {len(mesh.faces):,} faces (max_faces {max_faces:,})")
        stage("decimated", len(mesh.faces))

    if convex_parts:
        parts = [p.convex_hull for p in mesh.split(only_watertight=False) if len(p.faces) >= 4]
        parts = [p for p in parts if p.volume > 0]
        if not parts:
            raise _fail(name, "degenerate mesh: no piece has a volume")
    else:
        stage("closing holes")
        mesh = _repair(name, mesh, actions)
        stage("orienting pieces")
        parts = [_orient(name, p) for p in mesh.split(only_watertight=False)]
        parts = [p for p in parts if abs(p.volume) > 0]
        if not parts:
            raise _fail(name, "degenerate mesh: zero volume")
    if len(parts) > 1:
        stage(f"uniting and sorting {len(parts)} pieces")
    parts = _union(name, parts, actions)
    if keep == "touching":
        parts = _keep_touching(parts, actions)
    elif keep != "all":
        raise ValueError(f"keep must be 'touching' or 'all', got {keep!r}")
    # Pieces that touch keep their own vertices, so every edge still has exactly two faces.
    solid = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
    solid = trimesh.Trimesh(solid.vertices, solid.faces, process=False)
    volume = float(solid.volume)
    if not solid.is_watertight or volume <= 0:
        raise _fail(name, "not a closed solid after repair")
    if volume < 1e-9 * float(solid.extents.max()) ** 3 or volume < 1e-12:
        raise _fail(name, f"degenerate mesh: volume {volume:.3g} m³ is ~zero (flat)")
    stage("centring on the centre of mass", len(solid.faces))
    com = np.asarray(solid.center_mass, dtype=np.float64)
    solid.apply_translation(-com)
    solid.metadata["sanitize"] = actions
    solid.metadata["com_offset"] = (-com).tolist()
    if actions:
        log.info("%s: %s", name, "; ".join(actions))
    return solid


def load_and_sanitize(path: str | os.PathLike, scale: float | Sequence[float] | None = None,
                      units: str | None = None, **kwargs) -> trimesh.Trimesh:
    """:func:`load_mesh_file` then :func:`sanitize_mesh` under the file's name.

    ``metadata["sanitize"]`` starts with what loading did (a unit conversion or scaling), then
    what sanitising did; ``kwargs`` go to :func:`sanitize_mesh`.
    """
    raw = load_mesh_file(path, scale=scale, units=units)
    mesh = sanitize_mesh(raw, str(path), **kwargs)
    mesh.metadata["sanitize"] = raw.metadata["load_actions"] + mesh.metadata["sanitize"]
    mesh.metadata["file"] = str(path)
    mesh.metadata["scale"] = raw.metadata["scale"]
    return mesh
