"""The one grasp evaluator: closing, contacts and quality of many grasps on one target.

Every place that scores a grasp calls :func:`evaluate_grasps`: the canonical grasp labels
(:mod:`ddgc_bench.grasps.canonical`), the dataset's in-scene labels
(:func:`ddgc_bench.grasps.transfer.label_in_scene`), the benchmark harness
(:mod:`ddgc_bench.runner.evaluate`; both with :mod:`ddgc_bench.metrics.scene`'s geometry)
and the GraspIt! planner's strict energy and final scoring (:mod:`ddgc_baselines.graspit`). It does,
for hands ``obj_T_hand (B, 4, 4)`` in the target object's frame:

1. **closing** (:class:`Closing`): ``"open"`` closes the fingers with
   :func:`~ddgc_bench.sim.autograsp.autograsp` from fully open; ``"from_dofs"`` from the
   given flexions (GraspIt! closes from its current posture); ``"none"`` takes the given DOFs as
   final and only looks for contacts there. The target and every obstacle (other objects, the
   table, posed in the target's frame) stop the fingers; only target contacts count;
2. **start collision**: a hand whose palm penetrates the target (or, when closing, the scene) at
   the given pose is no grasp: it is not closed, ε = −1, reason ``"start_collision"``;
3. **quality** of the target contacts: :func:`~ddgc_bench.metrics.quality.epsilon_batch` with the
   :class:`~ddgc_bench.config.QualityConfig` given (friction, cone, ``hull="exact"|"graspit"``),
   torques ÷ the target's max radius about its centre of mass; the GWS volume on request. With
   the soft 20-edge cone each contact's torsion comes from the local curvature of hand and
   object (:func:`~ddgc_bench.sim.contacts.contact_torsion`, GraspIt!'s mattress model).

The result is a struct of arrays (:class:`GraspEvaluation`); the evaluator owns no ranking, no
collision-free label and no interpenetration (the harness adds those where it needs them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ddgc_bench.config import DEFAULT_QUALITY, DEFAULT_TOLERANCES, Closing, QualityConfig, Tolerances
from ddgc_bench.errors import InputError, unknown_name_error
from ddgc_bench.hand.kinematics import forward_kinematics_joints
from ddgc_bench.hand.model import dofs_to_joints
from ddgc_bench.sim.autograsp import autograsp, hand_contacts
from ddgc_bench.sim.contacts import Contacts
from ddgc_bench.sim.hand_points import hand_points

__all__ = ["Closing", "GraspEvaluation", "ObjectGeometry", "START_COLLISION", "contact_quality",
           "evaluate_grasps"]

#: The reason of a hand that already penetrates the target at its given pose.
START_COLLISION = "start_collision"


@dataclass
class ObjectGeometry:
    """What the evaluator needs of the target: its distance field (object frame, which has the
    centre of mass at ``com``), its max radius (com to farthest vertex) and, for the harness's
    interpenetration, its mesh (may be None)."""

    mesh: object
    field: object
    max_radius: float
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class GraspEvaluation:
    """The evaluation of B grasps (arrays ``(B, ...)``; contacts as a struct of arrays).

    start_collision ``(B,) bool``; joints ``(B, 8)`` final joint values; dofs ``(B, 4)`` final
    DOFs; link_contact ``(B, 9) bool`` links touching the target; cycles ``(B,) int64`` closing
    cycles (0 without closing); contacts :class:`Contacts` on the target (grasp = batch index);
    epsilon ``(B,)`` (−1 where not force closure); volume ``(B,)`` (NaN unless asked for);
    reasons ``(B,) object`` (``"ok"`` or why ε is −1).
    """

    start_collision: np.ndarray
    joints: np.ndarray
    dofs: np.ndarray
    link_contact: np.ndarray
    cycles: np.ndarray
    contacts: Contacts
    epsilon: np.ndarray
    volume: np.ndarray
    reasons: np.ndarray

    def __len__(self) -> int:
        return len(self.epsilon)

    @staticmethod
    def concat(parts: Sequence[GraspEvaluation]) -> GraspEvaluation:
        """One evaluation of the grasps of ``parts``, in order."""
        sizes = [len(p) for p in parts]
        offsets = np.cumsum([0, *sizes[:-1]]).tolist()
        arrays = {k: np.concatenate([getattr(p, k) for p in parts])
                  for k in ("start_collision", "joints", "dofs", "link_contact", "cycles",
                            "epsilon", "volume", "reasons")}
        return GraspEvaluation(contacts=Contacts.concat([p.contacts for p in parts], offsets),
                               **arrays)


def contact_quality(contacts: Contacts, start_collision: np.ndarray, com, max_radius: float,
                    quality: QualityConfig = DEFAULT_QUALITY, volume: bool = True):
    """Epsilon and volume of B grasps' contacts (object frame); a hand that started inside the
    object is no grasp: epsilon −1, volume 0, reason ``"start_collision"``. ``volume=False``
    skips the volume (NaN; see :func:`~ddgc_bench.metrics.quality.epsilon_batch`).

    contacts: :class:`~ddgc_bench.sim.contacts.Contacts` of the batch (with their ``torsion``
    for the soft20 cone); start_collision ``(B,) bool``. Returns ``epsilon (B,)``, ``volume (B,)``, ``reasons (B,) object``.
    """
    from ddgc_bench.metrics.quality import epsilon_batch

    start = np.asarray(start_collision, dtype=bool)
    soft = quality.cone == "soft20" and quality.mu > 0
    p, n, m, *tau = contacts.padded(len(start), torsion=soft)
    q = epsilon_batch(p, n, com, max_radius, m & ~start[:, None], config=quality, volume=volume,
                      torsion_limits=tau[0] if soft else None)
    eps, vol = q.epsilon.copy(), q.volume.copy()
    reasons = np.array([str(x) for x in q.reasons], dtype=object)
    eps[start], reasons[start] = -1.0, START_COLLISION
    if volume:
        vol[start] = 0.0
    return eps, vol, reasons


def _closing(value) -> Closing:
    try:
        return Closing(str(value))
    except ValueError:
        raise unknown_name_error("closing", str(value), [c.value for c in Closing]) from None


def _with_torsion(contacts: Contacts, W: np.ndarray, joints: np.ndarray, target: ObjectGeometry,
                  tolerances: Tolerances) -> Contacts:
    """The contacts with GraspIt!'s per-contact soft torsion (needs the target's mesh)."""
    from ddgc_bench.hand.meshgen import load_link_meshes
    from ddgc_bench.hand.model import BARRETT
    from ddgc_bench.sim.contacts import contact_torsion

    if target.mesh is None:
        raise InputError("quality cone 'soft20': the target's mesh is needed for the contacts' "
                         "torsion; give ObjectGeometry(mesh=...)")
    meshes = load_link_meshes()
    links = W[:, None] @ forward_kinematics_joints(joints)
    return contact_torsion(contacts, target.mesh, links, [meshes[l.mesh] for l in BARRETT.links],
                           tolerances)


def _evaluate_chunk(W: np.ndarray, dofs: np.ndarray, target: ObjectGeometry, obstacles,
                    closing: Closing, tolerances: Tolerances, quality: QualityConfig,
                    volume: bool) -> GraspEvaluation:
    if closing is Closing.NONE:
        joints = dofs_to_joints(dofs)
        links = W[:, None] @ forward_kinematics_joints(joints)
        contacts = hand_contacts(links, target.field, hand_points(tolerances.hand_point_spacing),
                                 threshold=tolerances.contact_distance,
                                 merge_cell=tolerances.contact_merge_distance,
                                 max_per_link=tolerances.max_contacts_per_link,
                                 model=tolerances.contact_model)
        start = target.field.signed_distance(W[:, :3, 3]) < 0  # palm origin inside
        link_contact, cycles, final = contacts.link_flags(len(W)), np.zeros(len(W), np.int64), dofs
    else:
        start_flexion = dofs[:, 1:4] if closing is Closing.FROM_DOFS else None
        r = autograsp(W, dofs[:, 0], target.field, obstacles, tolerances=tolerances,
                      start_flexion=start_flexion)
        joints, final, contacts, start = r.joints, r.dofs, r.contacts, r.start_collision
        link_contact, cycles = r.link_contact, r.cycles
    if quality.cone == "soft20" and quality.mu > 0:  # soft contacts need each contact's torsion
        contacts = _with_torsion(contacts, W, joints, target, tolerances)
    eps, vol, why = contact_quality(contacts, start, target.com, target.max_radius, quality, volume)
    return GraspEvaluation(np.asarray(start, bool), joints, np.asarray(final, np.float64),
                           link_contact, np.asarray(cycles, np.int64), contacts, eps, vol, why)


def evaluate_grasps(obj_T_hand, dofs, target: ObjectGeometry, obstacles: Sequence = (), *,
                    closing: Closing | str = Closing.OPEN,
                    tolerances: Tolerances = DEFAULT_TOLERANCES,
                    quality: QualityConfig = DEFAULT_QUALITY, volume: bool = False,
                    batch: int = 512) -> GraspEvaluation:
    """Close, find contacts and score B grasps on ``target`` (see the module notes).

    obj_T_hand: ``(B, 4, 4)`` palm poses in the target's frame; dofs: ``(B, 4)`` (spread, f1, f2,
    f3) rad, or ``(B,)`` spreads with open fingers; target: :class:`ObjectGeometry`; obstacles:
    distance fields in the target's frame that stop the fingers (the table as a plane field, the
    other objects as posed fields); closing: :class:`Closing`; volume: also the GWS volume
    (qhull; several times slower). Works in chunks of ``batch`` grasps.
    Returns :class:`GraspEvaluation`; raises InputError for NaN or non-rigid poses, DOFs outside
    the hand's limits or an unknown closing.
    """
    closing = _closing(closing)
    W = np.asarray(obj_T_hand, dtype=np.float64).reshape(-1, 4, 4)
    d = np.asarray(dofs, dtype=np.float64)
    if d.ndim <= 1:  # spreads only: fingers open
        d = np.concatenate([np.broadcast_to(d, (len(W),))[:, None], np.zeros((len(W), 3))], axis=1)
    parts = [_evaluate_chunk(W[i:i + batch], d[i:i + batch], target, list(obstacles), closing,
                             tolerances, quality, volume)
             for i in range(0, len(W), batch)]
    if not parts:
        z = np.zeros(0)
        return GraspEvaluation(z.astype(bool), np.zeros((0, 8)), np.zeros((0, 4)),
                               np.zeros((0, 9), bool), z.astype(np.int64), Contacts.empty(), z,
                               z.copy(), z.astype(object))
    return parts[0] if len(parts) == 1 else GraspEvaluation.concat(parts)
