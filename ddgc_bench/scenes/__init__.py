"""Cluttered tabletop scenes: placement, PyBullet settle, textures, rendering, previews.

Typical use::

    from ddgc_bench.objects import get_object_set
    from ddgc_bench.scenes import SceneConfig, generate_scene, scene_png
    scene = generate_scene(get_object_set("egad-val"), level=3, seed=7)
    png = scene_png(scene)            # RGB | masks | depth montage, (H, 3W, 3) uint8
"""

from .config import DEFAULT_SCENE_CONFIG, SceneConfig
from .generate import generate_scene, make_table
from .preview import colorize_depth, colorize_masks, scene_png
from .scene import Scene, Table

__all__ = ["DEFAULT_SCENE_CONFIG", "Scene", "SceneConfig", "Table", "colorize_depth",
           "colorize_masks", "generate_scene", "make_table", "scene_png"]
