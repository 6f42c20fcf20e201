"""Small mesh files written by the object tests (trimesh primitives exported as .obj)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh


def write_obj(path: Path, mesh: trimesh.Trimesh) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False,
                                                    include_texture=False))
    return path


def box(extents=(0.08, 0.05, 0.03), offset=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents)
    m.apply_translation(offset)
    return m


def textured_box(extents=(0.08, 0.06, 0.1)) -> trimesh.Trimesh:
    """A box whose visual is a texture (UVs + a small PIL image)."""
    from PIL import Image

    m = trimesh.creation.box(extents)
    uv = np.random.default_rng(0).uniform(0, 1, (len(m.vertices), 2))
    img = Image.fromarray(np.full((8, 8, 3), 200, dtype=np.uint8))
    m.visual = trimesh.visual.TextureVisuals(uv=uv, image=img)
    return m


def write_textured_obj(folder: Path, mesh: trimesh.Trimesh, stem: str = "textured",
                       texture_name: str = "texture_map.png") -> Path:
    """Write ``stem.obj`` + ``stem.mtl`` + ``texture_name`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    text, files = trimesh.exchange.obj.export_obj(mesh, include_texture=True, return_texture=True,
                                                  mtl_name=f"{stem}.mtl")
    for name, data in files.items():
        if name.endswith(".png"):
            (folder / texture_name).write_bytes(data)
        else:
            for other in files:
                if other.endswith(".png"):
                    data = data.replace(other.encode(), texture_name.encode())
            (folder / name).write_bytes(data)
    (folder / f"{stem}.obj").write_text(text)
    return folder / f"{stem}.obj"
