"""Scene previews: colourised masks and depth, grasps drawn into the RGB, one montage image."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ddgc_bench.errors import InputError
from ddgc_bench.rendering import Camera, render_meshes

from .scene import Scene

#: Mask colours per object index (cycled); the table is dark grey, the background black.
MASK_COLOURS = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200],
                         [245, 130, 48], [145, 30, 180], [70, 240, 240], [240, 50, 230],
                         [210, 245, 60], [250, 190, 212]], np.uint8)
TABLE_COLOUR = np.array([70, 70, 70], np.uint8)
GRASP_COLOURS = ((0.95, 0.95, 0.95, 1.0), (0.2, 0.9, 1.0, 1.0), (1.0, 0.85, 0.2, 1.0),
                 (0.6, 1.0, 0.4, 1.0), (1.0, 0.5, 0.9, 1.0))
#: Depth colour map anchors (dark blue → teal → yellow), near = first.
_DEPTH_ANCHORS = np.array([[253, 231, 37], [94, 201, 98], [33, 145, 140], [59, 82, 139],
                           [68, 1, 84]], np.float64)
SEPARATOR = 2


def colorize_masks(masks: np.ndarray) -> np.ndarray:
    """``masks (H, W) int`` (k ≥ 0 object, -2 table, -1 background) -> ``(H, W, 3) uint8``."""
    m = np.asarray(masks)
    out = np.zeros(m.shape + (3,), np.uint8)
    obj = m >= 0
    out[obj] = MASK_COLOURS[m[obj] % len(MASK_COLOURS)]
    out[m == -2] = TABLE_COLOUR
    return out


def colorize_depth(depth: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """``depth (H, W)`` metres -> ``(H, W, 3) uint8``, near yellow to far purple over the valid
    pixels (default: finite and below the image's maximum, i.e. not the far plane); others black."""
    d = np.asarray(depth, np.float64)
    if valid is None:
        valid = np.isfinite(d) & (d < np.nanmax(np.where(np.isfinite(d), d, -np.inf)))
    out = np.zeros(d.shape + (3,), np.uint8)
    if not valid.any():
        return out
    lo, hi = d[valid].min(), d[valid].max()
    t = np.clip((d - lo) / max(hi - lo, 1e-9), 0.0, 1.0) * (len(_DEPTH_ANCHORS) - 1)
    i = np.minimum(np.floor(t).astype(int), len(_DEPTH_ANCHORS) - 2)
    f = (t - i)[..., None]
    rgb = _DEPTH_ANCHORS[i] * (1 - f) + _DEPTH_ANCHORS[i + 1] * f
    out[valid] = rgb[valid].astype(np.uint8)
    return out


def scene_camera(scene: Scene) -> Camera:
    """The scene's camera (image size, field of view from the intrinsics, pose)."""
    h, w = scene.rgb.shape[:2]
    fy = float(scene.intrinsics[1, 1])
    fov = float(np.degrees(2.0 * np.arctan(0.5 * h / fy)))
    distance = float(np.linalg.norm(scene.world_T_camera[:3, 3]))
    return Camera(w, h, fov, np.asarray(scene.world_T_camera, np.float64), near=0.01,
                  far=max(5.0, 4 * distance))


def _field(g, *names):
    for n in names:
        if isinstance(g, Mapping) and n in g:
            return g[n]
        if not isinstance(g, Mapping) and hasattr(g, n):
            return getattr(g, n)
    return None


def _grasp_arrays(grasps, max_grasps: int) -> tuple[np.ndarray, np.ndarray]:
    """``world_T_hand (n, 4, 4)``, ``dofs (n, 4)`` from grasps given as a ``(poses, dofs)`` pair,
    a world-frame :class:`~ddgc_bench.grasps.grasp_set.GraspSet` (``poses``, ``dofs``,
    ``collision_free``: collision-free ones first) or a dict with those keys (``world_T_hand``
    also accepted), or a mapping of any of these (e.g. ``scene.grasps``), at most ``max_grasps``
    spread over the entries."""
    single = (isinstance(grasps, (tuple, list)) and len(grasps) == 2
              or _field(grasps, "poses", "world_T_hand") is not None)
    if isinstance(grasps, Mapping) and not single:
        parts = [_grasp_arrays(g, max_grasps) for _, g in sorted(grasps.items())]
        parts = [pt for pt in parts if len(pt[0])]
        if not parts:
            return np.zeros((0, 4, 4)), np.zeros((0, 4))
        per = max(1, max_grasps // len(parts))
        T = np.concatenate([pt[0][:per] for pt in parts])[:max_grasps]
        q = np.concatenate([pt[1][:per] for pt in parts])[:max_grasps]
        return T, q
    if isinstance(grasps, (tuple, list)):
        T, q = grasps
        free = None
    else:
        if _field(grasps, "frame") not in (None, "world"):
            raise InputError(f"grasps: expected world-frame grasps, got frame "
                             f"'{_field(grasps, 'frame')}'; transfer them into the scene first")
        T, q = _field(grasps, "poses", "world_T_hand"), _field(grasps, "dofs")
        free = _field(grasps, "collision_free")
    T = np.asarray(T, np.float64).reshape(-1, 4, 4)
    q = np.asarray(q, np.float64).reshape(-1, 4)
    if free is not None:
        order = np.argsort(~np.asarray(free, bool).reshape(-1), kind="stable")
        T, q = T[order], q[order]
    return T[:max_grasps], q[:max_grasps]


def draw_grasps(scene: Scene, world_T_hand: np.ndarray, dofs: np.ndarray) -> np.ndarray:
    """The scene's RGB with BH8-280 hands at ``world_T_hand (n, 4, 4)`` with ``dofs (n, 4)``
    rendered in (depth-tested against the scene): ``(H, W, 3) uint8``."""
    from ddgc_bench.hand import BARRETT, world_link_poses
    from ddgc_bench.hand.meshgen import load_link_meshes

    rgb = scene.rgb.copy()
    if len(world_T_hand) == 0:
        return rgb
    meshes = load_link_meshes()
    links = world_link_poses(world_T_hand, dofs, validate=False)  # (n, L, 4, 4)
    verts, faces, poses, colours = [], [], [], []
    for g in range(len(links)):
        for li, link in enumerate(BARRETT.links):
            m = meshes[link.mesh]
            verts.append(np.asarray(m.vertices))
            faces.append(np.asarray(m.faces))
            poses.append(links[g, li])
            colours.append(GRASP_COLOURS[g % len(GRASP_COLOURS)])
    cam = scene_camera(scene)
    hand_rgb, hand_depth, seg = render_meshes(verts, faces, poses, colours, cam)
    front = (seg >= 0) & (hand_depth <= scene.depth + 1e-3)
    rgb[front] = (0.15 * rgb[front] + 0.85 * hand_rgb[front]).astype(np.uint8)
    return rgb


def scene_png(scene: Scene, grasps=None, max_grasps: int = 4) -> np.ndarray:
    """Montage ``(H, 3 W + 2 s, 3) uint8``: RGB (with up to ``max_grasps`` grasps drawn, if
    given: see :func:`draw_grasps`) | colourised masks | colourised depth (s: separator)."""
    rgb = scene.rgb
    if grasps is not None:
        T, q = _grasp_arrays(grasps, max_grasps)
        rgb = draw_grasps(scene, T, q)
    h = rgb.shape[0]
    sep = np.full((h, SEPARATOR, 3), 255, np.uint8)
    valid = scene.masks != -1
    return np.concatenate([rgb, sep, colorize_masks(scene.masks), sep,
                           colorize_depth(scene.depth, valid)], axis=1)
