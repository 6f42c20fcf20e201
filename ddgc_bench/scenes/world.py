"""The PyBullet world of one scene: one persistent DIRECT client per process, reset per attempt.

The client is created on first use in each process (a forked worker makes its own) and reused:
``resetSimulation`` removes every body, shape and constraint, so each attempt starts from the
same empty world and the result depends only on what is added, in order, not on what this process
did before. Objects carry a convex-hull collision shape (see :mod:`.settle`) and their render mesh
as the visual shape, so the settled bodies are rendered as they are.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddgc_bench.errors import DdgcBenchError
from ddgc_bench.geometry.se3 import matrix_to_quat_xyzw
from ddgc_bench.pybullet_client import _silence_c_output, p
from ddgc_bench.rendering import Camera, depth_from_zbuffer, gl_matrices, hardware_renderer_available
from ddgc_bench.scenes.scene import Table

from .assets import ObjectAssets
from .config import SceneConfig
from .settle import HULL_MARGIN, configure_physics

log = logging.getLogger(__name__)

TABLE_LABEL = -2
BACKGROUND_LABEL = -1


@dataclass(frozen=True)
class Look:
    """How a body is drawn: a texture file with per-vertex UVs ``(V, 2)``, or a flat RGBA."""

    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    texture: Path | None = None
    uvs: np.ndarray | None = None
    name: str = "flat"


class BulletWorld:
    """A persistent headless PyBullet client for building, settling and rendering scenes."""

    def __init__(self, renderer: str = "tiny"):
        with _silence_c_output():
            self.cid = p.connect(p.DIRECT)
        self.pid = os.getpid()
        self.hardware = False
        if renderer in ("egl", "auto"):
            self.hardware = self._load_egl(required=renderer == "egl")
        self.renderer = renderer
        self.bodies: list[int] = []
        self.table_body: int | None = None

    def _load_egl(self, required: bool) -> bool:
        if not hardware_renderer_available():
            if required:
                raise DdgcBenchError("renderer 'egl': PyBullet's EGL renderer does not work on "
                                     "this machine; use renderer 'tiny' or 'auto'")
            return False
        import pkgutil

        egl = pkgutil.get_loader("eglRenderer")
        with _silence_c_output():
            ok = p.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=self.cid) >= 0
        if not ok and required:
            raise DdgcBenchError("renderer 'egl': loading PyBullet's eglRenderer plugin failed; "
                                 "use renderer 'tiny'")
        return ok

    def close(self) -> None:
        if self.pid == os.getpid():
            with contextlib.suppress(Exception):
                p.disconnect(physicsClientId=self.cid)

    # ---------------------------------------------------------------- building
    def reset(self, config: SceneConfig) -> None:
        """Empty the world and set the physics parameters."""
        p.resetSimulation(physicsClientId=self.cid)
        configure_physics(self.cid, config)
        self.bodies = []
        self.table_body = None

    def _texture(self, path: Path | None) -> int:
        if path is None:
            return -1
        with _silence_c_output():
            tex = p.loadTexture(str(path), physicsClientId=self.cid)
        if tex < 0:
            log.warning("texture %s could not be loaded; drawing flat", path)
        return tex

    def add_table(self, table: Table, config: SceneConfig, look: Look) -> int:
        """The table: static box, top face at ``table.height`` (collision box lowered by the
        hull margin, see :mod:`.settle`)."""
        sx, sy = table.size
        th = table.thickness
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[sx / 2, sy / 2, th / 2],
                                     collisionFramePosition=[0.0, 0.0, -HULL_MARGIN],
                                     physicsClientId=self.cid)
        v, f, uv = _box_mesh(sx, sy, th)
        kwargs = {"uvs": uv.tolist()} if look.texture is not None else {}
        vis = p.createVisualShape(p.GEOM_MESH, vertices=v.tolist(), indices=f.ravel().tolist(),
                                  normals=_box_normals(f, v).tolist(), rgbaColor=list(look.rgba),
                                  physicsClientId=self.cid, **kwargs)
        body = p.createMultiBody(0.0, col, vis, [0.0, 0.0, table.height - th / 2],
                                 physicsClientId=self.cid)
        p.changeDynamics(body, -1, lateralFriction=config.friction, physicsClientId=self.cid)
        tex = self._texture(look.texture)
        if tex >= 0:
            p.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=self.cid)
        self.table_body = body
        return body

    def add_object(self, assets: ObjectAssets, world_T_object: np.ndarray, config: SceneConfig,
                   look: Look) -> int:
        """A dynamic body whose base frame is the object frame (COM at the origin, so the
        inertial frame coincides with it and base pose = ``world_T_object``)."""
        hull, verts, indices, normals = _shape_lists(assets)
        col = p.createCollisionShape(p.GEOM_MESH, vertices=hull, physicsClientId=self.cid)
        kwargs = {}
        if look.texture is not None and look.uvs is not None:
            kwargs["uvs"] = np.asarray(look.uvs, np.float64).tolist()
        vis = p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=indices, normals=normals,
                                  rgbaColor=list(look.rgba), physicsClientId=self.cid, **kwargs)
        T = np.asarray(world_T_object, np.float64)
        body = p.createMultiBody(
            config.density * assets.volume, col, vis, T[:3, 3].tolist(),
            matrix_to_quat_xyzw(T[:3, :3]).ravel().tolist(),
            baseInertialFramePosition=[0.0, 0.0, 0.0],
            baseInertialFrameOrientation=[0.0, 0.0, 0.0, 1.0], physicsClientId=self.cid)
        p.changeDynamics(body, -1, lateralFriction=config.friction, physicsClientId=self.cid)
        tex = self._texture(look.texture) if "uvs" in kwargs else -1
        if tex >= 0:
            p.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=self.cid)
        self.bodies.append(body)
        return body

    # ---------------------------------------------------------------- rendering
    def render(self, cam: Camera, config: SceneConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``rgb (H, W, 3) uint8``, ``depth (H, W) float32`` (metres along the optical axis; the
        far plane where nothing is seen) and ``masks (H, W) int16`` (k for the k-th object added,
        -2 table, -1 background)."""
        view, proj = gl_matrices(cam)
        renderer = p.ER_BULLET_HARDWARE_OPENGL if self.hardware else p.ER_TINY_RENDERER
        _, _, rgba, zbuf, seg = p.getCameraImage(
            cam.width, cam.height, view, proj, renderer=renderer,
            lightDirection=list(config.light_direction), shadow=int(config.shadows),
            physicsClientId=self.cid)
        h, w = cam.height, cam.width
        rgb = np.asarray(rgba, np.uint8).reshape(h, w, 4)[..., :3].copy()
        seg = np.asarray(seg, np.int64).reshape(h, w)
        depth = depth_from_zbuffer(np.asarray(zbuf, np.float64).reshape(h, w), cam)
        lut = np.full(max([*self.bodies, self.table_body or 0, 0]) + 2, BACKGROUND_LABEL, np.int16)
        for k, b in enumerate(self.bodies):
            lut[b] = k
        if self.table_body is not None:
            lut[self.table_body] = TABLE_LABEL
        masks = np.where((seg >= 0) & (seg < len(lut) - 1), lut[np.clip(seg, 0, len(lut) - 1)],
                         BACKGROUND_LABEL).astype(np.int16)
        depth[masks == BACKGROUND_LABEL] = np.float32(cam.far)
        return rgb, depth, masks


_LISTS: dict[tuple, tuple[list, list, list, list]] = {}
#: Objects whose shapes are kept as Python lists (what PyBullet takes); a few MB each at most.
_LISTS_MAX = 64


def _shape_lists(assets: ObjectAssets) -> tuple[list, list, list, list]:
    """Hull vertices, render vertices, flat indices and normals as lists (LRU-memoised)."""
    key = (assets.content_key, len(assets.vis_vertices), len(assets.vis_faces))
    hit = _LISTS.pop(key, None)
    if hit is None:
        hit = (assets.hull_vertices.tolist(), assets.vis_vertices.tolist(),
               assets.vis_faces.ravel().tolist(), assets.vis_normals.tolist())
        if len(_LISTS) >= _LISTS_MAX:
            _LISTS.pop(next(iter(_LISTS)))
    _LISTS[key] = hit
    return hit


def _box_mesh(sx: float, sy: float, th: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box centred at the origin with separate vertices per face: ``vertices (24, 3)``,
    ``faces (12, 3)`` (outward) and ``uvs (24, 2)`` (the top face spans the whole texture)."""
    hx, hy, hz = sx / 2, sy / 2, th / 2
    quads = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            a, b = [i for i in range(3) if i != axis]
            corners = []
            for ua, ub in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                c = np.zeros(3)
                c[axis], c[a], c[b] = sign, ua, ub
                corners.append(c)
            corners = np.array(corners)
            n = np.zeros(3)
            n[axis] = sign
            if np.dot(np.cross(corners[1] - corners[0], corners[2] - corners[0]), n) < 0:
                corners = corners[::-1]
            quads.append(corners)
    v = np.concatenate(quads) * np.array([hx, hy, hz])
    f = np.array([[4 * q, 4 * q + 1, 4 * q + 2] for q in range(6)]
                 + [[4 * q, 4 * q + 2, 4 * q + 3] for q in range(6)], np.int64)
    uv = np.stack([(v[:, 0] / sx) + 0.5, (v[:, 1] / sy) + 0.5], axis=1)
    return v, f, np.clip(uv, 0.0, 1.0)


def _box_normals(f: np.ndarray, v: np.ndarray) -> np.ndarray:
    n = np.zeros_like(v)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    for i in range(3):
        n[f[:, i]] = fn
    return n


_WORLDS: dict[tuple[int, str], BulletWorld] = {}


def get_world(renderer: str = "tiny") -> BulletWorld:
    """This process's :class:`BulletWorld` for ``renderer`` (created on first use)."""
    key = (os.getpid(), renderer)
    world = _WORLDS.get(key)
    if world is None:
        for k in [k for k in _WORLDS if k[0] != os.getpid()]:
            _WORLDS.pop(k)  # inherited through fork: the parent's client, not ours to use
        world = _WORLDS[key] = BulletWorld(renderer)
    return world


@atexit.register
def _close_worlds() -> None:
    for world in _WORLDS.values():
        world.close()
