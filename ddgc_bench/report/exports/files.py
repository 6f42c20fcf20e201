"""Small writers shared by the exports: file-name slugs and plain mesh files (OFF, OBJ)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ddgc_bench.io import atomic_write_text


def slug(text: str) -> str:
    """A file-name-safe version of an object id (``pyb-household:cube`` -> ``pyb-household_cube``)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "object"


def _rows(a: np.ndarray) -> list[str]:
    return [" ".join(repr(float(v)) for v in row) for row in np.asarray(a, np.float64)]


def write_off(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """An OFF file of ``vertices (n, 3)`` (written with full float precision) and triangle
    ``faces (f, 3)`` (0-based)."""
    faces = np.asarray(faces, np.int64)
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0", *_rows(vertices),
             *(f"3 {a} {b} {c}" for a, b, c in faces)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """A Wavefront OBJ file of ``vertices (n, 3)`` and triangle ``faces (f, 3)`` (0-based in,
    1-based in the file)."""
    faces = np.asarray(faces, np.int64) + 1
    lines = [*(f"v {r}" for r in _rows(vertices)), *(f"f {a} {b} {c}" for a, b, c in faces)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def box_mesh(size_xyz) -> tuple[np.ndarray, np.ndarray]:
    """A box centred at the origin: ``(vertices (8, 3), faces (12, 3))``, outward normals."""
    h = np.asarray(size_xyz, np.float64) / 2.0
    v = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64) * h
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int64)
    return v, f
