"""Scene scoring geometry: what the benchmark harness and the dataset's in-scene labels share.

A grasp on target object ``k`` of a scene is scored in ``k``'s frame (the frame ε is defined in):

* :func:`object_field` — an object's autograsp field (its cached SDF grid made exact near the
  surface, kept in memory by content); the canonical grasps close on the same field;
* :func:`object_geometry` — an object's :class:`~ddgc_bench.metrics.evaluator.ObjectGeometry`
  (that field at the default resolution; max radius about the mesh origin);
* :func:`target_frame` — ``obj_T_world`` of the target and the fields that stop its fingers there:
  the other objects (posed fields) and the table (a plane field);
* :func:`scene_of` / :func:`label_collisions` — python-fcl link-mesh collisions of posed hands with
  the other objects and the table (:mod:`ddgc_bench.geometry.collision`);
* :func:`collision_free` — the harness's label: the final hand touches neither the table nor an
  other object, and the evaluator did not find it in collision at the start pose;
* :func:`static_collisions` — the links closing does not move (the palm, and the knuckles, which
  follow the spread only) against the same scene: one of them touching the scene at the start
  pose is a hand that is not collision-free whatever the closing does (an exact, cheap necessary
  condition).

:func:`ddgc_bench.runner.evaluate.score_grasps` (the harness) and
:func:`ddgc_bench.grasps.transfer.label_in_scene` (the dataset's in-scene labels) both build on
these, so a stored label is what the harness gives for the same grasp.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ddgc_bench.geometry.fields import PlaneField, RefinedGridField, TransformedField
from ddgc_bench.metrics.evaluator import ObjectGeometry

if TYPE_CHECKING:  # python-fcl is imported only where collisions are checked
    import trimesh

    from ddgc_bench.geometry.collision import CollisionScene
    from ddgc_bench.hand.model import HandModel

__all__ = ["FIELD_RESOLUTION", "object_field", "object_geometry", "target_frame", "scene_of",
           "label_collisions", "collision_free", "static_collisions", "static_links"]

#: SDF grid nodes per axis of the objects' autograsp fields (the harness's, and the canonical
#: grasps' default ``CanonicalParams.sdf_resolution``)
FIELD_RESOLUTION = 64

#: the last few objects' fields in this process, by content key (a planner or the harness asks
#: for the same scene's objects once per target, and each field builds the refinement's search
#: tree)
_FIELDS: OrderedDict = OrderedDict()
_FIELDS_SIZE = 16


def object_field(mesh: "trimesh.Trimesh", resolution: int = FIELD_RESOLUTION,
                 content_key: str | None = None) -> RefinedGridField:
    """The autograsp field of an object: its cached SDF grid of ``resolution`` nodes per axis,
    made exact near the surface (the last 16 are kept in memory, by ``content_key`` or else by
    the mesh's arrays)."""
    from ddgc_bench.objects import cache as obj_cache

    if content_key is None:  # a mesh without a record: key it by its arrays
        h = hashlib.sha256(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
        mesh_key = "mesh:" + h.hexdigest()
    key = (content_key or mesh_key, int(resolution))
    if key in _FIELDS:
        _FIELDS.move_to_end(key)
        return _FIELDS[key]
    grid = obj_cache.sdf_grid(mesh, resolution=resolution, content_key=content_key)
    field = RefinedGridField.from_grid_and_mesh(grid, mesh)
    _FIELDS[key] = field
    while len(_FIELDS) > _FIELDS_SIZE:
        _FIELDS.popitem(last=False)
    return field


def object_geometry(mesh: "trimesh.Trimesh", content_key: str | None = None) -> ObjectGeometry:
    """The harness geometry of an object: its :func:`object_field` at :data:`FIELD_RESOLUTION`
    (cached by ``content_key``, or by the mesh's arrays) and its max vertex radius about the
    mesh origin."""
    fld = object_field(mesh, content_key=content_key)
    return ObjectGeometry(mesh, fld, float(np.linalg.norm(mesh.vertices, axis=1).max()))


def target_frame(world_T_object, target: int, table_height: float,
                 geometry: Sequence[ObjectGeometry]):
    """The target's frame and the fields that stop fingers there.

    world_T_object: ``(K, 4, 4) float`` the scene's object poses; target: the index ``k``;
    table_height: the table top is the plane z = table_height (world); geometry: the K objects'
    :class:`ObjectGeometry`. Returns ``(obj_T_world (4, 4), geometry[k], obstacles)``: the other
    objects and the table, as distance fields posed in the target's frame.
    """
    from ddgc_bench.geometry.se3 import invert_pose

    k = int(target)
    world_T_obj = np.asarray(world_T_object, dtype=np.float64)
    obj_T_world = invert_pose(world_T_obj[k])
    obstacles = [TransformedField(geometry[j].field, obj_T_world @ world_T_obj[j])
                 for j in range(len(geometry)) if j != k]
    obstacles.append(TransformedField(PlaneField(float(table_height)), obj_T_world))
    return obj_T_world, geometry[k], obstacles


def scene_of(others: "Mapping[str, tuple[trimesh.Trimesh, np.ndarray]] | Sequence[tuple[trimesh.Trimesh, np.ndarray]]",
             table_height: float | None = 0.0) -> "CollisionScene":
    """A :class:`~ddgc_bench.geometry.collision.CollisionScene` of the non-target objects
    ``{name: (mesh (object frame), world_T_object (4, 4))}`` (or a sequence of pairs) and the
    table top at ``table_height`` (None: no table)."""
    from ddgc_bench.geometry.collision import CollisionScene
    from ddgc_bench.geometry.se3 import check_rigid

    if not isinstance(others, Mapping):
        others = {str(i): v for i, v in enumerate(others)}
    placed = {}
    for name, (mesh, T) in others.items():
        T = check_rigid(T, f"world_T_object of '{name}'")
        m = mesh.copy()
        m.apply_transform(T)
        placed[name] = m
    return CollisionScene(placed, table_height=table_height)


def _world_links(world_T_hand: np.ndarray, joints: np.ndarray, hand) -> np.ndarray:
    from ddgc_bench.geometry.se3 import check_rigid
    from ddgc_bench.hand.kinematics import forward_kinematics_joints

    W = check_rigid(world_T_hand, "world_T_hand")
    if W.ndim == 2:
        W = W[None]
    return W[:, None] @ forward_kinematics_joints(joints, hand)


def label_collisions(world_T_hand: np.ndarray, joints: np.ndarray, scene: "CollisionScene",
                     hand: "HandModel | None" = None) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp, collisions of the posed hand with the scene: ``world_T_hand (n, 4, 4)``,
    ``joints (n, 8)`` -> ``object flags (n, n_objects) bool`` (order ``scene.names``) and
    ``table flags (n,) bool``."""
    from ddgc_bench.geometry.collision import collision_flags
    from ddgc_bench.hand.model import BARRETT
    from ddgc_bench.hand.surface import fcl_link_geometry

    hand = hand or BARRETT
    links = _world_links(world_T_hand, joints, hand)
    return collision_flags([fcl_link_geometry(link.mesh) for link in hand.links], links, scene)


def collision_free(object_flags: np.ndarray, table_flags: np.ndarray,
                   start_collision: np.ndarray) -> np.ndarray:
    """The harness's collision-free label ``(n,) bool`` from :func:`label_collisions`' flags of
    the final hands (``(n, n_objects)``, ``(n,)``) and the evaluator's ``start_collision (n,)``."""
    return ~(np.asarray(object_flags, bool).any(axis=1) | np.asarray(table_flags, bool)) \
        & ~np.asarray(start_collision, bool)


def static_links(hand: "HandModel | None" = None) -> list[int]:
    """Indices of the links that closing the fingers does not move: the palm and the links that
    follow only a spread joint (the BH8-280's two knuckles)."""
    from ddgc_bench.hand.model import BARRETT

    hand = hand or BARRETT
    return [i for i, link in enumerate(hand.links)
            if link.joint < 0 or hand.joints[link.joint].dof == 0]


def static_collisions(world_T_hand: np.ndarray, spread: np.ndarray, scene: "CollisionScene",
                      hand: "HandModel | None" = None) -> tuple[np.ndarray, np.ndarray]:
    """Collisions with ``scene`` of each hand's :func:`static_links` (palm and knuckles) at
    ``spread (n,)`` rad: ``world_T_hand (n, 4, 4)`` -> ``object flags (n, n_objects) bool`` and
    ``table flags (n,) bool``. Closing keeps the spread, and these links are posed exactly as
    :func:`label_collisions` poses them, so a flag set here is set there for the same hand and
    spread whatever its flexions."""
    from ddgc_bench.geometry.collision import collision_flags
    from ddgc_bench.hand.model import BARRETT, dofs_to_joints
    from ddgc_bench.hand.surface import fcl_link_geometry

    hand = hand or BARRETT
    W = np.asarray(world_T_hand, dtype=np.float64).reshape(-1, 4, 4)
    dofs = np.zeros((len(W), len(hand.dofs)))
    dofs[:, 0] = spread
    fixed = static_links(hand)
    links = _world_links(W, dofs_to_joints(dofs, hand, validate=False), hand)[:, fixed]
    return collision_flags([fcl_link_geometry(hand.links[i].mesh) for i in fixed], links, scene)
