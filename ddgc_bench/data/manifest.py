"""A dataset's configuration, its fixed layout of scenes into shards, scene seeds, and the
``manifest.json`` that records which shards are finished (with their sha256).

The layout is a pure function of the configuration: scene ``i`` has level
``levels[i // scenes_per_level]`` and seed :func:`scene_seed` ``(seed, i)``; shard ``s`` holds
scenes ``[s * scenes_per_shard, min((s + 1) * scenes_per_shard, n))``. Which worker makes a
shard, or in which order, changes nothing in the content.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import hashlib
import json
import logging
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ddgc_bench.config import DEFAULT_QUALITY, check_friction
from ddgc_bench.errors import DataError, InputError
from ddgc_bench.io import atomic_write_text
from ddgc_bench.version import __version__

from .schema import (MANIFEST_FILE, MANIFEST_SCHEMA_NAME, MANIFEST_SCHEMA_VERSION,
                     MANIFEST_VERSIONS_READ, shard_name)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GenConfig:
    """What defines a dataset's content (the manifest's ``config``; two runs with equal configs
    make identical scenes).

    object_set: a named set or a TOML set file path; levels: objects per scene, one level after the
    other; scene: the scene generator's own settings (``SceneConfig`` fields), JSON-able;
    grasp_params: the canonical grasp sampling (``CanonicalParams`` fields; {} = its defaults);
    grasp_labels: what the stored grasp labels mean, filled in by ``gen`` when grasps are on
    (:data:`GRASP_LABELS`: in-scene, as the harness scores); ``""`` in a dataset made before
    labels were in-scene (object-alone ε and DOFs), which ``gen`` does not resume and training
    refuses (:func:`check_grasp_labels`); friction: the μ of the grasps' ε, object-alone and
    in-scene (``--friction``; default the harness's, as in every dataset made before the option).
    """

    object_set: str = "egad-val"
    levels: tuple[int, ...] = (1, 2, 3, 4)
    scenes_per_level: int = 100
    seed: int = 0
    image_size: int = 256
    scenes_per_shard: int = 10
    grasps: bool = True
    scene: dict = field(default_factory=dict)
    grasp_params: dict = field(default_factory=dict)
    grasp_labels: str = ""
    friction: float = DEFAULT_QUALITY.mu

    def __post_init__(self) -> None:
        if not self.levels or any(int(k) < 1 for k in self.levels):
            raise InputError(f"--levels {','.join(map(str, self.levels))}: give positive object "
                             "counts, e.g. --levels 1,2,3,4")
        for name in ("scenes_per_level", "scenes_per_shard", "image_size"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"--{name.replace('_', '-')} {getattr(self, name)}: must be at "
                                 "least 1")
        if int(self.seed) < 0:
            raise InputError(f"--seed {self.seed}: must be a non-negative integer")
        object.__setattr__(self, "levels", tuple(int(k) for k in self.levels))
        object.__setattr__(self, "friction", check_friction(self.friction))

    @property
    def n_scenes(self) -> int:
        return len(self.levels) * self.scenes_per_level

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["levels"] = list(self.levels)
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> GenConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: (tuple(v) if k == "levels" else v) for k, v in d.items() if k in known})


#: the meaning of the grasp labels ``gen`` stores now (see :mod:`ddgc_bench.grasps.transfer`):
#: DOFs, joints, ε and collision-free of each grasp closed in its scene exactly as the harness
#: closes and scores it. Change it whenever that meaning changes.
GRASP_LABELS = "in-scene-harness-v1"


def check_grasp_labels(config: GenConfig, where) -> None:
    """DataError naming ``where`` when the dataset ``config`` describes has grasp labels of
    another meaning than :data:`GRASP_LABELS` (one made by an older ddgc-bench)."""
    if config.grasps and config.grasp_labels != GRASP_LABELS:
        made = config.grasp_labels or "object-alone, made before in-scene labels"
        raise DataError(f"{where}: its grasp labels are '{made}', this ddgc-bench learns from "
                        f"'{GRASP_LABELS}' (closed in the scene as the harness scores); regenerate "
                        "it with `ddgc-bench gen ... --overwrite` (or into a new --out)")


def scene_seed(root_seed: int, index: int) -> int:
    """The seed of scene ``index``: a 64-bit draw of ``SeedSequence(root_seed, spawn_key=(index,))``
    (the ``index``-th child of the root), independent of workers and order."""
    ss = np.random.SeedSequence(int(root_seed), spawn_key=(int(index),))
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def scene_level(config: GenConfig, index: int) -> int:
    """The number of objects in scene ``index``."""
    return config.levels[index // config.scenes_per_level]


def shard_ranges(config: GenConfig) -> list[tuple[int, int]]:
    """``[(start, stop)]`` scene-index range of each shard."""
    n, per = config.n_scenes, config.scenes_per_shard
    return [(s, min(s + per, n)) for s in range(0, n, per)]


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """The git commit of the package's checkout, with ``+dirty`` appended when tracked files
    differ from it (as ``git describe --dirty``), or ``""`` when it is not in a checkout."""
    root = Path(__file__).resolve().parents[2]
    try:
        res = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=False)
        if res.returncode != 0:
            return ""
        st = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                            capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return ""
    dirty = st.returncode == 0 and st.stdout.strip() != ""
    return res.stdout.strip() + ("+dirty" if dirty else "")


def now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def set_digest(set_manifest: list[dict]) -> str:
    """sha256 of an object-set manifest (ids and real/stand-in), to detect a changed set."""
    return hashlib.sha256(json.dumps(set_manifest, sort_keys=True).encode()).hexdigest()


_WORKER_SETS: dict[str, Any] = {}


def set_difference(ours: list[dict], theirs: list[dict], limit: int = 3) -> str:
    """What differs between two object-set manifests, for an error line: ``"3 objects real
    (imported) there, stand-ins here: egad:val:A0, egad:val:A1, egad:val:A2"``, ..."""
    mine = {(o.get("stands_in_for") or o["id"]): o for o in ours}
    there = {(o.get("stands_in_for") or o["id"]): o for o in theirs}
    imported = [k for k, o in there.items() if o.get("real") and not (mine.get(k) or {}).get("real")]
    extra = [k for k, o in mine.items() if o.get("real") and not (there.get(k) or {}).get("real")]
    parts = []
    for ids, what in ((imported, "imported there but not in this worker's object library "
                                 "(stand-ins here)"),
                      (extra, "imported in this worker's library but stand-ins there")):
        if ids:
            more = f" and {len(ids) - limit} more" if len(ids) > limit else ""
            parts.append(f"{len(ids)} objects {what}: {', '.join(ids[:limit])}{more}")
    if not parts:
        gone = sorted(set(there) ^ set(mine))
        parts.append(f"other objects ({', '.join(gone[:limit])}{' ...' if len(gone) > limit else ''})"
                     if gone else "other object ids or sources (another ddgc-bench version)")
    return "; ".join(parts)


def worker_object_set(name: str, digest: str | None = None, expected: list[dict] | None = None):
    """The object set ``name``, loaded once per process (the one cache of gen's and run's
    workers); with ``digest`` checked against the parent's manifest (:func:`set_digest`), so a
    worker with other meshes fails with one line instead of making other data: with the
    parent's set manifest ``expected`` the line names the objects that differ (typically
    meshes imported with ``ddgc-bench objects import`` on the client but not on the worker)."""
    import socket

    from ddgc_bench.objects import get_object_set

    if name not in _WORKER_SETS:
        try:
            _WORKER_SETS[name] = get_object_set(name)
        except InputError as exc:
            raise InputError(f"object set '{name}' on {socket.gethostname()} (a worker): {exc}; a "
                             "set file and its meshes must be at the same path on every worker"
                             ) from None
    objset = _WORKER_SETS[name]
    if digest is not None and set_digest(objset.manifest()) != digest:
        what = (set_difference(objset.manifest(), expected) if expected is not None else
                "other imported meshes or another ddgc-bench version")
        raise DataError(f"object set '{name}' differs on {socket.gethostname()} (a worker) from the "
                        f"one in the manifest ({what}); import the same objects on every worker "
                        "(`ddgc-bench objects import`, or one DDGC_BENCH_HOME on a shared disk) "
                        "or run with --workers on this machine")
    return objset


def identity_of(config_json: dict[str, Any], set_name: str, set_manifest: list[dict]) -> dict[str, Any]:
    """What defines a dataset's content: the config (as JSON), the set's name and the digest of
    its objects. The manifest and every shard file record it; :func:`describe_mismatch` compares
    two."""
    return {**GenConfig.from_json(config_json).to_json(), "object_set": set_name,
            "objects": set_digest(set_manifest)}


def manifest_digest(doc: dict[str, Any]) -> str:
    """sha256 of a manifest's JSON content without its ``digest`` key (sorted keys, compact), so a
    manifest edited by hand no longer matches the digest it carries."""
    body = {k: v for k, v in doc.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass
class Manifest:
    """The contents of ``manifest.json``.

    shards: per shard ``{"index", "file", "scenes": [start, stop], "sha256": str | None,
    "bytes": int | None, "stats": dict | None, "finished": iso time | None}``; a shard is
    finished when its ``sha256`` is set.
    canonical: the canonical grasp artifact (:mod:`ddgc_bench.data.canonical`), per object id
    ``{"file": "canonical/<key>.npz", "key", "sha256", "grasps": n}``; empty in a dataset
    without grasps or made before datasets carried it.
    meshes: the stored object meshes (:mod:`ddgc_bench.data.meshes`), per object id ``{"file":
    "meshes/<sha256>.npz", "sha256", "bytes", "content_key", "vertices", "faces", "source",
    "real", "stands_in_for", "scale", "provenance"}``; empty in a dataset made before datasets
    carried them (schema version 1).
    """

    config: GenConfig
    set_name: str
    set_manifest: list[dict]
    shards: list[dict]
    created: str = field(default_factory=now_iso)
    updated: str = ""
    package_version: str = __version__
    git_commit: str = ""
    schema_version: int = MANIFEST_SCHEMA_VERSION
    canonical: dict = field(default_factory=dict)
    meshes: dict = field(default_factory=dict)
    #: the wall time of each ``gen`` that made shards here (:class:`~ddgc_bench.jobs.ledger.Sitting`)
    sittings: list = field(default_factory=list)
    #: the sitting in progress, brought up to date by :meth:`save`; not written
    sitting: Any = None
    #: what :func:`load_manifest` found wrong in the file itself (digest, layout); not written
    problems: list[str] = field(default_factory=list)
    #: read from a manifest written before manifests carried their digest
    legacy: bool = False

    @classmethod
    def new(cls, config: GenConfig, set_name: str, set_manifest: list[dict]) -> Manifest:
        shards = [{"index": i, "file": shard_name(i), "scenes": [a, b], "sha256": None,
                   "bytes": None, "stats": None, "finished": None}
                  for i, (a, b) in enumerate(shard_ranges(config))]
        return cls(config, set_name, set_manifest, shards, git_commit=git_commit())

    @property
    def n_scenes(self) -> int:
        return self.config.n_scenes

    def finished(self) -> list[dict]:
        return [s for s in self.shards if s["sha256"]]

    def identity(self) -> dict[str, Any]:
        """What must match for a rerun to resume this dataset."""
        return identity_of(self.config.to_json(), self.set_name, self.set_manifest)

    def to_json(self) -> dict[str, Any]:
        """The manifest's JSON content (without its digest, which :meth:`save` adds)."""
        return {"schema": MANIFEST_SCHEMA_NAME, "schema_version": self.schema_version,
                "package_version": self.package_version, "git_commit": self.git_commit,
                "created": self.created, "updated": self.updated,
                "config": self.config.to_json(),
                "object_set": {"name": self.set_name, "objects": self.set_manifest},
                "n_scenes": self.n_scenes, "shards": self.shards,
                "canonical": {k: self.canonical[k] for k in sorted(self.canonical)},
                "meshes": {k: self.meshes[k] for k in sorted(self.meshes)},
                **({"sittings": self.sittings} if self.sittings else {})}

    def save(self, directory: Path) -> None:
        """Write ``directory/manifest.json`` atomically."""
        self.updated = now_iso()
        if self.sitting is not None:
            self.sitting.tick()
        doc = self.to_json()
        doc["digest"] = manifest_digest(doc)
        atomic_write_text(Path(directory) / MANIFEST_FILE,
                          json.dumps(doc, indent=1, sort_keys=False) + "\n")
        self.problems, self.legacy = [], False

    def layout_problems(self, path: Path) -> list[str]:
        """One line per shard entry whose index, file or scene range is not the layout of the
        configuration (each such entry would read the wrong scenes)."""
        layout = shard_ranges(self.config)
        bad = []
        if len(self.shards) != len(layout):
            bad.append(f"{path}: lists {len(self.shards)} shards, its configuration makes "
                       f"{len(layout)}")
        for i, (entry, (a, b)) in enumerate(zip(self.shards, layout)):
            want = {"index": i, "file": shard_name(i), "scenes": [a, b]}
            got = {k: entry.get(k) for k in want}
            got["scenes"] = list(got["scenes"]) if isinstance(got["scenes"], (list, tuple)) else got["scenes"]
            for key in (k for k in want if got[k] != want[k]):
                bad.append(f"{path}: shard {i} has {key} {got[key]}, its configuration gives "
                           f"{want[key]}")
        return bad


def load_manifest(directory: Path) -> Manifest:
    """Read ``directory/manifest.json``; DataError naming it when it is not a dataset manifest.

    What is wrong with a readable manifest itself (a digest that does not match its content: it
    was edited; shard entries off the configuration's layout) is listed in its ``problems``
    rather than raised, so that ``verify`` can name it and ``gen`` can rebuild the manifest.
    A manifest without a digest (written before manifests carried one) is read as ``legacy``.
    """
    path = Path(directory) / MANIFEST_FILE
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{directory}: no {MANIFEST_FILE}; not a ddgc-bench dataset folder "
                        "(make one with `ddgc-bench gen`)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: unreadable manifest ({exc}); regenerate with `ddgc-bench gen "
                        "--overwrite`") from None
    if not isinstance(d, dict) or d.get("schema") != MANIFEST_SCHEMA_NAME:
        raise DataError(f"{path}: not a ddgc-bench dataset manifest; pick another folder or "
                        "regenerate with `ddgc-bench gen --overwrite`")
    if d.get("schema_version") not in MANIFEST_VERSIONS_READ:
        raise DataError(f"{path}: schema version {d.get('schema_version')}, this ddgc-bench reads "
                        f"versions {', '.join(map(str, MANIFEST_VERSIONS_READ))}; regenerate the "
                        "dataset or install a matching ddgc-bench")
    try:
        m = Manifest(config=GenConfig.from_json(d["config"]), set_name=d["object_set"]["name"],
                     set_manifest=d["object_set"]["objects"], shards=list(d["shards"]),
                     created=d.get("created", ""), updated=d.get("updated", ""),
                     package_version=d.get("package_version", ""),
                     git_commit=d.get("git_commit", ""), schema_version=d["schema_version"],
                     canonical=dict(d.get("canonical") or {}), meshes=dict(d.get("meshes") or {}),
                     sittings=[e for e in d.get("sittings") or [] if isinstance(e, dict)])
        for oid, e in m.canonical.items():
            if not (isinstance(e, dict) and isinstance(e.get("file"), str) and isinstance(e.get("key"), str)):
                raise TypeError(f"canonical entry {oid!r}: {e!r} is not {{file, key, sha256, grasps}}")
        for oid, e in m.meshes.items():
            if not (isinstance(e, dict) and all(isinstance(e.get(k), str) for k in ("file", "sha256", "content_key"))):
                raise TypeError(f"meshes entry {oid!r} is not {{file, sha256, content_key, ...}}")
        for e in m.shards:
            scenes = e.get("scenes") if isinstance(e, dict) else None
            if not (isinstance(scenes, list) and len(scenes) == 2
                    and all(isinstance(v, int) for v in scenes) and isinstance(e.get("file"), str)):
                raise TypeError(f"shard entry {e!r} is not {{index, file, scenes: [start, stop], ...}}")
        m.problems = m.layout_problems(path)
    except (KeyError, TypeError, ValueError, InputError) as exc:
        raise DataError(f"{path}: malformed manifest ({exc}); regenerate with `ddgc-bench gen "
                        "--overwrite`") from None
    m.legacy = "digest" not in d
    if not m.legacy and d["digest"] != manifest_digest(d):
        m.problems.append(f"{path}: edited or damaged (its content does not match the "
                             "digest it carries)")
    if d.get("n_scenes", m.n_scenes) != m.n_scenes:
        m.problems.append(f"{path}: says {d.get('n_scenes')} scenes, its configuration makes "
                          f"{m.n_scenes}")
    return m


def describe_mismatch(old: dict[str, Any], new: dict[str, Any]) -> str:
    """``"seed 0 ≠ 1, image_size 64 ≠ 128"`` for the keys that differ."""
    parts = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if a != b:
            if key == "objects":
                parts.append("object set contents differ")
            elif key == "grasp_labels":
                parts.append(f"grasp labels '{a or 'object-alone (older ddgc-bench)'}' ≠ '{b or 'none'}' "
                             "(the meaning of stored labels changed; regenerate)")
            elif key in ("scene", "grasp_params"):
                diff = sorted(k for k in set(a or {}) | set(b or {}) if (a or {}).get(k) != (b or {}).get(k))
                parts.append(f"{key.replace('_', ' ')} {', '.join(diff)} differ")
            else:
                fmt = lambda v: ",".join(map(str, v)) if isinstance(v, (list, tuple)) else str(v)  # noqa: E731
                parts.append(f"{key} {fmt(a)} ≠ {fmt(b)}")
    return ", ".join(parts)
