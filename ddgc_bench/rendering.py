"""Pinhole cameras and headless PyBullet rendering of meshes.

Camera convention: ``world_T_camera`` uses the OpenCV optical frame (x right, y down, z forward
along the viewing ray). Intrinsics are the usual ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in
pixels. Rendering uses PyBullet's software TinyRenderer, which needs no display or GPU; depth is
returned in metres along the optical axis and ``seg`` holds the index of the mesh seen at each
pixel (−1 for background).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ddgc_bench.pybullet_client import bullet_client, p

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: image size, vertical field of view (degrees), clip planes, pose."""

    width: int
    height: int
    fov_deg: float
    world_T_camera: np.ndarray  # (4, 4) float64, OpenCV optical frame
    near: float = 0.01
    far: float = 5.0

    @property
    def intrinsics(self) -> np.ndarray:
        """``(3, 3) float64`` pinhole matrix K in pixels."""
        fy = 0.5 * self.height / np.tan(np.deg2rad(self.fov_deg) / 2.0)
        return np.array([[fy, 0.0, self.width / 2.0], [0.0, fy, self.height / 2.0], [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``(4, 4)`` world_T_camera (OpenCV frame) of a camera at ``eye`` looking at ``target``."""
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    if np.linalg.norm(x) < 1e-9:  # looking straight along `up`
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def orbit_camera(target, distance: float, elevation_deg: float, azimuth_deg: float = 0.0,
                 size: int = 256, fov_deg: float = 45.0) -> Camera:
    """A camera on a sphere around ``target``, ``elevation_deg`` above the horizontal (45° in DDGC)."""
    el, az = np.deg2rad(elevation_deg), np.deg2rad(azimuth_deg)
    offset = distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    target = np.asarray(target, float)
    return Camera(size, size, fov_deg, look_at(target + offset, target), near=0.01,
                  far=max(5.0, 4 * distance))


def gl_matrices(cam: Camera) -> tuple[list, list]:
    """PyBullet's column-major view and projection matrices for ``cam``."""
    T = cam.world_T_camera
    eye = T[:3, 3]
    view = p.computeViewMatrix(eye.tolist(), (eye + T[:3, 2]).tolist(), (-T[:3, 1]).tolist())
    proj = p.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, cam.near, cam.far)
    return view, proj


def image_intrinsics(cam: Camera, hardware: bool = False) -> np.ndarray:
    """``(3, 3)`` intrinsics of the images PyBullet actually renders for ``cam``, in the OpenCV
    convention (pixel (u, v) has its centre at integer coordinates; ray = K⁻¹ [u, v, 1]).

    TinyRenderer samples pixel (u, v) at (u, v + 1) of the ideal pinhole with principal point
    (W/2, H/2) (measured: back-projecting a rendered plane fits it to 1e-6 m only with that
    shift), so its principal point is (W/2, H/2 - 1). The OpenGL (EGL) renderer samples pixel
    centres, principal point ((W - 1)/2, (H - 1)/2) (not verified here: no GPU).
    """
    K = cam.intrinsics.copy()
    if hardware:
        K[0, 2] -= 0.5
        K[1, 2] -= 0.5
    else:
        K[1, 2] -= 1.0
    return K


def depth_from_zbuffer(zbuf: np.ndarray, cam: Camera) -> np.ndarray:
    """PyBullet's non-linear depth buffer ``(H, W)`` in [0, 1] -> ``(H, W) float32`` metres along
    the optical axis."""
    z = np.asarray(zbuf, np.float64)
    return (cam.far * cam.near / (cam.far - (cam.far - cam.near) * z)).astype(np.float32)


_HW_PROBE = """
import pkgutil, sys
import pybullet as p
egl = pkgutil.get_loader("eglRenderer")
if egl is None:
    sys.exit(3)
c = p.connect(p.DIRECT)
if p.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=c) < 0:
    sys.exit(4)
v = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.1, 0.1, 0.1], physicsClientId=c)
p.createMultiBody(0, -1, v, [0, 0, 0], physicsClientId=c)
view = p.computeViewMatrix([0.5, 0, 0.5], [0, 0, 0], [0, 0, 1])
proj = p.computeProjectionMatrixFOV(45, 1, 0.01, 5)
img = p.getCameraImage(16, 16, view, proj, renderer=p.ER_BULLET_HARDWARE_OPENGL, physicsClientId=c)
seg = list(img[4])
sys.exit(0 if max(seg) >= 0 else 5)
"""
_HW_AVAILABLE: bool | None = None


def hardware_renderer_available(timeout: float = 30.0) -> bool:
    """Whether PyBullet's EGL hardware renderer works here (probed once per process, in a
    subprocess, so a crashing driver cannot take this process down)."""
    global _HW_AVAILABLE
    if _HW_AVAILABLE is None:
        import subprocess
        import sys

        try:
            r = subprocess.run([sys.executable, "-c", _HW_PROBE], capture_output=True,
                               timeout=timeout, check=False)
            _HW_AVAILABLE = r.returncode == 0
        except (OSError, subprocess.TimeoutExpired):
            _HW_AVAILABLE = False
        log.info("PyBullet EGL hardware renderer %s", "available" if _HW_AVAILABLE else "not available")
    return _HW_AVAILABLE


def render_meshes(vertices: list[np.ndarray], faces: list[np.ndarray], world_T_mesh: list[np.ndarray],
                  colors: list, cam: Camera, light_direction=(0.4, -0.3, 1.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render meshes headless.

    vertices: per mesh ``(V, 3) float`` in the mesh frame (metres); faces: per mesh ``(F, 3) int``;
    world_T_mesh: per mesh ``(4, 4)``; colors: per mesh RGBA in [0, 1].
    Returns ``rgb (H, W, 3) uint8``, ``depth (H, W) float32`` metres, ``seg (H, W) int32``.
    """
    from ddgc_bench.geometry.se3 import matrix_to_quat_xyzw

    with bullet_client() as cid:
        for V, F, T, rgba in zip(vertices, faces, world_T_mesh, colors):
            vs = p.createVisualShape(p.GEOM_MESH, vertices=np.asarray(V, float).tolist(),
                                     indices=np.asarray(F, int).ravel().tolist(),
                                     rgbaColor=list(rgba), physicsClientId=cid)
            T = np.asarray(T, float)
            p.createMultiBody(0, -1, vs, T[:3, 3].tolist(), matrix_to_quat_xyzw(T[:3, :3]).ravel().tolist(),
                              physicsClientId=cid)
        view, proj = gl_matrices(cam)
        _, _, rgba, zbuf, seg = p.getCameraImage(
            cam.width, cam.height, view, proj, renderer=p.ER_TINY_RENDERER,
            lightDirection=list(light_direction), shadow=1, physicsClientId=cid)
    rgb = np.asarray(rgba, np.uint8).reshape(cam.height, cam.width, 4)[..., :3].copy()
    depth = depth_from_zbuffer(np.asarray(zbuf, np.float64).reshape(cam.height, cam.width), cam)
    seg = np.asarray(seg, np.int32).reshape(cam.height, cam.width)
    depth[seg < 0] = np.float32(cam.far)
    return rgb, depth, seg


def save_png(path, image: np.ndarray) -> None:
    """Write an ``(H, W, 3|4) uint8`` image as PNG atomically; InputError naming the folder
    when it cannot be made or written."""
    from pathlib import Path

    from PIL import Image

    from ddgc_bench.io import atomic_path, check_writable

    check_writable(Path(path).parent)
    with atomic_path(path) as tmp:
        Image.fromarray(np.asarray(image, np.uint8)).save(tmp, format="PNG")


def mesh_preview(vertices: np.ndarray, faces: np.ndarray, size: int = 320,
                 color=(0.85, 0.45, 0.2, 1.0), azimuths=(30.0, 150.0, 270.0)) -> np.ndarray:
    """A row of 45°-elevation views of one mesh resting on a grey ground square.

    vertices: ``(V, 3)`` in the mesh frame, metres; faces: ``(F, 3)``.
    Returns ``(size, size * len(azimuths), 3) uint8``.
    """
    V = np.asarray(vertices, float)
    lo, hi = V.min(0), V.max(0)
    centre = (lo + hi) / 2.0
    radius = float(np.linalg.norm(hi - lo)) / 2.0
    rest = np.eye(4)
    rest[:3, 3] = [-centre[0], -centre[1], -lo[2]]  # sit on z = 0, centred in x and y
    half = 1.3 * radius
    ground_v = np.array([[-half, -half, -1e-4], [half, -half, -1e-4], [half, half, -1e-4], [-half, half, -1e-4]])
    ground_f = np.array([[0, 1, 2], [0, 2, 3]])
    target = np.array([0.0, 0.0, (hi[2] - lo[2]) / 2.0])
    views = []
    for az in azimuths:
        cam = orbit_camera(target, distance=3.6 * radius, elevation_deg=45.0, azimuth_deg=az, size=size)
        rgb, _, _ = render_meshes([V, ground_v], [faces, ground_f], [rest, np.eye(4)],
                                  [color, (0.75, 0.75, 0.75, 1.0)], cam)
        views.append(rgb)
    return np.concatenate(views, axis=1)
