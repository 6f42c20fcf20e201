"""Batched SE(3) helpers: rotations, homogeneous poses, point transforms, rotation conversions.

Every function works on a batch first axis. A pose is a ``(n, 4, 4) float64`` homogeneous matrix
``a_T_b``; a single pose ``(4, 4)`` is accepted wherever noted. Quaternions use PyBullet's
``(x, y, z, w)`` order and appear only at the PyBullet boundary, hence the explicit names.
"""

from __future__ import annotations

import numpy as np

from ddgc_bench.config import DEFAULT_TOLERANCES
from ddgc_bench.errors import InputError

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
    "make_pose",
    "invert_pose",
    "transform_points",
    "transform_vectors",
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "quat_xyzw_to_matrix",
    "matrix_to_quat_xyzw",
    "is_rigid",
    "check_rigid",
]


def _axis_rotation(angles, axis: int) -> np.ndarray:
    """Rotations by ``angles (n,)`` rad about coordinate axis ``axis`` (0 x, 1 y, 2 z) ->
    ``(n, 3, 3) float64`` (a scalar gives n = 1): the axis entry 1 and, on the other two axes
    (i, j) in cyclic order, ``[[c, −s], [s, c]]``."""
    a = np.asarray(angles, dtype=np.float64)
    a = a.reshape(-1) if a.ndim == 0 else a
    c, s = np.cos(a), np.sin(a)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R = np.zeros(a.shape + (3, 3))
    R[..., axis, axis] = 1.0
    R[..., i, i], R[..., i, j] = c, -s
    R[..., j, i], R[..., j, j] = s, c
    return R


def rot_x(angles) -> np.ndarray:
    """Rotations about x. ``angles (n,)`` rad -> ``(n, 3, 3) float64`` (a scalar gives n = 1)."""
    return _axis_rotation(angles, 0)


def rot_y(angles) -> np.ndarray:
    """Rotations about y. ``angles (n,)`` rad -> ``(n, 3, 3) float64`` (a scalar gives n = 1)."""
    return _axis_rotation(angles, 1)


def rot_z(angles) -> np.ndarray:
    """Rotations about z. ``angles (n,)`` rad -> ``(n, 3, 3) float64`` (a scalar gives n = 1)."""
    return _axis_rotation(angles, 2)


def make_pose(R=None, t=None) -> np.ndarray:
    """Homogeneous poses from rotations and translations.

    R: ``(n, 3, 3)`` or ``(3, 3)`` or None (identity); t: ``(n, 3)`` or ``(3,)`` or None (zero).
    Returns ``(n, 4, 4) float64``, or ``(4, 4)`` when both inputs are unbatched.
    """
    R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
    t = np.zeros(3) if t is None else np.asarray(t, dtype=np.float64)
    batch = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert_pose(T) -> np.ndarray:
    """Inverse of rigid poses ``(..., 4, 4)`` -> same shape (uses R^T, not a general inverse)."""
    T = np.asarray(T, dtype=np.float64)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def transform_points(T, pts) -> np.ndarray:
    """Apply poses to points.

    T: ``(n, 4, 4)`` or ``(4, 4)``; pts: ``(n, m, 3)`` or ``(m, 3)``.
    Returns ``(n, m, 3) float64`` when either input is batched, else ``(m, 3)``.
    """
    T = np.asarray(T, dtype=np.float64)
    pts = np.asarray(pts, dtype=np.float64)
    if T.ndim == 2 and pts.ndim == 2:
        return pts @ T[:3, :3].T + T[:3, 3]
    if T.ndim == 2:
        T = T[None]
    # matmul, not einsum: it dispatches to BLAS and is several times faster here
    return pts @ np.swapaxes(T[:, :3, :3], -1, -2) + T[:, None, :3, 3]


def transform_vectors(T, vecs) -> np.ndarray:
    """Rotate direction vectors by the rotation part of poses; shapes as :func:`transform_points`."""
    T = np.asarray(T, dtype=np.float64)
    vecs = np.asarray(vecs, dtype=np.float64)
    if T.ndim == 2 and vecs.ndim == 2:
        return vecs @ T[:3, :3].T
    if T.ndim == 2:
        T = T[None]
    return vecs @ np.swapaxes(T[:, :3, :3], -1, -2)


def axis_angle_to_matrix(rotvec) -> np.ndarray:
    """Rotation vectors (axis × angle, rad) ``(n, 3)`` -> rotations ``(n, 3, 3) float64``."""
    from scipy.spatial.transform import Rotation  # here: scipy.spatial is slow to import

    return Rotation.from_rotvec(np.asarray(rotvec, dtype=np.float64).reshape(-1, 3)).as_matrix()


def matrix_to_axis_angle(R) -> np.ndarray:
    """Rotations ``(n, 3, 3)`` -> rotation vectors ``(n, 3) float64`` with angle in [0, π]."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)).as_rotvec()


# The two quaternion conversions below (and rot_x/y/z above) stay written out rather than scipy's
# Rotation: they make the orientations PyBullet settles the objects from and the poses the scene
# files store, and scipy's formulas round differently (most rotations differ in the last bit), so
# the stored scenes would change.


def quat_xyzw_to_matrix(q) -> np.ndarray:
    """Quaternions in PyBullet order ``(x, y, z, w)``, ``(n, 4)`` -> rotations ``(n, 3, 3) float64``.

    The quaternions are normalised first.
    """
    q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - z * w)
    R[:, 0, 2] = 2 * (x * z + y * w)
    R[:, 1, 0] = 2 * (x * y + z * w)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - x * w)
    R[:, 2, 0] = 2 * (x * z - y * w)
    R[:, 2, 1] = 2 * (y * z + x * w)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quat_xyzw(R) -> np.ndarray:
    """Rotations ``(n, 3, 3)`` -> unit quaternions in PyBullet order ``(x, y, z, w)``, ``(n, 4)``, w >= 0."""
    R = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    # four candidate (unnormalised) quaternions; pick the numerically largest per rotation
    cand = np.stack(
        [
            np.stack([1 + m00 - m11 - m22, R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0], R[:, 2, 1] - R[:, 1, 2]], -1),
            np.stack([R[:, 0, 1] + R[:, 1, 0], 1 - m00 + m11 - m22, R[:, 1, 2] + R[:, 2, 1], R[:, 0, 2] - R[:, 2, 0]], -1),
            np.stack([R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1], 1 - m00 - m11 + m22, R[:, 1, 0] - R[:, 0, 1]], -1),
            np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1], 1 + m00 + m11 + m22], -1),
        ],
        axis=1,
    )  # (n, 4 candidates, 4)
    best = np.argmax(np.stack([m00 - m11 - m22, -m00 + m11 - m22, -m00 - m11 + m22, m00 + m11 + m22], -1), -1)
    q = cand[np.arange(len(R)), best]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[:, 3:4] < 0, -1.0, 1.0)


def approach_frames(approach, roll, ref_switch: float = 0.9) -> np.ndarray:
    """Rotations ``(n, 3, 3)`` whose z axis is ``approach (n, 3)`` (normalised) and whose x axis
    is rolled by ``roll (n,)`` rad about it from ``ref × z``; the reference is world z, or world
    x where ``|z_z| >= ref_switch`` (z near vertical)."""
    approach = np.asarray(approach, dtype=np.float64)
    z = approach / np.linalg.norm(approach, axis=1, keepdims=True)
    ref = np.where((np.abs(z[:, 2]) < ref_switch)[:, None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    x0 = np.cross(ref, z)
    x0 /= np.linalg.norm(x0, axis=1, keepdims=True)
    y0 = np.cross(z, x0)
    roll = np.asarray(roll, dtype=np.float64)
    c, s = np.cos(roll)[:, None], np.sin(roll)[:, None]
    x = c * x0 + s * y0
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2)


def is_rigid(T, atol: float = DEFAULT_TOLERANCES.rigid_atol) -> np.ndarray:
    """Per pose: finite, orthonormal rotation with det +1, last row (0, 0, 0, 1).

    T: ``(n, 4, 4)`` or ``(4, 4)``. Returns ``(n,) bool`` (or a 0-d bool for a single pose).
    """
    T = np.asarray(T, dtype=np.float64)
    if T.shape[-2:] != (4, 4):
        raise ValueError(f"expected (..., 4, 4) poses, got shape {T.shape}")
    finite = np.all(np.isfinite(T), axis=(-1, -2))
    Tz = np.where(np.isfinite(T), T, 0.0)
    R = Tz[..., :3, :3]
    ortho = np.all(np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)) <= atol, axis=(-1, -2))
    det = np.abs(np.linalg.det(R) - 1.0) <= atol
    bottom = np.all(np.abs(Tz[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])) <= atol, axis=-1)
    return finite & ortho & det & bottom


def check_rigid(T, name: str, atol: float = DEFAULT_TOLERANCES.rigid_atol) -> np.ndarray:
    """Validate user poses ``(n, 4, 4)`` or ``(4, 4)``; return them as float64.

    Raises :class:`InputError` naming ``name`` for a wrong shape, NaN/inf or a non-rigid pose.
    """
    try:
        arr = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of 4x4 poses, got {type(T).__name__}") from None
    if arr.ndim not in (2, 3) or arr.shape[-2:] != (4, 4):
        raise InputError(f"{name}: expected poses of shape (n, 4, 4) or (4, 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.all(np.isfinite(arr.reshape(-1, 16)), axis=1))
        raise InputError(f"{name}: pose {int(bad[0])} contains NaN or inf; pass finite rigid 4x4 poses")
    ok = np.atleast_1d(is_rigid(arr, atol))
    if not np.all(ok):
        bad = int(np.flatnonzero(~ok)[0])
        raise InputError(
            f"{name}: pose {bad} is not rigid (rotation not orthonormal with det +1 or last row "
            f"not 0 0 0 1, atol {atol:g}); pass rigid 4x4 poses"
        )
    return arr
