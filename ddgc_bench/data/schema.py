"""The HDF5 schema of a dataset shard: every group, dataset and attribute name, and the version.

A shard file holds a contiguous range of scenes of one dataset. Layout (``datasets/README.md``
documents it for users; keep the two in step and bump :data:`SCHEMA_VERSION` on any change a
reader of the previous version could not read)::

    /                         attrs: schema, schema_version, package_version, git_commit, created,
                                     config (JSON), object_set, object_set_manifest (JSON),
                                     shard_index, scene_start, scene_stop
    /scenes/<index:06d>/      attrs: index, seed, level, object_set, stats (JSON), info (JSON),
                                     table_thickness
        rgb                   (H, W, 3) uint8, gzip
        depth                 (H, W) float32 metres along the optical axis, gzip + shuffle
        masks                 (H, W) int16: k object k, -1 background, -2 table, gzip
        object_ids            (K,) str
        object_real           (K,) bool
        world_T_object        (K, 4, 4) float64
        table_plane           (4,) float64 (a, b, c, d), normal up
        table_size            (2,) float64 top-face extent in x, y
        intrinsics            (3, 3) float64
        world_T_camera        (4, 4) float64 (OpenCV optical frame)
        objects/<k>/          attrs: object_id      (only when the scene has grasps)
            grasps/           attrs: n
                world_T_hand (n, 4, 4), object_T_hand (n, 4, 4), dofs (n, 4), joints (n, 8),
                epsilon (n,), volume (n,), collision_free (n,) bool, approach (n, 3),
                roll (n,), standoff (n,), spread (n,)   (gzip + shuffle when large)
                extra/        optional per-grasp numeric arrays (table_collision, ...)

This module writes and reads one scene (:func:`write_scene`, :func:`read_scene`) and the file
attributes; :mod:`ddgc_bench.data.shards` and :mod:`ddgc_bench.data.reader` build on it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import h5py
import numpy as np

from ddgc_bench.errors import DataError
from ddgc_bench.scenes.scene import Scene, Table

SCHEMA_NAME = "ddgc-bench/scene-shard"
SCHEMA_VERSION = 1
MANIFEST_SCHEMA_NAME = "ddgc-bench/dataset"
#: the version of ``manifest.json`` gen writes: 2 lists the stored object meshes (``meshes``),
#: which readers must take object geometry from; 1 (without them) is still read
MANIFEST_SCHEMA_VERSION = 2
MANIFEST_VERSIONS_READ = (1, 2)
MANIFEST_FILE = "manifest.json"
SHARD_PATTERN = "shard-{index:05d}.h5"
SHARD_GLOB = "shard-*.h5"

# file attributes
A_SCHEMA = "schema"
A_SCHEMA_VERSION = "schema_version"
A_PACKAGE_VERSION = "package_version"
A_GIT_COMMIT = "git_commit"
A_CREATED = "created"
A_CONFIG = "config"
A_OBJECT_SET = "object_set"
A_OBJECT_SET_MANIFEST = "object_set_manifest"
A_SHARD_INDEX = "shard_index"
A_SCENE_START = "scene_start"
A_SCENE_STOP = "scene_stop"

# groups
G_SCENES = "scenes"
G_OBJECTS = "objects"
G_GRASPS = "grasps"
G_EXTRA = "extra"

# per-scene attributes
A_INDEX = "index"
A_SEED = "seed"
A_LEVEL = "level"
A_STATS = "stats"
A_INFO = "info"
A_TABLE_THICKNESS = "table_thickness"
A_OBJECT_ID = "object_id"
A_N = "n"

# per-scene datasets
D_RGB = "rgb"
D_DEPTH = "depth"
D_MASKS = "masks"
D_OBJECT_IDS = "object_ids"
D_OBJECT_REAL = "object_real"
D_WORLD_T_OBJECT = "world_T_object"
D_TABLE_PLANE = "table_plane"
D_TABLE_SIZE = "table_size"
D_INTRINSICS = "intrinsics"
D_WORLD_T_CAMERA = "world_T_camera"

#: the image datasets: name -> (dtype, trailing shape after (H, W), compression options)
IMAGES = {
    D_RGB: (np.uint8, (3,), {"compression": "gzip", "compression_opts": 4}),
    D_DEPTH: (np.float32, (), {"compression": "gzip", "compression_opts": 4, "shuffle": True}),
    D_MASKS: (np.int16, (), {"compression": "gzip", "compression_opts": 4}),
}
#: the per-scene arrays that are not images: name -> (dtype, shape; "K" the number of objects)
ARRAYS = {
    D_OBJECT_REAL: (np.bool_, ("K",)),
    D_WORLD_T_OBJECT: (np.float64, ("K", 4, 4)),
    D_TABLE_PLANE: (np.float64, (4,)),
    D_TABLE_SIZE: (np.float64, (2,)),
    D_INTRINSICS: (np.float64, (3, 3)),
    D_WORLD_T_CAMERA: (np.float64, (4, 4)),
}
#: the grasp datasets of one object in a scene: name -> (dtype, trailing shape after (n,))
GRASP_FIELDS = {
    "world_T_hand": (np.float64, (4, 4)),
    "object_T_hand": (np.float64, (4, 4)),
    "dofs": (np.float64, (4,)),
    "joints": (np.float64, (8,)),
    "epsilon": (np.float64, ()),
    "volume": (np.float64, ()),
    "collision_free": (np.bool_, ()),
    "approach": (np.float64, (3,)),
    "roll": (np.float64, ()),
    "standoff": (np.float64, ()),
    "spread": (np.float64, ()),
}
#: every dataset a scene group must hold
SCENE_DATASETS = (*IMAGES, D_OBJECT_IDS, *ARRAYS)
SCENE_ATTRS = (A_INDEX, A_SEED, A_LEVEL, A_STATS)


def scene_key(index: int) -> str:
    """The name of scene ``index``'s group under ``/scenes``."""
    return f"{index:06d}"


def shard_name(index: int) -> str:
    """The file name of shard ``index``."""
    return SHARD_PATTERN.format(index=index)


def _json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=_json_default)


def _json_default(value: Any):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


# --------------------------------------------------------------------------- file attributes

def write_file_attrs(f: h5py.File, attrs: Mapping[str, Any]) -> None:
    """Stamp the schema name and version, then ``attrs`` (dicts/lists are stored as JSON)."""
    f.attrs[A_SCHEMA] = SCHEMA_NAME
    f.attrs[A_SCHEMA_VERSION] = SCHEMA_VERSION
    for key, value in attrs.items():
        f.attrs[key] = _json(value) if isinstance(value, (dict, list, tuple)) else value


def check_file_attrs(f: h5py.File, name: str) -> dict[str, Any]:
    """The file attributes of shard ``f`` (JSON decoded); DataError naming ``name`` when it is not
    a ddgc-bench shard or has a schema version this package cannot read."""
    schema = f.attrs.get(A_SCHEMA)
    if isinstance(schema, bytes):
        schema = schema.decode()
    if schema != SCHEMA_NAME:
        raise DataError(f"{name}: not a ddgc-bench dataset shard (schema attribute "
                        f"{schema!r}, expected {SCHEMA_NAME!r}); regenerate it with `ddgc-bench gen`")
    version = int(f.attrs.get(A_SCHEMA_VERSION, -1))
    if version != SCHEMA_VERSION:
        raise DataError(f"{name}: schema version {version}, this ddgc-bench reads version "
                        f"{SCHEMA_VERSION}; regenerate the dataset or install a matching ddgc-bench")
    out: dict[str, Any] = {}
    for key, value in f.attrs.items():
        if isinstance(value, bytes):
            value = value.decode()
        if key in (A_CONFIG, A_OBJECT_SET_MANIFEST):
            value = json.loads(value)
        elif isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    return out


# --------------------------------------------------------------------------- one scene

def _grasp_arrays(grasps: Any, world_T_object: np.ndarray) -> tuple[dict[str, np.ndarray], dict]:
    """The :data:`GRASP_FIELDS` arrays and the numeric extras of one object's grasps.

    grasps: a ``GraspSet`` (``poses`` in its ``frame``, "world" or "object"; an
    ``extra["object_T_hand"]`` is used as is) or a mapping of the field names.
    world_T_object: ``(4, 4)`` the object's scene pose, relating the two frames.
    """
    if isinstance(grasps, Mapping):
        get = grasps.get
        extras: dict = {}
    else:
        extras = dict(getattr(grasps, "extra", {}) or {})
        frame = getattr(grasps, "frame", "world")
        key = "world_T_hand" if frame == "world" else "object_T_hand"
        values = {key: grasps.poses}
        if "object_T_hand" in extras:
            values["object_T_hand"] = extras.pop("object_T_hand")
        get = lambda k, d=None: values.get(k, getattr(grasps, k, d))  # noqa: E731
    wTo = np.asarray(world_T_object, dtype=np.float64)
    world_T_hand, object_T_hand = get("world_T_hand"), get("object_T_hand")
    if world_T_hand is None and object_T_hand is None:
        world_T_hand = get("poses")
    if world_T_hand is None:
        object_T_hand = np.asarray(object_T_hand, dtype=np.float64).reshape(-1, 4, 4)
        world_T_hand = wTo[None] @ object_T_hand
    world_T_hand = np.asarray(world_T_hand, dtype=np.float64).reshape(-1, 4, 4)
    if object_T_hand is None:
        object_T_hand = np.linalg.inv(wTo)[None] @ world_T_hand
    n = len(world_T_hand)
    out = {"world_T_hand": world_T_hand, "object_T_hand": object_T_hand}
    for name, (dtype, trail) in GRASP_FIELDS.items():
        value = out.get(name, get(name))
        if value is None:
            value = np.zeros((n, *trail), dtype=dtype)
        out[name] = np.asarray(value, dtype=dtype).reshape(n, *trail)
    extras = {k: np.asarray(v) for k, v in extras.items()
              if np.asarray(v).dtype.kind in "biuf" and len(v) == n}
    return out, extras


def _grasp_opts(arr: np.ndarray) -> dict:
    """Compression of a grasp array: gzip + shuffle once it is big enough to gain from it."""
    if arr.size < 256:
        return {}
    return {"compression": "gzip", "compression_opts": 4, "shuffle": True, "chunks": True}


def write_scene(f: h5py.File, scene: Scene) -> h5py.Group:
    """Write ``scene`` as ``/scenes/<index:06d>``; return the group."""
    g = f.require_group(G_SCENES).create_group(scene_key(scene.index))
    g.attrs[A_INDEX] = int(scene.index)
    g.attrs[A_SEED] = np.uint64(scene.seed)
    g.attrs[A_LEVEL] = int(scene.level)
    g.attrs[A_OBJECT_SET] = scene.object_set
    g.attrs[A_STATS] = _json(scene.stats)
    g.attrs[A_INFO] = _json(getattr(scene, "info", {}) or {})
    g.attrs[A_TABLE_THICKNESS] = float(scene.table.thickness)
    h, w = np.asarray(scene.depth).shape[:2]
    for name, (dtype, trail, opts) in IMAGES.items():
        arr = np.ascontiguousarray(getattr(scene, name), dtype=dtype)
        if arr.shape != (h, w, *trail):
            raise ValueError(f"scene {scene.index}: {name} has shape {arr.shape}, "
                             f"expected {(h, w, *trail)}")
        g.create_dataset(name, data=arr, chunks=arr.shape, **opts)
    g.create_dataset(D_OBJECT_IDS, data=np.array(scene.object_ids, dtype=object),
                     dtype=h5py.string_dtype())
    values = {D_OBJECT_REAL: scene.object_real, D_WORLD_T_OBJECT: scene.world_T_object,
              D_TABLE_PLANE: scene.table.plane, D_TABLE_SIZE: np.asarray(scene.table.size),
              D_INTRINSICS: scene.intrinsics, D_WORLD_T_CAMERA: scene.world_T_camera}
    k = len(scene.object_ids)
    for name, (dtype, shape) in ARRAYS.items():
        shape = tuple(k if s == "K" else s for s in shape)
        g.create_dataset(name, data=np.asarray(values[name], dtype=dtype).reshape(shape))
    wTo = np.asarray(scene.world_T_object, dtype=np.float64).reshape(k, 4, 4)
    for obj, grasps in sorted(scene.grasps.items()):
        og = g.require_group(G_OBJECTS).create_group(str(int(obj)))
        og.attrs[A_OBJECT_ID] = scene.object_ids[int(obj)]
        gg = og.create_group(G_GRASPS)
        arrays, extras = _grasp_arrays(grasps, wTo[int(obj)])
        gg.attrs[A_N] = len(arrays["world_T_hand"])
        for name, arr in arrays.items():
            gg.create_dataset(name, data=arr, **_grasp_opts(arr))
        if extras:
            eg = gg.create_group(G_EXTRA)
            for name, arr in sorted(extras.items()):
                eg.create_dataset(name, data=arr, **_grasp_opts(arr))
    return g


def _attr(g: h5py.Group, key: str, where: str):
    if key not in g.attrs:
        raise DataError(f"{where}: missing attribute '{key}'; the file is corrupt, regenerate it")
    value = g.attrs[key]
    return value.decode() if isinstance(value, bytes) else value


def read_grasp_arrays(g: h5py.Group) -> dict[int, dict[str, Any]]:
    """``{object index: {field: array, "extra": {name: array}, "object_id": str}}`` of the grasps
    stored in scene group ``g``."""
    out = {}
    if G_OBJECTS in g:
        for key, og in g[G_OBJECTS].items():
            gg = og[G_GRASPS]
            d: dict[str, Any] = {name: gg[name][()] for name in GRASP_FIELDS if name in gg}
            d["extra"] = {k: v[()] for k, v in gg[G_EXTRA].items()} if G_EXTRA in gg else {}
            oid = og.attrs.get(A_OBJECT_ID, "")
            d["object_id"] = oid.decode() if isinstance(oid, bytes) else str(oid)
            out[int(key)] = d
    return out


def read_scene(g: h5py.Group, where: str, images: bool = True, grasp_factory=None) -> Scene:
    """The :class:`Scene` stored in group ``g`` (``where`` names it in errors).

    images: False leaves ``rgb``, ``depth``, ``masks`` as empty ``(0, 0[, 3])`` arrays (fast
    summaries). grasp_factory: builds the per-object grasp value from its field dict (default:
    keep the dict).
    """
    try:
        for name in SCENE_DATASETS:
            if name not in g:
                raise DataError(f"{where}: missing dataset '{name}'; the file is corrupt, "
                                "regenerate it")
        if images:
            rgb, depth, masks = g[D_RGB][()], g[D_DEPTH][()], g[D_MASKS][()]
        else:
            rgb = np.zeros((0, 0, 3), np.uint8)
            depth = np.zeros((0, 0), np.float32)
            masks = np.zeros((0, 0), np.int16)
        ids = [s.decode() if isinstance(s, bytes) else str(s) for s in g[D_OBJECT_IDS][()]]
        plane = g[D_TABLE_PLANE][()]
        size = g[D_TABLE_SIZE][()]
        table = Table(height=float(-plane[3]), size=(float(size[0]), float(size[1])),
                      thickness=float(g.attrs.get(A_TABLE_THICKNESS, Table.thickness)))
        grasps = read_grasp_arrays(g)
        if grasp_factory is not None:
            grasps = {k: grasp_factory(v) for k, v in grasps.items()}
        return Scene(index=int(_attr(g, A_INDEX, where)), seed=int(_attr(g, A_SEED, where)),
                     level=int(_attr(g, A_LEVEL, where)),
                     object_set=str(g.attrs.get(A_OBJECT_SET, "")), object_ids=ids,
                     object_real=g[D_OBJECT_REAL][()].astype(bool),
                     world_T_object=g[D_WORLD_T_OBJECT][()], table=table,
                     intrinsics=g[D_INTRINSICS][()], world_T_camera=g[D_WORLD_T_CAMERA][()],
                     rgb=rgb, depth=depth, masks=masks,
                     stats=json.loads(_attr(g, A_STATS, where)), grasps=grasps,
                     info=json.loads(g.attrs.get(A_INFO, "{}")))
    except DataError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise DataError(f"{where}: cannot read the scene ({exc}); the file is corrupt, "
                        "regenerate it") from None
