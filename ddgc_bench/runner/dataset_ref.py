"""What a results folder (``run.json``, ``clear.json``) records of the dataset it was made on,
and resuming it when that dataset has moved.

A folder records its dataset's path (absolute, symlinks kept as the user sees them), its
**identity** (sha256 of :func:`~ddgc_bench.data.manifest.identity_of`: the gen config, the object
set's name and the digest of its objects, what defines the scenes), its object set and its
stored meshes. A resume names the dataset again with ``--data``:

* at the same place with the same identity: it resumes, as always;
* at another path (a moved or copied dataset, the same one regenerated elsewhere, a relative
  path from another working directory): it resumes when the dataset there is the same one, and
  the folder records the move (``dataset.moves``) and the new path. "The same one" is: the
  same identity (where the folder recorded one; folders made before they did are checked
  without it), the same object set, objects and stored meshes, and every finished record's
  scene holding the same object at the same place (its ``object_id``);
* anything else is refused with one line naming the difference: its results are never mixed
  with another dataset's.

The same check (:func:`dataset_problem`) serves ``ddgc-bench verify RESULTS``
(:mod:`ddgc_bench.runner.verify`) and ``export --run R --data D``; a report finds a moved
dataset with :func:`locate_dataset`.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Callable, Iterable

from ddgc_bench.errors import InputError

log = logging.getLogger(__name__)

#: what a finished unit says it scored: ``(scene index, object index in the scene, object id)``
Placement = tuple[int, int, str]


def dataset_identity(ds) -> str:
    """sha256 (hex) of the identity of open dataset ``ds`` (``ds.config``, ``ds.object_set``,
    ``ds.set_manifest``): what gen itself requires to match for a resume."""
    from ddgc_bench.data.manifest import identity_of

    ident = identity_of(ds.config.to_json(), ds.object_set, ds.set_manifest)
    return hashlib.sha256(json.dumps(ident, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def dataset_path(data: str | os.PathLike) -> str:
    """``data`` as an absolute path, normalised but with its symlinks kept (so a dataset linked
    into a checkout is recorded, and shown, where the user put it)."""
    return os.path.abspath(os.fspath(data))


def dataset_record(ds, data: str | os.PathLike, **extra) -> dict:
    """``run.json``'s and ``clear.json``'s ``dataset``: path, identity, object set, scenes, the
    set's manifest, the stored meshes ``{object id: sha256}`` and ``extra``."""
    meshes = {"meshes": {oid: e["sha256"] for oid, e in sorted(ds.meshes.items())}} if ds.meshes else {}
    return {"path": dataset_path(data), "identity": dataset_identity(ds), "object_set": ds.object_set,
            "scenes": len(ds), "object_set_manifest": ds.set_manifest, **meshes, **extra}


def shown_path(path: str) -> str:
    """``path`` as a report or a check shows it: relative to the working directory when it lies
    inside it (``datasets/kit-400``, not this machine's absolute path), else as it is."""
    p = Path(path)
    if not p.is_absolute():
        return path
    try:
        return str(p.relative_to(Path.cwd()))
    except ValueError:
        return path


def same_place(a: str | None, b: str | None) -> bool:
    """Whether two recorded dataset paths name one folder (through symlinks)."""
    if not a or not b:
        return False
    return a == b or Path(a).resolve() == Path(b).resolve()


def record_difference(there: dict, now: dict) -> str | None:
    """How the dataset recorded as ``there`` differs from ``now`` (both :func:`dataset_record`
    dicts), None when nothing recorded differs. A folder made before identities were recorded
    has none, and is compared on the rest."""
    from ddgc_bench.data.manifest import set_digest

    if there.get("identity") and there["identity"] != now["identity"]:
        return (f"identity {there['identity'][:12]} there, {now['identity'][:12]} here: another gen "
                "configuration or other objects")
    if there.get("object_set") != now["object_set"]:
        return f"object set {there.get('object_set')!r} there, {now['object_set']!r} here"
    objects = there.get("object_set_manifest") or []
    if set_digest(objects) != set_digest(now["object_set_manifest"]):
        ids = sorted({o.get("id") for o in objects} ^ {o.get("id") for o in now["object_set_manifest"]})
        return f"the set's objects differ ({', '.join(map(str, ids[:3])) or 'the same ids, other sources or meshes'})"
    a, b = there.get("meshes") or {}, now.get("meshes") or {}
    if a != b:
        changed = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        return f"other stored meshes ({', '.join(changed[:3])})"
    return None


def placement_difference(data: str | os.PathLike, placements: Iterable[Placement]) -> str | None:
    """The first finished record whose scene in dataset ``data`` is missing or holds another
    object at its place, None when all agree."""
    from ddgc_bench.data.reader import open_dataset

    wanted: dict[int, dict[int, str]] = {}
    for scene, k, oid in placements:
        wanted.setdefault(int(scene), {})[int(k)] = str(oid)
    with open_dataset(data) as ds:
        have = set(ds.indices)
        for scene in sorted(wanted):
            if scene not in have:
                return f"scene {scene} of the results is not in it"
            ids = ds.object_ids(scene)
            for k, oid in sorted(wanted[scene].items()):
                here = ids[k] if k < len(ids) else None
                if here != oid:
                    return f"scene {scene} object {k} is {here} here, {oid} in the results"
    return None


def dataset_problem(recorded: dict, data: str | os.PathLike,
                    placements: Callable[[], Iterable[Placement]]) -> str | None:
    """How the dataset at ``data`` differs from the one a results folder recorded (its
    ``dataset``, and ``placements()`` of its finished units), None when it is the same one;
    an unreadable dataset is a difference too."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.errors import DdgcBenchError

    try:
        with open_dataset(data) as ds:
            now = dataset_record(ds, data)
        return record_difference(recorded, now) or placement_difference(data, placements())
    except DdgcBenchError as exc:
        return str(exc)


def follow_dataset(out: Path, doc: dict, key: dict, now: dict,
                   placements: Callable[[], Iterable[Placement]] | None = None) -> None:
    """Check, on resume of folder ``out`` (its document ``doc``, asked for with run key ``key``
    on the dataset recorded as ``now``, a :func:`dataset_record`), that the dataset is the one
    ``doc`` was made on; see the module notes. When it is, at another path or named otherwise,
    ``doc`` is brought up to date (``config.data``, ``dataset.path``, ``dataset.identity``, a
    ``dataset.moves`` entry) for the caller to write. ``placements()``: the finished units'
    :data:`Placement` s. Other key fields that differ are left to the caller's refusal."""
    from ddgc_bench.data.manifest import now_iso

    there = doc.setdefault("dataset", {})
    others_equal = ({k: v for k, v in doc["config"].items() if k != "data"}
                    == {k: v for k, v in key.items() if k != "data"})
    moved = not same_place(there.get("path"), now["path"])
    if not others_equal and (moved or doc["config"].get("data") != key.get("data")):
        return
    problem = record_difference(there, now)
    if problem is None and moved and placements is not None:
        problem = placement_difference(now["path"], placements())
    if problem is not None:
        was = there.get("path") or doc["config"].get("data")
        if moved:
            raise InputError(f"{out}: was made on the dataset {was}; {now['path']} is another dataset "
                             f"({problem}); give --data the dataset it was made on, or choose another --out")
        raise InputError(f"{out}: was made on the dataset {was}, and the dataset there has changed "
                         f"({problem}); choose another --out, or delete the folder to redo it on this dataset")
    if moved:
        log.warning("%s: its dataset was at %s and is now at %s; it is the same dataset, so the folder "
                    "resumes and records the move", out, there.get("path"), now["path"])
        there.setdefault("moves", []).append({"from": there.get("path"), "to": now["path"], "at": now_iso()})
    there["path"] = now["path"]  # also the same folder named as the user now names it (a symlink kept)
    there["identity"] = now["identity"]
    doc["config"]["data"] = key.get("data")


def locate_dataset(recorded: str, data: str, identity: str | None) -> str:
    """The dataset a results folder recorded at ``recorded`` (given as ``--data data``, with
    ``identity``): ``recorded`` while it exists, else ``data`` (relative to the working
    directory) when a dataset of that identity is there (a folder without an identity: any
    dataset), else ``recorded``. For reading a moved dataset's scenes and manifest in a report;
    a resume records the move itself (:func:`follow_dataset`)."""
    from ddgc_bench.data.schema import MANIFEST_FILE

    if Path(recorded).exists() or not data or same_place(recorded, dataset_path(data)):
        return recorded
    try:
        stamp = (Path(data) / MANIFEST_FILE).stat().st_mtime_ns
    except OSError:
        return recorded
    found = _identity_at(dataset_path(data), stamp)
    return dataset_path(data) if found is not None and identity in (None, found) else recorded


@functools.lru_cache(maxsize=64)
def _identity_at(path: str, stamp: int) -> str | None:
    """:func:`dataset_identity` of the dataset folder ``path`` whose manifest has modification
    time ``stamp`` (the cache key), None when it cannot be read."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.errors import DdgcBenchError

    try:
        with open_dataset(path) as ds:
            return dataset_identity(ds)
    except (DdgcBenchError, OSError):
        return None
