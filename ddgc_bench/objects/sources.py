"""Object sources: embedded (pybullet_data, the EGAD-style generator) and the on-disk library.

Embedded sources need no download:

* ``pyb-random:NNN`` — pybullet_data's 1000 procedural ``random_urdfs/NNN/NNN.obj`` (convex
  decompositions, scaled by the URDF's mesh scale, 0.015). The pieces are hulled and united;
  pieces floating apart from the main solid are dropped. ``168`` has NaN vertices and is excluded.
* ``pyb-household:<name>`` — the household-like meshes of pybullet_data, scaled to plausible
  real sizes (table :data:`HOUSEHOLD`).
* ``egad-gen:val:A0`` / ``egad-gen:train:0007`` — :mod:`ddgc_bench.objects.egad_gen` meshes.

Imported real objects (see :mod:`ddgc_bench.objects.importers`) live in the library
``<home>/objects/<source>/.../{mesh.obj, provenance.json}`` and are read by
:func:`library_records`.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import re
from dataclasses import dataclass
from pathlib import Path

import trimesh

from ddgc_bench.errors import DataError, InputError, unknown_name_error
from ddgc_bench.io import sha256_file
from ddgc_bench.paths import home_dir

from . import cache
from .record import ObjectRecord
from .sanitize import SANITIZE_VERSION, load_and_sanitize, sanitize_mesh

log = logging.getLogger(__name__)

N_RANDOM_URDFS = 1000
#: random_urdfs that cannot be used, with the reason (checked by the tests).
RANDOM_URDF_EXCLUDED: dict[int, str] = {168: "all vertices are NaN"}

EGAD_GRID_SEED = 0
EGAD_TRAIN_SEED = 1


@dataclass(frozen=True)
class HouseholdItem:
    """A pybullet_data mesh used as a household object.

    file: path under ``pybullet_data.getDataPath()``.
    scale: factor (or per-axis factors) from file units to metres.
    size_m: resulting largest extent, metres (documentation; checked by the tests).
    what: the real object it is sized as.
    convex_parts: the file is a convex decomposition (hull and unite the pieces).
    texture: texture image under the data path, if any.
    """

    file: str
    scale: float | tuple[float, float, float]
    size_m: float
    what: str
    convex_parts: bool = False
    texture: str | None = None


#: The household-like pybullet_data meshes and the real sizes they are scaled to.
HOUSEHOLD: dict[str, HouseholdItem] = {
    "duck": HouseholdItem("duck.obj", 0.05, 0.083, "rubber duck", texture="duckCM.png"),
    "teddy": HouseholdItem("teddy2_VHACD_CHs.obj", 0.1, 0.093, "small teddy bear",
                           convex_parts=True),
    "mug": HouseholdItem("objects/mug.obj", 1.0, 0.122, "coffee mug with handle"),
    "bunny": HouseholdItem("bunny.obj", 0.05, 0.099, "bunny figurine"),
    "soccerball": HouseholdItem("soccerball.obj", 0.1, 0.101, "toy football"),
    "lego": HouseholdItem("lego/lego.obj", 0.1, 0.032, "2x2 building brick", convex_parts=True),
    "jenga": HouseholdItem("jenga/jenga.obj", (0.075, 0.025, 0.015), 0.075, "wooden block",
                           texture="jenga/jenga.png"),
    "domino": HouseholdItem("domino/domino.obj", 1.0, 0.051, "domino tile",
                            texture="domino/domino.jpg"),
    "torus": HouseholdItem("torus/torus_textured.obj", 0.066, 0.099, "toy ring"),
    "ball": HouseholdItem("sphere_smooth.obj", 0.035, 0.070, "tennis ball"),
    "cube": HouseholdItem("cube.obj", 0.05, 0.050, "toy cube"),
    "stone": HouseholdItem("stone.obj", 0.16, 0.079, "flat pebble"),
    "toy_cube": HouseholdItem("toys/cube.obj", 1.0, 0.087, "foam block"),
    "toy_cylinder": HouseholdItem("toys/cylinder.obj", 1.0, 0.116, "toy cylinder"),
    "toy_prism": HouseholdItem("toys/prism.obj", 1.0, 0.118, "toy triangular prism"),
    "shape_sorter": HouseholdItem("toys/shape_sorter.obj", 0.375, 0.150, "shape-sorter cube"),
}


@functools.lru_cache(maxsize=1)
def pybullet_data_dir() -> Path:
    try:
        import pybullet_data
    except ImportError:  # pragma: no cover - pybullet is a dependency
        raise DataError("pybullet_data is not installed; pip install pybullet") from None
    return Path(pybullet_data.getDataPath())


def _file_source_key(path: Path, **params) -> str:
    text = json.dumps({"file": sha256_file(path), "sanitize": SANITIZE_VERSION,
                       **params}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


# --------------------------------------------------------------------------- pybullet_data


def random_urdf_scale(index: int) -> tuple[float, float, float]:
    """The mesh scale in ``random_urdfs/NNN/NNN.urdf`` (0.015 for all 1000)."""
    urdf = pybullet_data_dir() / "random_urdfs" / f"{index:03d}" / f"{index:03d}.urdf"
    try:
        text = urdf.read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"{urdf}: cannot read ({exc.strerror})") from None
    m = re.search(r'<mesh[^>]*scale="([^"]+)"', text)
    if m is None:
        return (1.0, 1.0, 1.0)
    vals = tuple(float(x) for x in m.group(1).split())
    return vals if len(vals) == 3 else (vals[0],) * 3  # type: ignore[return-value]


def random_urdf_record(index: int) -> ObjectRecord:
    """``pyb-random:NNN``: pybullet_data ``random_urdfs/NNN/NNN.obj`` in metres (lazy)."""
    if not 0 <= int(index) < N_RANDOM_URDFS:
        raise InputError(f"random_urdfs index must be in 0..{N_RANDOM_URDFS - 1}, got {index}")
    index = int(index)
    path = pybullet_data_dir() / "random_urdfs" / f"{index:03d}" / f"{index:03d}.obj"
    scale = random_urdf_scale(index)

    def load() -> trimesh.Trimesh:
        key = _file_source_key(path, scale=scale, convex_parts=True)
        return cache.cached_mesh(key, lambda: load_and_sanitize(path, scale=scale,
                                                                convex_parts=True))

    return ObjectRecord(
        id=f"pyb-random:{index:03d}", source="pyb-random", real=False,
        provenance={"source": "pybullet_data random_urdfs (procedural convex-piece objects)",
                    "original_file": f"pybullet_data/random_urdfs/{index:03d}/{index:03d}.obj",
                    "scale": list(scale), "units": "URDF mesh scale"},
        loader=load)


def random_urdf_indices(start: int, stop: int) -> list[int]:
    """Usable random_urdfs indices in ``[start, stop)`` (excluded ones skipped)."""
    return [i for i in range(start, stop) if i not in RANDOM_URDF_EXCLUDED]


def household_record(name: str) -> ObjectRecord:
    """``pyb-household:<name>``: one of :data:`HOUSEHOLD`, scaled to its real size (lazy)."""
    if name not in HOUSEHOLD:
        raise unknown_name_error("household object", name, HOUSEHOLD)
    item = HOUSEHOLD[name]
    path = pybullet_data_dir() / item.file

    def load() -> trimesh.Trimesh:
        key = _file_source_key(path, scale=item.scale, convex_parts=item.convex_parts)
        return cache.cached_mesh(key, lambda: load_and_sanitize(
            path, scale=item.scale, convex_parts=item.convex_parts))

    texture = pybullet_data_dir() / item.texture if item.texture else None
    return ObjectRecord(
        id=f"pyb-household:{name}", source="pyb-household", real=False,
        provenance={"source": "pybullet_data household-like mesh",
                    "original_file": f"pybullet_data/{item.file}",
                    "scale": list(item.scale) if isinstance(item.scale, tuple) else item.scale,
                    "sized_as": item.what, "largest_extent_m": item.size_m},
        loader=load, texture=texture)


# --------------------------------------------------------------------------- EGAD-style generator


@functools.lru_cache(maxsize=1)
def _egad_gen_digest() -> str:
    from . import egad_gen

    return sha256_file(egad_gen.__file__)


def egad_gen_record(split: str, name: str, seed: int) -> ObjectRecord:
    """``egad-gen:<split>:<name>``: the generator's mesh for ``seed`` (lazy, cached by inputs)."""
    from . import egad_gen

    resolution = egad_gen.DEFAULT_RESOLUTION
    max_extent = egad_gen.DEFAULT_MAX_EXTENT
    object_id = f"egad-gen:{split}:{name}"

    def load() -> trimesh.Trimesh:
        key = hashlib.sha256(json.dumps({
            "generator": _egad_gen_digest(), "seed": int(seed), "resolution": resolution,
            "max_extent": max_extent, "sanitize": SANITIZE_VERSION}, sort_keys=True).encode()
        ).hexdigest()
        return cache.cached_mesh(key, lambda: sanitize_mesh(
            egad_gen.generate_mesh(int(seed), resolution=resolution, max_extent=max_extent),
            object_id))

    return ObjectRecord(
        id=object_id, source="egad-gen", real=False,
        provenance={"source": "EGAD-style procedural generator (ddgc_bench.objects.egad_gen)",
                    "seed": int(seed), "resolution": resolution, "max_extent_m": max_extent,
                    "split": split},
        loader=load)


def egad_eval_seeds() -> dict[str, int]:
    """``{A0..G6: seed}`` from :func:`egad_gen.egad_eval_grid`, cached on disk by generator code."""
    from . import egad_gen

    key = hashlib.sha256(f"{_egad_gen_digest()}|grid|{EGAD_GRID_SEED}".encode()).hexdigest()
    value = cache.cached_json("egad_grid", key,
                              lambda: dict(egad_gen.egad_eval_grid(EGAD_GRID_SEED)))
    return {str(k): int(v) for k, v in dict(value).items()}  # type: ignore[arg-type]


def egad_train_records(n: int) -> list[ObjectRecord]:
    """The first ``n`` generated training stand-ins ``egad-gen:train:0000`` ..."""
    from . import egad_gen

    seeds = egad_gen.egad_train_seeds(n, EGAD_TRAIN_SEED)
    return [egad_gen_record("train", f"{i:04d}", s) for i, s in enumerate(seeds)]


def egad_val_records() -> list[ObjectRecord]:
    """The 49 generated evaluation stand-ins ``egad-gen:val:A0`` .. ``G6``."""
    return [egad_gen_record("val", name, seed) for name, seed in sorted(egad_eval_seeds().items())]


# --------------------------------------------------------------------------- the library


LIBRARY_SOURCES = ("egad", "kit", "ycb")
PROVENANCE_FILE = "provenance.json"
MESH_FILE = "mesh.obj"


def library_root(source: str | None = None) -> Path:
    root = home_dir() / "objects"
    return root / source if source else root


def _library_record(prov_path: Path) -> ObjectRecord:
    try:
        prov = json.loads(prov_path.read_text(encoding="utf-8"))
        object_id, source = prov["id"], prov["source"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataError(f"{prov_path}: unreadable provenance ({type(exc).__name__}); "
                        "re-run 'ddgc-bench objects import'") from None
    folder = prov_path.parent
    mesh_path = folder / MESH_FILE

    def load() -> trimesh.Trimesh:
        from .sanitize import load_mesh_file

        mesh = load_mesh_file(mesh_path)
        return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)

    texture = folder / prov["texture"] if prov.get("texture") else None
    visual = folder / prov["visual_mesh"] if prov.get("visual_mesh") else None
    return ObjectRecord(id=object_id, source=source, real=True, provenance=prov, loader=load,
                        texture=texture, visual_path=visual)


def library_records(source: str | None = None) -> dict[str, ObjectRecord]:
    """Imported objects ``{id: record}`` of one source (``egad``, ``kit``, ``ycb``) or all."""
    root = library_root(source)
    if not root.is_dir():
        return {}
    out: dict[str, ObjectRecord] = {}
    for prov_path in sorted(root.rglob(PROVENANCE_FILE)):
        if not (prov_path.parent / MESH_FILE).is_file():
            continue
        try:
            rec = _library_record(prov_path)
        except DataError as exc:
            log.warning("%s", exc)
            continue
        out[rec.id] = rec
    return out


# --------------------------------------------------------------------------- ids


def record_for_id(object_id: str) -> ObjectRecord:
    """The record of any object id (embedded, generated or imported)."""
    source, _, rest = object_id.partition(":")
    if source == "pyb-random" and rest.isdigit():
        i = int(rest)
        if i in RANDOM_URDF_EXCLUDED:
            raise InputError(f"object '{object_id}' is excluded: {RANDOM_URDF_EXCLUDED[i]}")
        return random_urdf_record(i)
    if source == "pyb-household":
        return household_record(rest)
    if source == "egad-gen":
        split, _, name = rest.partition(":")
        if split == "val":
            seeds = egad_eval_seeds()
            if name in seeds:
                return egad_gen_record("val", name, seeds[name])
            raise unknown_name_error("EGAD-style evaluation object", name, seeds)
        if split == "train" and name.isdigit():
            return egad_train_records(int(name) + 1)[-1]
    lib = library_records(source) if source in LIBRARY_SOURCES else {}
    if object_id in lib:
        return lib[object_id]
    examples = (["pyb-random:042", "pyb-household:duck", "egad-gen:val:A0",
                 "egad-gen:train:0007"] + [f"pyb-household:{n}" for n in HOUSEHOLD] + list(lib))
    raise unknown_name_error("object id", object_id, examples)


# --------------------------------------------------------------------------- where a mesh comes from

#: the kinds of :func:`mesh_origin`
ORIGIN_KINDS = ("generated", "pybullet_data", "imported", "file", "other")


def _sha256_or_none(path: Path) -> str | None:
    try:
        return sha256_file(path)
    except OSError:
        return None


def _three(scale) -> list[float] | None:
    """Per-axis factors ``[sx, sy, sz]`` of a scale given as a number or three numbers."""
    if scale is None:
        return None
    values = [float(v) for v in (scale if isinstance(scale, (list, tuple)) else [scale])]
    return values * 3 if len(values) == 1 else values


def mesh_origin(rec: ObjectRecord, mesh: trimesh.Trimesh) -> dict:
    """Where the sanitised ``mesh`` of ``rec`` comes from, JSON-able, for a dataset to record.

    ``kind``: ``"generated"`` (the EGAD-style generator: its parameters and ``generator_sha256``,
    the hash of its code), ``"pybullet_data"`` (``original_file`` under pybullet_data and its
    ``original_sha256``), ``"imported"`` (a real object of the library: its ``original_file`` and
    the import's ``source_digest``), ``"file"`` (a mesh file of a TOML set: ``original_file``,
    ``original_sha256``) or ``"other"``; ``scale``: ``[sx, sy, sz]`` applied to the source's
    coordinates to give metres (None for a generated mesh: it is scaled to ``max_extent_m``);
    ``sanitize`` and ``com_offset``: what sanitising did (where known); ``texture``: the own
    texture image (``file``, ``sha256``), when the object has one.
    """
    prov = dict(rec.provenance)
    meta = mesh.metadata
    out: dict = {"scale": _three(meta.get("scale", prov.get("scale_applied", prov.get("scale")))),
                 "sanitize": meta.get("sanitize", prov.get("sanitize")),
                 "com_offset": meta.get("com_offset", prov.get("com_offset"))}
    if rec.source == "egad-gen":
        out.update(kind="generated", scale=None, generator="ddgc_bench.objects.egad_gen",
                   generator_sha256=_egad_gen_digest(),
                   **{k: prov.get(k) for k in ("seed", "resolution", "max_extent_m", "split")})
    elif rec.source in ("pyb-random", "pyb-household"):
        rel = str(prov.get("original_file", ""))
        out.update(kind="pybullet_data", original_file=rel, original_sha256=_sha256_or_none(
            pybullet_data_dir() / rel.removeprefix("pybullet_data/")))
    elif rec.source in LIBRARY_SOURCES and rec.real:
        out.update(kind="imported", original_file=prov.get("original_file"),
                   source_digest=prov.get("source_digest"), units=prov.get("units_given"))
    elif rec.source == "file":
        path = Path(str(prov.get("original_file", "")))
        out.update(kind="file", original_file=str(path), original_sha256=_sha256_or_none(path),
                   units=prov.get("units"))
    else:
        out.update(kind="other")
    if rec.texture is not None:
        texture = Path(rec.texture)
        try:
            shown = "pybullet_data/" + texture.relative_to(pybullet_data_dir()).as_posix()
        except ValueError:
            shown = str(texture)
        out["texture"] = {"file": shown, "sha256": _sha256_or_none(texture)}
    return out


def pybullet_data_texture(recorded: dict | None) -> Path | None:
    """The texture image a dataset recorded (``mesh_origin``'s ``texture``) where it is a file of
    pybullet_data (installed with ddgc-bench) with the recorded sha256 here; else None."""
    if not recorded or not str(recorded.get("file", "")).startswith("pybullet_data/"):
        return None
    path = pybullet_data_dir() / str(recorded["file"]).removeprefix("pybullet_data/")
    return path if path.is_file() and _sha256_or_none(path) == recorded.get("sha256") else None
