"""Collision queries with python-fcl: BVH models of meshes, a static scene, batched hand checks.

A :class:`CollisionScene` holds named static meshes (the objects, in the world frame) and an
optional table (the slab
z <= table_height, a 200 m wide, 100 m thick ``fcl.Box``: ``fcl.Halfspace`` has an infinite
bounding box, which crashes the AABB-tree manager) in a
``DynamicAABBTreeCollisionManager``. The hand side is a list of link BVH models (link frame) and
link poses ``world_T_link (B, L, 4, 4)``; each grasp updates the link transforms of one reusable
manager and collides it against the scene manager.

Collision means the triangle meshes intersect (touching within floating point counts); it is a
yes/no test, not a penetration depth.
"""

from __future__ import annotations

import hashlib
import logging
from typing import Mapping, Sequence

import fcl
import numpy as np
import trimesh

from ddgc_bench.errors import InputError, MeshError

log = logging.getLogger(__name__)

_BVH_CACHE: dict[str, fcl.BVHModel] = {}
_BVH_CACHE_MAX = 512
_TABLE_EXTENT = 200.0


def _mesh_key(v: np.ndarray, f: np.ndarray) -> str:
    h = hashlib.blake2b(digest_size=16)
    h.update(np.ascontiguousarray(v, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(f, dtype=np.int64).tobytes())
    return h.hexdigest()


def bvh_from_trimesh(mesh: trimesh.Trimesh, name: str = "mesh") -> fcl.BVHModel:
    """An ``fcl.BVHModel`` (OBBRSS) of a triangle mesh, cached by mesh content."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0 or not np.isfinite(v).all():
        raise MeshError(f"{name}: empty mesh or non-finite vertices; cannot build a collision model")
    key = _mesh_key(v, f)
    model = _BVH_CACHE.get(key)
    if model is None:
        model = fcl.BVHModel()
        model.beginModel(len(v), len(f))
        model.addSubModel(v, f)
        model.endModel()
        if len(_BVH_CACHE) >= _BVH_CACHE_MAX:
            _BVH_CACHE.pop(next(iter(_BVH_CACHE)))
        _BVH_CACHE[key] = model
    return model


def _check_poses(name: str, poses: np.ndarray, atol: float = 1e-6) -> np.ndarray:
    T = np.asarray(poses, dtype=np.float64)
    if T.shape[-2:] != (4, 4):
        raise InputError(f"{name}: expected (..., 4, 4) poses, got shape {T.shape}")
    if not np.isfinite(T).all():
        raise InputError(f"{name}: poses contain NaN or inf")
    R = T[..., :3, :3]
    err = np.abs(np.einsum("...ji,...jk->...ik", R, R) - np.eye(3)).max(initial=0.0)
    if err > atol or (T.size and (np.linalg.det(R) <= 0).any()) or \
            np.abs(T[..., 3, :] - np.array([0, 0, 0, 1.0])).max(initial=0.0) > atol:
        raise InputError(f"{name}: not rigid transforms (rotation not orthonormal or last row "
                         "not [0, 0, 0, 1])")
    return T


def _transform(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(T[:3, :3], T[:3, 3])


class CollisionScene:
    """Static world: named meshes (world frame) and an optional table half-space z <= height.

    objects: mapping name -> trimesh (world frame), or a sequence (named "0", "1", ...).
    table_height: None for no table.
    """

    def __init__(self, objects: Mapping[str, trimesh.Trimesh] | Sequence[trimesh.Trimesh] = (),
                 table_height: float | None = None):
        if not isinstance(objects, Mapping):
            objects = {str(i): m for i, m in enumerate(objects)}
        self.names: list[str] = list(objects)
        self._objs: list[fcl.CollisionObject] = [
            fcl.CollisionObject(bvh_from_trimesh(m, f"objects[{k!r}]"), fcl.Transform())
            for k, m in objects.items()]
        self.table_height = table_height
        self._table = None
        if table_height is not None:
            # a large box rather than fcl.Halfspace: an infinite AABB crashes the AABB-tree manager
            e = _TABLE_EXTENT
            self._table = fcl.CollisionObject(
                fcl.Box(e, e, e / 2),
                fcl.Transform(np.eye(3), np.array([0.0, 0.0, float(table_height) - e / 4])))
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        all_objs = self._objs + ([self._table] if self._table is not None else [])
        if all_objs:
            self.manager.registerObjects(all_objs)
        self.manager.setup()

    @property
    def empty(self) -> bool:
        return not self._objs and self._table is None

    def per_object(self, manager) -> tuple[np.ndarray, bool]:
        """Flags ``(n_obj,) bool`` and the table flag for a hand manager already posed."""
        flags = np.zeros(len(self._objs), bool)
        for i, o in enumerate(self._objs):
            data = fcl.CollisionData()
            manager.collide(o, data, fcl.defaultCollisionCallback)
            flags[i] = data.result.is_collision
        table = False
        if self._table is not None:
            data = fcl.CollisionData()
            manager.collide(self._table, data, fcl.defaultCollisionCallback)
            table = data.result.is_collision
        return flags, table

    def collides(self, meshes_with_poses: Sequence[tuple[trimesh.Trimesh, np.ndarray]]) -> bool:
        """True when any (mesh, world_T_mesh (4, 4)) touches an object or the table."""
        geoms = [bvh_from_trimesh(m, f"meshes_with_poses[{i}]")
                 for i, (m, _) in enumerate(meshes_with_poses)]
        poses = np.stack([np.asarray(T, dtype=np.float64) for _, T in meshes_with_poses]) \
            if meshes_with_poses else np.zeros((0, 4, 4))
        return bool(any_collision(geoms, poses[None], self)[0])


class _HandManager:
    """Reusable fcl manager for L link geometries whose transforms change per grasp."""

    def __init__(self, link_geoms: Sequence[fcl.CollisionGeometry]):
        self.objs = [fcl.CollisionObject(g, fcl.Transform()) for g in link_geoms]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        if self.objs:
            self.manager.registerObjects(self.objs)
        self.manager.setup()

    def pose(self, T: np.ndarray) -> None:
        for o, t in zip(self.objs, T):
            o.setTransform(_transform(t))
        self.manager.update()


def any_collision(link_geoms: Sequence[fcl.CollisionGeometry], link_poses: np.ndarray,
                  scene: CollisionScene) -> np.ndarray:
    """Whether each grasp's hand touches the scene.

    link_geoms: L fcl geometries in their link frames (e.g. :func:`bvh_from_trimesh`).
    link_poses: ``(B, L, 4, 4) float64`` world_T_link. Returns ``(B,) bool``.
    """
    T = _check_poses("link_poses", link_poses)
    if T.ndim != 4 or T.shape[1] != len(link_geoms):
        raise InputError(f"link_poses: expected shape (B, {len(link_geoms)}, 4, 4), got {T.shape}")
    out = np.zeros(T.shape[0], bool)
    if scene.empty or not link_geoms:
        return out
    hand = _HandManager(link_geoms)
    for b in range(T.shape[0]):
        hand.pose(T[b])
        data = fcl.CollisionData()
        hand.manager.collide(scene.manager, data, fcl.defaultCollisionCallback)
        out[b] = data.result.is_collision
    return out


def collision_flags(link_geoms: Sequence[fcl.CollisionGeometry], link_poses: np.ndarray,
                    scene: CollisionScene) -> tuple[np.ndarray, np.ndarray]:
    """Per-object flags ``(B, n_obj) bool`` (order of ``scene.names``) and table flags ``(B,)``."""
    T = _check_poses("link_poses", link_poses)
    if T.ndim != 4 or T.shape[1] != len(link_geoms):
        raise InputError(f"link_poses: expected shape (B, {len(link_geoms)}, 4, 4), got {T.shape}")
    flags = np.zeros((T.shape[0], len(scene.names)), bool)
    table = np.zeros(T.shape[0], bool)
    if not link_geoms:
        return flags, table
    hand = _HandManager(link_geoms)
    for b in range(T.shape[0]):
        hand.pose(T[b])
        flags[b], table[b] = scene.per_object(hand.manager)
    return flags, table


def min_distance(link_geoms: Sequence[fcl.CollisionGeometry], link_poses: np.ndarray,
                 scene: CollisionScene, include_table: bool = True) -> np.ndarray:
    """Smallest distance ``(B,) float64`` (m) between the hand and the scene objects (and the
    table if asked); 0.0 where they collide (fcl reports no penetration depth here); inf for an
    empty scene."""
    T = _check_poses("link_poses", link_poses)
    if T.ndim != 4 or T.shape[1] != len(link_geoms):
        raise InputError(f"link_poses: expected shape (B, {len(link_geoms)}, 4, 4), got {T.shape}")
    targets = list(scene._objs) + ([scene._table] if include_table and scene._table is not None
                                   else [])
    out = np.full(T.shape[0], np.inf)
    if not targets or not link_geoms:
        return out
    hand = _HandManager(link_geoms)
    for b in range(T.shape[0]):
        hand.pose(T[b])
        best = np.inf
        for link in hand.objs:
            for o in targets:
                res = fcl.DistanceResult()
                d = fcl.distance(link, o, fcl.DistanceRequest(), res)
                best = min(best, max(float(d), 0.0))
        out[b] = best
    return out
