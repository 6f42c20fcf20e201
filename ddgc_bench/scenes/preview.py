"""Scene previews: colourised masks and depth, grasps drawn into the RGB, one montage image."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

import numpy as np

from ddgc_bench.errors import InputError
from ddgc_bench.rendering import Camera, render_meshes

from .scene import Scene

#: Mask colours per object index (cycled); the table is dark grey, the background black.
MASK_COLOURS = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200],
                         [245, 130, 48], [145, 30, 180], [70, 240, 240], [240, 50, 230],
                         [210, 245, 60], [250, 190, 212]], np.uint8)
TABLE_COLOUR = np.array([70, 70, 70], np.uint8)
#: Hand colours in the RGB panel: collision-free, in collision, not labelled.
GRASP_FREE, GRASP_COLLIDING, GRASP_UNLABELLED = (40, 220, 80), (255, 60, 40), (245, 245, 245)
#: How much of a hand's colour covers the scene behind it (its outline is drawn opaque).
GRASP_ALPHA = 0.45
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


@dataclass(frozen=True)
class PickedGrasps:
    """The grasps a preview shows, best first: ``world_T_hand (n, 4, 4)``, ``dofs (n, 4)``,
    ``collision_free (n,) int8`` (1 free, 0 in collision, -1 not labelled), ``epsilon (n,)`` and
    ``score (n,)`` (NaN where not given; ε -1: no force closure) and ``object_index (n,)`` (the
    key of the mapping entry a grasp came from, -1 when not given by object)."""

    world_T_hand: np.ndarray
    dofs: np.ndarray
    collision_free: np.ndarray
    epsilon: np.ndarray
    score: np.ndarray
    object_index: np.ndarray

    def __len__(self) -> int:
        return len(self.world_T_hand)

    def take(self, index) -> PickedGrasps:
        return PickedGrasps(*(getattr(self, f.name)[index] for f in fields(self)))

    @staticmethod
    def concatenate(parts: list[PickedGrasps]) -> PickedGrasps:
        if not parts:
            return PickedGrasps(np.zeros((0, 4, 4)), np.zeros((0, 4)), np.zeros(0, np.int8),
                                np.zeros(0), np.zeros(0), np.zeros(0, np.int64))
        return PickedGrasps(*(np.concatenate([getattr(pt, f.name) for pt in parts])
                              for f in fields(PickedGrasps)))


def pick_grasps(grasps, max_grasps: int, object_index: int = -1) -> PickedGrasps:
    """At most ``max_grasps`` of ``grasps`` given as a ``(poses, dofs)`` pair, a world-frame
    :class:`~ddgc_bench.grasps.grasp_set.GraspSet` (``poses``, ``dofs``, ``collision_free``,
    ``epsilon``: collision-free ones first) or a dict with those keys (``world_T_hand`` also
    accepted; ``score`` optional), or a mapping of any of these by object index (e.g.
    ``scene.grasps``), spread over the entries: what :func:`scene_png` draws and the 3D scene
    (:mod:`.scene3d`) holds."""
    single = (isinstance(grasps, (tuple, list)) and len(grasps) == 2
              or _field(grasps, "poses", "world_T_hand") is not None)
    if isinstance(grasps, Mapping) and not single:
        parts = [pick_grasps(g, max_grasps, int(k) if isinstance(k, (int, np.integer)) else -1)
                 for k, g in sorted(grasps.items())]
        parts = [pt for pt in parts if len(pt)]
        if not parts:
            return PickedGrasps.concatenate([])
        per = max(1, max_grasps // len(parts))
        return PickedGrasps.concatenate([pt.take(slice(0, per)) for pt in parts]).take(slice(0, max_grasps))
    eps = score = free = None
    if isinstance(grasps, (tuple, list)):
        T, q = grasps
    else:
        if _field(grasps, "frame") not in (None, "world"):
            raise InputError(f"grasps: expected world-frame grasps, got frame "
                             f"'{_field(grasps, 'frame')}'; transfer them into the scene first")
        T, q = _field(grasps, "poses", "world_T_hand"), _field(grasps, "dofs")
        free, eps, score = (_field(grasps, "collision_free"), _field(grasps, "epsilon"),
                            _field(grasps, "score"))
    T = np.asarray(T, np.float64).reshape(-1, 4, 4)
    n = len(T)

    def column(values, dtype=np.float64, fill=np.nan) -> np.ndarray:
        return np.full(n, fill, dtype) if values is None else np.asarray(values, dtype).reshape(-1)

    out = PickedGrasps(T, np.asarray(q, np.float64).reshape(-1, 4), np.full(n, -1, np.int8),
                       column(eps), column(score), np.full(n, object_index, np.int64))
    if free is not None:
        free = np.asarray(free, bool).reshape(-1)
        out = replace(out, collision_free=free.astype(np.int8)).take(
            np.argsort(~free, kind="stable"))
    return out.take(slice(0, max_grasps))


def _grasp_arrays(grasps, max_grasps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``world_T_hand (n, 4, 4)``, ``dofs (n, 4)`` and ``collision_free (n,)`` (1 free, 0 in
    collision, -1 not labelled) of :func:`pick_grasps`."""
    picked = pick_grasps(grasps, max_grasps)
    return picked.world_T_hand, picked.dofs, picked.collision_free


def _outline(mask: np.ndarray) -> np.ndarray:
    """The pixels of ``mask (H, W) bool`` with a 4-neighbour outside it."""
    inner = mask.copy()
    inner[1:] &= mask[:-1]
    inner[:-1] &= mask[1:]
    inner[:, 1:] &= mask[:, :-1]
    inner[:, :-1] &= mask[:, 1:]
    return mask & ~inner


def draw_grasps(scene: Scene, world_T_hand: np.ndarray, dofs: np.ndarray,
                collision_free: np.ndarray | None = None) -> np.ndarray:
    """The scene's RGB with BH8-280 hands at ``world_T_hand (n, 4, 4)`` with ``dofs (n, 4)``
    rendered in (depth-tested against the scene), each see-through (:data:`GRASP_ALPHA`) with an
    opaque outline so the objects stay visible, green when ``collision_free (n,)`` is 1, red when
    0, white when -1 or not given: ``(H, W, 3) uint8``."""
    from ddgc_bench.hand import BARRETT, world_link_poses
    from ddgc_bench.hand.meshgen import load_link_meshes

    rgb = scene.rgb.copy()
    if len(world_T_hand) == 0:
        return rgb
    labels = np.full(len(world_T_hand), -1) if collision_free is None else np.asarray(collision_free)
    colour = {1: GRASP_FREE, 0: GRASP_COLLIDING, -1: GRASP_UNLABELLED}
    meshes = load_link_meshes()
    links = world_link_poses(world_T_hand, dofs, validate=False)  # (n, L, 4, 4)
    cam = scene_camera(scene)
    for g in range(len(links)):  # one hand at a time, so each gets its own outline
        verts, faces, poses = [], [], []
        for li, link in enumerate(BARRETT.links):
            m = meshes[link.mesh]
            verts.append(np.asarray(m.vertices))
            faces.append(np.asarray(m.faces))
            poses.append(links[g, li])
        c = np.array(colour[int(labels[g])], np.float64)
        hand_rgb, hand_depth, seg = render_meshes(verts, faces, poses, [(*(c / 255.0), 1.0)] * len(verts), cam)
        front = (seg >= 0) & (hand_depth <= scene.depth + 1e-3)
        shaded = hand_rgb[front].astype(np.float64)
        rgb[front] = ((1 - GRASP_ALPHA) * rgb[front] + GRASP_ALPHA * shaded).astype(np.uint8)
        rgb[_outline(front)] = c.astype(np.uint8)
    return rgb


def scene_png(scene: Scene, grasps=None, max_grasps: int = 4, legend: bool = False) -> np.ndarray:
    """Montage ``(H, 3 W + 2 s, 3) uint8``: RGB (with up to ``max_grasps`` grasps drawn, if
    given: see :func:`draw_grasps`) | colourised masks | colourised depth (s: separator). With
    ``legend``, a strip below says what the colours mean (taller image)."""
    rgb = scene.rgb
    labels = np.zeros(0, np.int8)
    if grasps is not None:
        T, q, labels = _grasp_arrays(grasps, max_grasps)
        rgb = draw_grasps(scene, T, q, labels)
    h = rgb.shape[0]
    sep = np.full((h, SEPARATOR, 3), 255, np.uint8)
    valid = scene.masks != -1
    montage = np.concatenate([rgb, sep, colorize_masks(scene.masks), sep,
                              colorize_depth(scene.depth, valid)], axis=1)
    if not legend:
        return montage
    return np.concatenate([montage, legend_strip(scene, labels, montage.shape[1])], axis=0)


def legend_rows(scene: Scene, grasp_labels: np.ndarray) -> list[tuple[str, list[tuple[object, str]]]]:
    """What :func:`legend_strip` shows: ``[(panel, [(colour RGB or "depth", label), ...])]``."""
    labels = np.asarray(grasp_labels)
    hands = [(GRASP_FREE, f"collision-free ({int((labels == 1).sum())})"),
             (GRASP_COLLIDING, f"in collision ({int((labels == 0).sum())})")]
    if (labels == -1).any():
        hands.append((GRASP_UNLABELLED, f"not labelled ({int((labels == -1).sum())})"))
    masks = [(tuple(int(v) for v in MASK_COLOURS[k % len(MASK_COLOURS)]), f"{k}: {oid}")
             for k, oid in enumerate(scene.object_ids)]
    return [("left, hands drawn:" if len(labels) else "left: RGB, no grasps drawn", hands if len(labels) else []),
            ("middle, masks:", masks + [(tuple(int(v) for v in TABLE_COLOUR), "table")]),
            ("right, depth:", [("depth", "near to far")])]


def legend_strip(scene: Scene, grasp_labels: np.ndarray, width: int) -> np.ndarray:
    """A white ``(h, width, 3) uint8`` strip naming the colours of :func:`scene_png`'s panels,
    one row per panel (wrapped where it is too long)."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=11)
    line, pad, box = 15, 4, 10
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))

    def text_w(t: str) -> int:
        return int(np.ceil(probe.textlength(t, font=font)))

    placed, y = [], pad  # (x, y, swatch, text)
    for title, items in legend_rows(scene, grasp_labels):
        x = pad
        placed.append((x, y, None, title))
        x += text_w(title) + 6
        for swatch, label in items:
            w = box + 3 + text_w(label) + 10
            if x + w > width - pad and x > pad + 20:
                x, y = pad + 12, y + line
            placed.append((x, y, swatch, label))
            x += w
        y += line
    img = Image.new("RGB", (width, y + pad), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    for x, yy, swatch, label in placed:
        if swatch is None:
            draw.text((x, yy), label, fill=(0, 0, 0), font=font)
            continue
        if swatch == "depth":
            ramp = colorize_depth(np.tile(np.linspace(0.0, 1.0, 3 * box), (box, 1)))
            ramp[:, -1] = _DEPTH_ANCHORS[-1].astype(np.uint8)  # the far end, which colorize_depth leaves black
            img.paste(Image.fromarray(ramp), (x, yy + 2))
            draw.text((x + 3 * box + 3, yy), label, fill=(0, 0, 0), font=font)
            continue
        draw.rectangle((x, yy + 2, x + box, yy + 2 + box), fill=tuple(swatch), outline=(0, 0, 0))
        draw.text((x + box + 3, yy), label, fill=(0, 0, 0), font=font)
    return np.asarray(img, np.uint8)
