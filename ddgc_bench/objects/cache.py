"""Content-keyed cache of derived object data under :func:`ddgc_bench.paths.cache_dir`.

Derived data (stable poses, SDF grids, surface samples) is keyed by the sha256 of the sanitised
mesh's vertex and face bytes, the derivation parameters and :data:`CACHE_SCHEMA`, so a mesh that
changes by one vertex gets a new key and is never served stale data. Sanitised meshes of embedded
and generated sources are keyed by their inputs (file bytes, scale, generator source and seed),
which makes listing a set the second time fast.

Layout: ``<cache>/objects/<kind>/<key[:2]>/<key>.npz`` (``.json`` for small records), written
atomically; an unreadable entry is recomputed and replaced.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from ddgc_bench.geometry.sdf import DEFAULT_RESOLUTION, SDF_METHOD, SdfGrid, compute_sdf_grid
from ddgc_bench.io import atomic_path, atomic_write_text
from ddgc_bench.paths import cache_dir

log = logging.getLogger(__name__)

#: Bump when anything cached here changes meaning; old entries are then ignored.
CACHE_SCHEMA = 1


def mesh_content_key(mesh: trimesh.Trimesh) -> str:
    """sha256 (hex) of the mesh's ``vertices (n, 3) float64`` and ``faces (m, 3) int64`` bytes."""
    h = hashlib.sha256()
    h.update(f"ddgc-mesh-v{CACHE_SCHEMA}".encode())
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    h.update(np.asarray(v.shape, dtype=np.int64).tobytes())
    h.update(v.tobytes())
    h.update(np.asarray(f.shape, dtype=np.int64).tobytes())
    h.update(f.tobytes())
    return h.hexdigest()


def derived_key(content_key: str, kind: str, **params) -> str:
    """Key of one derived item: content key + kind + sorted params + schema version."""
    text = json.dumps({"mesh": content_key, "kind": kind, "params": params,
                       "schema": CACHE_SCHEMA}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def entry_path(kind: str, key: str, suffix: str = ".npz") -> Path:
    return cache_dir() / "objects" / kind / key[:2] / f"{key}{suffix}"


def cached_arrays(kind: str, key: str,
                  compute: Callable[[], dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Load the arrays stored under ``(kind, key)``, or compute, store atomically and return them."""
    path = entry_path(kind, key)
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as data:
                return {k: data[k] for k in data.files}
        except Exception as exc:  # noqa: BLE001 - a broken cache entry is rebuilt, not fatal
            log.warning("cache entry %s unreadable (%s); recomputing", path, exc)
    arrays = compute()
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.getvalue())
    return arrays


def cached_json(kind: str, key: str, compute: Callable[[], object]) -> object:
    """Like :func:`cached_arrays` for a small JSON-serialisable value."""
    path = entry_path(kind, key, ".json")
    if path.is_file():
        try:
            return json.loads(path.read_text(encoding="utf-8"))["value"]
        except Exception as exc:  # noqa: BLE001
            log.warning("cache entry %s unreadable (%s); recomputing", path, exc)
    value = compute()
    atomic_write_text(path, json.dumps({"schema": CACHE_SCHEMA, "value": value}))
    return value


def cached_mesh(source_key: str, build: Callable[[], trimesh.Trimesh]) -> trimesh.Trimesh:
    """A sanitised mesh built by ``build()`` and cached under ``source_key`` (a hash of its inputs).

    ``metadata`` entries that are JSON-serialisable (sanitise actions, COM offset, scale) survive.
    """
    key = hashlib.sha256(f"{source_key}|schema={CACHE_SCHEMA}".encode()).hexdigest()

    def compute() -> dict[str, np.ndarray]:
        mesh = build()
        meta = {k: v for k, v in mesh.metadata.items() if _jsonable(v)}
        return {"vertices": np.asarray(mesh.vertices, dtype=np.float64),
                "faces": np.asarray(mesh.faces, dtype=np.int64),
                "metadata": np.array(json.dumps(meta))}

    data = cached_arrays("mesh", key, compute)
    mesh = trimesh.Trimesh(data["vertices"], data["faces"], process=False)
    mesh.metadata.update(json.loads(str(data["metadata"])))
    return mesh


def _jsonable(v: object) -> bool:
    try:
        json.dumps(v)
    except (TypeError, ValueError):
        return False
    return True


# --------------------------------------------------------------------------- derived data


def stable_poses(mesh: trimesh.Trimesh, *, seed: int = 0, n_samples: int = 1,
                 sigma: float = 0.0, content_key: str | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Stable resting poses of ``mesh`` on a plane and their probabilities (cached).

    Returns ``table_T_object (k, 4, 4) float64`` (object resting on z = 0, z up) and
    ``probs (k,) float64`` summing to 1, most probable first. ``sigma`` and ``n_samples`` perturb
    the centre of mass as trimesh does, with the seeded ``seed``.
    """
    key = derived_key(content_key or mesh_content_key(mesh), "stable_poses", seed=seed,
                      n_samples=n_samples, sigma=sigma)

    def compute() -> dict[str, np.ndarray]:
        poses, probs = trimesh.poses.compute_stable_poses(
            mesh, sigma=sigma, n_samples=n_samples, threshold=0.0, seed=seed)
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
        probs = np.asarray(probs, dtype=np.float64).reshape(-1)
        if probs.sum() > 0:
            probs = probs / probs.sum()
        return {"poses": poses, "probs": probs}

    data = cached_arrays("stable_poses", key, compute)
    return data["poses"], data["probs"]


def sdf_grid(mesh: trimesh.Trimesh, *, resolution: int = DEFAULT_RESOLUTION,
             content_key: str | None = None) -> SdfGrid:
    """The :class:`SdfGrid` of ``mesh`` at ``resolution``³ nodes (cached)."""
    key = derived_key(content_key or mesh_content_key(mesh), "sdf", resolution=resolution, method=SDF_METHOD)

    def compute() -> dict[str, np.ndarray]:
        g = compute_sdf_grid(mesh, resolution=resolution)
        return {"origin": g.origin, "spacing": g.spacing, "values": g.values}

    data = cached_arrays("sdf", key, compute)
    return SdfGrid(origin=data["origin"], spacing=data["spacing"], values=data["values"])


def surface_samples(mesh: trimesh.Trimesh, n: int, *, seed: int = 0,
                    content_key: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-uniform surface points ``(n, 3)`` and their outward face normals ``(n, 3)``."""
    key = derived_key(content_key or mesh_content_key(mesh), "samples", n=int(n), seed=seed)

    def compute() -> dict[str, np.ndarray]:
        pts, face_idx = trimesh.sample.sample_surface(mesh, int(n), seed=seed)
        return {"points": np.asarray(pts, dtype=np.float64),
                "normals": np.asarray(mesh.face_normals[face_idx], dtype=np.float64)}

    data = cached_arrays("samples", key, compute)
    return data["points"], data["normals"]
