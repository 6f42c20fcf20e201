"""Named object sets sized as in the paper, with real meshes where imported and stand-ins otherwise.

=============  ====  ==========================================================================
set            size  contents (real, else stand-in)
=============  ====  ==========================================================================
train           138  18 YCB training objects (stand-ins: the 16 pybullet_data household meshes +
                     pyb-random 000-099 top-ups) + 120 EGAD training objects (stand-ins:
                     egad-gen training seeds); docs/reference/ddgc-and-multifingan.md §8.4
egad-val         49  EGAD evaluation set A0..G6 (stand-ins: egad-gen, the stratified 7×7 grid)
kit             152  KIT objects, sorted by name (stand-ins: pyb-random 100-399)
egad-val+kit    201  egad-val then kit
ycb-train        18  the YCB part of train
egad-train      120  the EGAD part of train
household        16  the pybullet_data household meshes
random-urdfs    999  every usable pybullet_data random_urdfs object
=============  ====  ==========================================================================

Stand-ins of train, egad-val and kit never overlap: generated training seeds are disjoint from
the evaluation grid's, and the random_urdfs ranges of the YCB top-ups (0-99) and KIT (100-399)
are disjoint. A user set comes from a TOML file (:func:`load_toml_set`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import trimesh

from ddgc_bench.errors import DdgcBenchError, InputError, did_you_mean, unknown_name_error
from ddgc_bench.io import sha256_file

from . import cache
from .names import SET_DESCRIPTIONS, check_set_name, is_set_file
from .record import ObjectRecord
from .sanitize import SANITIZE_VERSION, load_and_sanitize
from .sources import (HOUSEHOLD, N_RANDOM_URDFS, egad_train_records, egad_val_records,
                      household_record, library_records, random_urdf_indices,
                      random_urdf_record, record_for_id)

log = logging.getLogger(__name__)

#: The 18 YCB training objects (``docs/reference/ddgc-and-multifingan.md`` §8.4) and the
#: household stand-in of each (``None``: a pyb-random top-up).
YCB_TRAIN: dict[str, str | None] = {
    "002_master_chef_can": "toy_cylinder",
    "003_cracker_box": "toy_prism",
    "004_sugar_box": "toy_cube",
    "006_mustard_bottle": "duck",
    "007_tuna_fish_can": "torus",
    "008_pudding_box": "domino",
    "010_potted_meat_can": "cube",
    "011_banana": "bunny",
    "019_pitcher_base": "shape_sorter",
    "021_bleach_cleanser": "teddy",
    "024_bowl": "stone",
    "025_mug": "mug",
    "035_power_drill": "soccerball",
    "036_wood_block": "jenga",
    "037_scissors": None,
    "040_large_marker": None,
    "052_extra_large_clamp": "lego",
    "061_foam_brick": "ball",
}
N_EGAD_TRAIN = 120
N_KIT = 152
YCB_TOPUP_RANGE = (0, 100)
KIT_STANDIN_RANGE = (100, 400)

SET_SIZES = {"train": 18 + N_EGAD_TRAIN, "egad-val": 49, "kit": N_KIT,
             "egad-val+kit": 49 + N_KIT, "ycb-train": 18, "egad-train": N_EGAD_TRAIN,
             "household": len(HOUSEHOLD),
             "random-urdfs": len(random_urdf_indices(0, N_RANDOM_URDFS))}


@dataclass(frozen=True)
class ObjectSet:
    """An ordered, named list of objects; meshes load lazily from the records."""

    name: str
    records: tuple[ObjectRecord, ...]
    description: str = ""

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[ObjectRecord]:
        return iter(self.records)

    def __getitem__(self, i: int) -> ObjectRecord:
        return self.records[i]

    @property
    def ids(self) -> list[str]:
        return [r.id for r in self.records]

    def get(self, object_id: str) -> ObjectRecord:
        for r in self.records:
            if r.id == object_id or r.stands_in_for == object_id:
                return r
        raise unknown_name_error(f"object in set '{self.name}'", object_id, self.ids)

    def provenance_summary(self) -> dict:
        """``{"set", "n", "real", "stand_in", "by_source": {source: n}}`` (no mesh is loaded)."""
        by_source: dict[str, int] = {}
        for r in self.records:
            by_source[r.source] = by_source.get(r.source, 0) + 1
        n_real = sum(r.real for r in self.records)
        return {"set": self.name, "n": len(self), "real": n_real, "stand_in": len(self) - n_real,
                "by_source": by_source}

    def manifest(self) -> list[dict]:
        """Per object ``{"id", "source", "real", "stands_in_for"}``, for outputs to record."""
        return [{"id": r.id, "source": r.source, "real": r.real,
                 "stands_in_for": r.stands_in_for} for r in self.records]


def _stand_in(rec: ObjectRecord, for_id: str) -> ObjectRecord:
    return dataclasses.replace(rec, stands_in_for=for_id)


def _ycb_train() -> list[ObjectRecord]:
    real = library_records("ycb")
    topups = iter(random_urdf_indices(*YCB_TOPUP_RANGE))
    out = []
    for name, household in YCB_TRAIN.items():
        rid = f"ycb:{name}"
        if rid in real:
            out.append(real[rid])
            continue
        rec = household_record(household) if household else random_urdf_record(next(topups))
        out.append(_stand_in(rec, rid))
    return out


def _egad_train() -> list[ObjectRecord]:
    real = [r for i, r in sorted(library_records("egad").items()) if i.startswith("egad:train:")]
    real = real[:N_EGAD_TRAIN]
    missing = N_EGAD_TRAIN - len(real)
    stand = [_stand_in(r, f"egad:train:#{len(real) + k}")
             for k, r in enumerate(egad_train_records(missing))] if missing else []
    return real + stand


def _egad_val() -> list[ObjectRecord]:
    real = library_records("egad")
    out = []
    for rec in egad_val_records():
        name = rec.id.rsplit(":", 1)[1]
        rid = f"egad:val:{name}"
        out.append(real[rid] if rid in real else _stand_in(rec, rid))
    return out


def _kit() -> list[ObjectRecord]:
    real = [r for _, r in sorted(library_records("kit").items())][:N_KIT]
    indices = random_urdf_indices(*KIT_STANDIN_RANGE)[:N_KIT - len(real)]
    return real + [_stand_in(random_urdf_record(i), f"kit:#{len(real) + k}")
                   for k, i in enumerate(indices)]


_BUILDERS = {
    "train": lambda: _ycb_train() + _egad_train(),
    "egad-val": _egad_val,
    "kit": _kit,
    "egad-val+kit": lambda: _egad_val() + _kit(),
    "ycb-train": _ycb_train,
    "egad-train": _egad_train,
    "household": lambda: [household_record(n) for n in HOUSEHOLD],
    "random-urdfs": lambda: [random_urdf_record(i) for i in random_urdf_indices(0, N_RANDOM_URDFS)],
}


def list_sets() -> dict[str, str]:
    """``{set name: "description (size)"}`` of the named sets."""
    return {n: f"{SET_DESCRIPTIONS[n]}; {SET_SIZES[n]} objects" for n in _BUILDERS}


def get_object_set(name: str | Path) -> ObjectSet:
    """A named set (see :func:`list_sets`) or a user set from a ``.toml`` file path."""
    text = str(name)
    if is_set_file(text):
        return load_toml_set(text)
    check_set_name(text)
    return ObjectSet(text, tuple(_BUILDERS[text]()), SET_DESCRIPTIONS[text])


# --------------------------------------------------------------------------- TOML user sets

_TOP_KEYS = ("name", "description", "sets", "objects", "meshes")
_MESH_KEYS = ("glob", "units", "scale")


def _file_record(path: Path, rel: str, units: str | None, scale) -> ObjectRecord:
    def load() -> trimesh.Trimesh:
        key = hashlib.sha256(json.dumps({"file": sha256_file(path), "units": units,
                                         "scale": scale, "sanitize": SANITIZE_VERSION},
                                        sort_keys=True).encode()).hexdigest()
        return cache.cached_mesh(key, lambda: load_and_sanitize(path, scale=scale, units=units))

    return ObjectRecord(id=f"file:{rel}", source="file", real=True,
                        provenance={"source": "user mesh file", "original_file": str(path),
                                    "units": units, "scale": scale},
                        loader=load)


def _bad(path: Path, key: str, what: str) -> InputError:
    return InputError(f"{path}: key '{key}': {what}")


def _str_list(path: Path, data: dict, key: str) -> list[str]:
    value = data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise _bad(path, key, "must be a list of strings")
    return value


def load_toml_set(path: str | Path) -> ObjectSet:
    """A user set from a TOML file::

        name = "my-set"                      # optional (default: the file stem)
        description = "..."                  # optional
        sets = ["egad-val"]                  # whole named sets
        objects = ["ycb:025_mug", "pyb-household:duck"]   # object ids
        [[meshes]]                           # mesh files, glob relative to this file's folder
        glob = "meshes/*.obj"
        units = "mm"                         # m | cm | mm | auto (default m)
        scale = 1.0                          # optional extra factor

    Duplicate ids keep their first occurrence. Errors name the file and the key.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: object-set file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: invalid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    for key in data:
        if key not in _TOP_KEYS:
            raise _bad(path, key, f"unknown key{did_you_mean(key, _TOP_KEYS)}; "
                                  f"allowed: {', '.join(_TOP_KEYS)}")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise _bad(path, "name", "must be a non-empty string")
    description = data.get("description", f"user set from {path.name}")
    if not isinstance(description, str):
        raise _bad(path, "description", "must be a string")
    records: list[ObjectRecord] = []
    for i, set_name in enumerate(_str_list(path, data, "sets")):
        if set_name not in _BUILDERS:
            raise _bad(path, f"sets[{i}]", str(unknown_name_error("object set", set_name,
                                                                  _BUILDERS)))
        records += _BUILDERS[set_name]()
    for i, object_id in enumerate(_str_list(path, data, "objects")):
        try:
            records.append(record_for_id(object_id))
        except DdgcBenchError as exc:
            raise _bad(path, f"objects[{i}]", str(exc)) from None
    meshes = data.get("meshes", [])
    if not isinstance(meshes, list) or not all(isinstance(m, dict) for m in meshes):
        raise _bad(path, "meshes", "must be an array of tables ([[meshes]] with glob = ...)")
    for i, entry in enumerate(meshes):
        records += _glob_entry(path, i, entry)
    seen: set[str] = set()
    unique = []
    for r in records:
        if r.id not in seen:
            seen.add(r.id)
            unique.append(r)
    if not unique:
        raise InputError(f"{path}: the set is empty; give 'sets', 'objects' or [[meshes]]")
    return ObjectSet(name, tuple(unique), description)


def _glob_entry(path: Path, i: int, entry: dict) -> list[ObjectRecord]:
    key = f"meshes[{i}]"
    for k in entry:
        if k not in _MESH_KEYS:
            raise _bad(path, f"{key}.{k}", f"unknown key{did_you_mean(k, _MESH_KEYS)}; "
                                           f"allowed: {', '.join(_MESH_KEYS)}")
    pattern = entry.get("glob")
    if not isinstance(pattern, str) or not pattern:
        raise _bad(path, f"{key}.glob", "required: a glob such as 'meshes/*.obj'")
    units = entry.get("units", "m")
    if units not in ("m", "cm", "mm", "auto"):
        raise _bad(path, f"{key}.units", f"must be m, cm, mm or auto, got {units!r}")
    scale = entry.get("scale")
    if scale is not None and (isinstance(scale, bool) or not isinstance(scale, (int, float))
                              or scale <= 0):
        raise _bad(path, f"{key}.scale", f"must be a positive number, got {scale!r}")
    base = path.parent
    try:
        files = sorted(p for p in base.glob(pattern) if p.is_file())
    except (ValueError, NotImplementedError) as exc:
        raise _bad(path, f"{key}.glob", f"invalid glob '{pattern}' ({exc}); use a relative one")
    if not files:
        raise _bad(path, f"{key}.glob", f"'{pattern}' matches no file under {base}")
    out = []
    for f in files:
        rel = f.relative_to(base).with_suffix("").as_posix()
        out.append(_file_record(f, rel, units, scale))
    return out
