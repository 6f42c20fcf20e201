"""Hand-test fixtures: a URDF folder with meshes (the packaged one, or temporary boxes)."""

from __future__ import annotations

from pathlib import Path

import pytest
import trimesh

from ddgc_bench.hand.urdf import ASSETS_DIR, MESH_NAMES, URDF_NAME, urdf_text


@pytest.fixture(scope="session")
def urdf_with_meshes(tmp_path_factory) -> Path:
    """Path of a loadable URDF: the packaged asset when its meshes exist, else a copy beside
    temporary box meshes (until the generated link meshes land)."""
    packaged = ASSETS_DIR / URDF_NAME
    if packaged.is_file() and all((ASSETS_DIR / "meshes" / f"{m}.obj").is_file() for m in MESH_NAMES):
        return packaged
    d = tmp_path_factory.mktemp("urdf")
    (d / "meshes").mkdir()
    for m in MESH_NAMES:
        trimesh.creation.box((0.02, 0.02, 0.02)).export(d / "meshes" / f"{m}.obj")
    (d / URDF_NAME).write_text(urdf_text())
    return d / URDF_NAME
