"""Decimation: simplify a dense mesh to at most N faces before it is sanitised.

Quadric edge collapse (Garland–Heckbert) through trimesh's ``simplify_quadric_decimation``, whose
backend is the ``fast-simplification`` package (Fast-Quadric-Mesh-Simplification, C++): a
2-million-face scan goes to 100,000 faces in a few seconds and keeps its shape far better than
vertex clustering would. The result is sanitised as usual afterwards (degenerate faces removed,
holes closed), so it is a valid closed solid like any other.
"""

from __future__ import annotations

import logging

import numpy as np
import trimesh

from ddgc_bench.errors import InputError, MeshError

log = logging.getLogger(__name__)

#: Fewer faces than this would not keep even a box's shape through decimation.
MIN_FACES = 100


def check_max_faces(max_faces: int) -> None:
    """Raise InputError unless ``max_faces`` is a usable budget and the backend is installed."""
    if max_faces < MIN_FACES:
        raise InputError(f"max_faces {max_faces} is too small; give at least {MIN_FACES}")
    try:
        import fast_simplification  # noqa: F401 - trimesh's backend; checked for a clear error
    except ImportError:
        raise InputError("decimation needs the fast-simplification package; "
                         "pip install fast-simplification (or leave out --max-faces)") from None


def decimate(mesh: trimesh.Trimesh, max_faces: int, name: str) -> trimesh.Trimesh:
    """Return ``mesh`` simplified to at most ``max_faces`` faces (``mesh`` itself if it has fewer).

    mesh: vertices ``(n, 3) float64``, faces ``(m, 3) int64``; vertices merged (a connected
        surface), otherwise the collapse cannot cross the seams.
    max_faces: the face budget, at least :data:`MIN_FACES`.
    name: the file or object name used in error messages.

    Returns a new, unprocessed mesh (``process=False``); it may hold a few degenerate faces, which
    sanitising removes. Raises InputError for a bad budget or a missing backend, MeshError when
    the backend fails on this mesh.
    """
    check_max_faces(max_faces)
    if len(mesh.faces) <= max_faces:
        return mesh
    try:
        out = mesh.simplify_quadric_decimation(face_count=int(max_faces))
    except Exception as exc:  # noqa: BLE001 - a backend failure is one bad-input line
        raise MeshError(f"{name}: decimation to {max_faces} faces failed "
                        f"({type(exc).__name__}: {str(exc)[:80]}); simplify it in a mesh editor "
                        "or import it without --max-faces") from None
    out = trimesh.Trimesh(np.asarray(out.vertices, dtype=np.float64),
                          np.asarray(out.faces, dtype=np.int64), process=False)
    log.debug("%s: decimated %d -> %d faces", name, len(mesh.faces), len(out.faces))
    return out
