"""The harness side of a benchmark target: close, filter, score and rank a method's grasps.

Given the N grasps a method returned for one target, in this order:

1. everything is expressed in the **target object's frame** (the frame epsilon is defined in);
2. the one grasp evaluator, :func:`~ddgc_bench.metrics.evaluator.evaluate_grasps`, closes the
   fingers (autograsp) unless the method says its grasps are already closed, from fully open
   or, where the method asks (GraspIt!), from its returned flexions; the other objects and the
   table stop fingers like the target; a hand that starts inside the target is not closed and
   scores ε = −1;
3. **collision-free** = the hand in its final configuration (python-fcl, link meshes) touches
   neither the table nor any other object (the paper removes the others) and did not start in
   collision; the geometry of steps 2–3 is :mod:`ddgc_bench.metrics.scene`'s, which the
   dataset's in-scene labels use too (:func:`~ddgc_bench.grasps.transfer.label_in_scene`);
4. ε of the target contacts (:func:`~ddgc_bench.metrics.quality.epsilon_batch`: μ = 1, 8-edge
   cones, torques ÷ the target's max radius; the GWS volume is not needed and not computed);
5. **score** = ε for collision-free force-closure grasps, else 0; grasps are ranked by score
   (ties keep the method's order); **top-k epsilon** = the mean score of the k best, so a method
   with fewer than k usable grasps is charged 0 for each missing one;
   **paper-code value** (a compatibility column, :mod:`~ddgc_bench.metrics.paper_code`): the
   "ε" of the DDGC / Multi-FinGAN evaluation code, from the method's pose and spread with the
   fingers swept to 4 mm of the target (not the autograsp above); its score is the value for
   collision-free grasps, else 0, and **top-k paper-code** the mean of its k best scores. With
   ``rank_by="paper-code"`` (``run --quality paper-code``) grasps are ranked by that score,
   descending as the paper's code does, for the top k of steps 6 and the stored top grasps;
6. **interpenetration** of the top k = the exact volume (cm³) of the hand inside the target, the
   other objects and below the table, averaged over the *usable* grasps among the k (score > 0):
   where fewer than k grasps are usable, the colliding ones that fill the top k are not averaged
   in; a target with no usable grasp has no value (None; left out of the mean over targets).
   The mean over all k, usable or not, is kept as ``top_k_interpenetration_all_cm3``;
7. **below table** = the hand's lowest vertex is more than ``below_table_tolerance`` under the
   table top; the fraction is over all N grasps.

DOFs a float32 step past a limit (within :data:`~ddgc_bench.config.DOF_LIMIT_SLACK`) are clamped
onto it first; the DOF count and limits are read from the hand model
(:func:`~ddgc_bench.methods.contract.limit_dofs` with :data:`~ddgc_bench.hand.model.BARRETT`, the
hand the evaluator simulates), not written here. A grasp whose closing, collision check or interpenetration raises on its own fails
alone (ε −1, score 0, reason ``"harness_error"``, its message in the target's ``grasp_failures``);
the target's other grasps are scored as they would be without it.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ddgc_bench.config import (DEFAULT_PAPER_CODE, DEFAULT_QUALITY, DEFAULT_TOLERANCES, PaperCodeConfig,
                               QualityConfig, Tolerances)
from ddgc_bench.hand.kinematics import forward_kinematics_joints, pose_link_points
from ddgc_bench.hand.meshgen import load_link_meshes
from ddgc_bench.hand.model import BARRETT, dofs_to_joints
from ddgc_bench.methods.contract import MethodOutput, SceneInput
from ddgc_bench.metrics.evaluator import Closing, ObjectGeometry, evaluate_grasps
from ddgc_bench.metrics.scene import collision_free as collision_free_of
from ddgc_bench.metrics.scene import label_collisions, scene_of, target_frame

log = logging.getLogger(__name__)


@dataclass
class TargetScores:
    """Per-grasp and aggregate scores of one target (arrays are ``(N,)`` unless noted)."""

    epsilon: np.ndarray
    collision_free: np.ndarray
    below_table: np.ndarray
    score: np.ndarray
    rank: np.ndarray            # (N,) grasp indices, best first
    spread: np.ndarray
    dofs: np.ndarray            # (N, 4) final DOFs
    top_k: int
    top_k_epsilon: float
    top_k_interpenetration_cm3: float | None   # over the usable grasps of the top k (step 6)
    reasons: Counter = field(default_factory=Counter)
    failures: dict = field(default_factory=dict)   # grasp index -> why the harness could not score it
    paper_code: np.ndarray | None = None        # (N,) the paper code's value (NaN: not computed)
    paper_code_parts: np.ndarray | None = None  # (N,) int, its touching hand parts
    top_k_paper_code: float = 0.0               # mean paper-code score of its k best
    rank_by: str = "epsilon"                    # "epsilon" | "paper-code": what ``rank`` orders by
    top_k_interpenetration_all_cm3: float = 0.0  # over all of the top k, usable or not

    def summary(self) -> dict:
        """JSON-able aggregates and per-grasp lists, as stored in run results."""
        n = len(self.epsilon)
        return {
            "n_grasps": n,
            "top_k": self.top_k,
            "top_k_epsilon": float(self.top_k_epsilon),
            "top_k_interpenetration_cm3": (None if self.top_k_interpenetration_cm3 is None
                                           else float(self.top_k_interpenetration_cm3)),
            "top_k_interpenetration_all_cm3": float(self.top_k_interpenetration_all_cm3),
            "fraction_collision_free": float(self.collision_free.mean()) if n else 0.0,
            "fraction_below_table": float(self.below_table.mean()) if n else 0.0,
            "fraction_force_closure": float((self.epsilon > 0).mean()) if n else 0.0,
            "epsilon": [round(float(e), 8) for e in self.epsilon],
            "collision_free": [bool(c) for c in self.collision_free],
            "spread": [round(float(s), 6) for s in self.spread],
            "rank": [int(i) for i in self.rank],
            "reasons": {str(k): int(v) for k, v in self.reasons.items()},
            "grasp_failures": [{"grasp": int(i), "reason": str(r)} for i, r in sorted(self.failures.items())],
            "ranked_by": self.rank_by,
            "top_k_paper_code": float(self.top_k_paper_code),
            "paper_code": [None if not np.isfinite(v) else round(float(v), 8)
                           for v in (self.paper_code if self.paper_code is not None else np.full(n, np.nan))],
            "paper_code_parts": [int(p) for p in (self.paper_code_parts if self.paper_code_parts is not None
                                                  else np.zeros(n, int))],
        }


def _hand_vertices(link_poses: np.ndarray) -> np.ndarray:
    meshes = load_link_meshes()
    return pose_link_points(link_poses, [meshes[link.mesh].vertices for link in BARRETT.links])


#: reason of a grasp the harness could not score (its closing, collision check or
#: interpenetration raised for that grasp alone); the grasp scores 0 and its message is recorded
HARNESS_ERROR = "harness_error"


def _guarded(stage: str, fn, idx: np.ndarray, failures: dict[int, str]) -> list[tuple[np.ndarray, tuple]]:
    """Run ``fn(idx)`` on the grasp indices ``idx (m,)`` (it returns a tuple of arrays whose
    first axis is m); where it raises, run it one grasp at a time and record each grasp that
    raises on its own in ``failures`` (index -> ``"stage: Type: message"``). Returns
    ``[(indices, outputs)]`` of the parts that worked."""
    if len(idx) == 0:
        return []
    try:
        return [(idx, fn(idx))]
    except Exception as exc:  # noqa: BLE001 - one bad grasp fails that grasp, not the target
        if len(idx) == 1:
            i = int(idx[0])
            failures[i] = f"{stage}: {type(exc).__name__}: {exc}"
            log.warning("grasp %d could not be scored (%s)", i, failures[i])
            return []
    return [part for i in idx for part in _guarded(stage, fn, idx[idx == i], failures)]


def _scatter(parts: list[tuple[np.ndarray, tuple]], into: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Write the outputs of :func:`_guarded`'s parts into the full ``(n, ...)`` arrays ``into``
    (which hold the values of failed grasps) and return them."""
    for idx, outs in parts:
        for full, part in zip(into, outs):
            full[idx] = part
    return into


def score_grasps(scene: SceneInput, out: MethodOutput, geometry: list[ObjectGeometry], *,
                 top_k: int = 10, tolerances: Tolerances = DEFAULT_TOLERANCES,
                 quality: QualityConfig = DEFAULT_QUALITY,
                 below_table_tolerance: float = 1.0e-3, method: str = "unnamed",
                 paper_code: PaperCodeConfig = DEFAULT_PAPER_CODE, rank_by: str = "epsilon") -> TargetScores:
    """Close, filter, score and rank ``out``'s grasps on ``scene.target`` (see module notes).

    DOFs within :data:`~ddgc_bench.config.DOF_LIMIT_SLACK` of the hand's limits are clamped onto
    them; further out is a :class:`~ddgc_bench.methods.contract.MethodError` of ``method``. A grasp
    whose scoring raises on its own fails alone: ε −1, score 0, not collision-free, ranked last,
    reason :data:`HARNESS_ERROR`, its message in ``TargetScores.failures``. ``rank_by``:
    ``"epsilon"`` or ``"paper-code"`` (module notes, step 5); a grasp whose paper-code value
    raises gets NaN there (logged), its other figures are unaffected.
    """
    from ddgc_bench.methods.contract import limit_dofs

    k = scene.target
    n = len(out.world_T_hand)
    world_T_obj = np.asarray(scene.world_T_object, dtype=np.float64)
    obj_T_world, target, obstacles = target_frame(world_T_obj, k, scene.table_height, geometry)
    world_T_hand = np.asarray(out.world_T_hand, dtype=np.float64)
    obj_T_hand = obj_T_world[None] @ world_T_hand
    dofs_in = limit_dofs(np.asarray(out.dofs, dtype=np.float64).reshape(n, BARRETT.n_dofs), method, hand=BARRETT)
    others = [j for j in range(len(geometry)) if j != k]
    if rank_by not in ("epsilon", "paper-code"):
        raise ValueError(f"rank_by {rank_by!r}: expected 'epsilon' or 'paper-code'")
    if n == 0:
        empty = np.zeros(0)
        return TargetScores(empty, empty.astype(bool), empty.astype(bool), empty,
                            np.zeros(0, int), empty, np.zeros((0, BARRETT.n_dofs)), top_k, 0.0, None,
                            paper_code=empty, paper_code_parts=np.zeros(0, int), rank_by=rank_by)
    failures: dict[int, str] = {}
    everyone = np.arange(n)

    closing = Closing(out.closing)

    def close(i):
        ev = evaluate_grasps(obj_T_hand[i], dofs_in[i], target, obstacles, closing=closing,
                             tolerances=tolerances, quality=quality)
        return ev.joints, ev.dofs, ev.epsilon, ev.reasons, ev.start_collision

    joints, dofs, eps, why, start = _scatter(
        _guarded("closing", close, everyone, failures),
        (dofs_to_joints(dofs_in, validate=False), dofs_in.copy(), np.full(n, -1.0),
         np.full(n, HARNESS_ERROR, dtype=object), np.zeros(n, bool)))

    pc_value, pc_parts = _paper_code_column(obj_T_hand, dofs_in[:, 0], target, paper_code)

    placed = {f"object{j}": (geometry[j].mesh, world_T_obj[j]) for j in others}
    collision_scene = scene_of(placed, scene.table_height)
    world_links = world_T_hand[:, None] @ forward_kinematics_joints(joints)

    def collide(i):
        obj_flags, table_flags = label_collisions(world_T_hand[i], joints[i], collision_scene)
        lowest = _hand_vertices(world_links[i])[..., 2].min(axis=1)
        return collision_free_of(obj_flags, table_flags, start[i]), lowest < scene.table_height - below_table_tolerance

    live = np.array([i for i in everyone if i not in failures], dtype=int)
    collision_free, below = _scatter(_guarded("collision check", collide, live, failures),
                                     (np.zeros(n, bool), np.zeros(n, bool)))

    meshes = load_link_meshes()
    world_objs: list = []

    def penetration(i):
        from ddgc_bench.metrics.interpenetration import hand_interpenetration, to_manifold

        if not world_objs:  # the objects' solids once per target, for all its top grasps
            world_objs.extend([to_manifold(g.mesh.copy().apply_transform(world_T_obj[j]), f"object {j}")
                               for j, g in enumerate(geometry)])
        posed = [meshes[link.mesh].copy().apply_transform(world_links[int(i[0]), l])
                 for l, link in enumerate(BARRETT.links)]
        pen = hand_interpenetration(posed, world_objs, scene.table_height)
        return (np.array([float(pen.objects.sum() + pen.table) * 1e6]),)  # m³ -> cm³

    volumes: dict[int, float] = {}
    while True:  # a top grasp whose interpenetration fails drops out of the top k
        failed = np.isin(everyone, list(failures))
        eps[failed], why[failed], collision_free[failed] = -1.0, HARNESS_ERROR, False
        score = np.where(collision_free & (eps > 0), eps, 0.0)
        pc_score = np.where(collision_free & np.isfinite(pc_value), np.nan_to_num(pc_value), 0.0)
        key = score if rank_by == "epsilon" else pc_score
        rank = np.lexsort((-key, failed))  # by score, best first, failed grasps last; ties stable
        top = rank[:top_k]
        todo = [int(i) for i in top if i not in volumes and i not in failures]
        if not todo:
            break
        for i in todo:
            for _, (v,) in _guarded("interpenetration", penetration, np.array([i]), failures):
                volumes[i] = float(v[0])
    top_volumes = [volumes[int(i)] for i in top if int(i) in volumes]
    usable_volumes = [volumes[int(i)] for i in top if int(i) in volumes and key[int(i)] > 0]
    return TargetScores(eps, collision_free, below, score, rank, dofs[:, 0].copy(), dofs,
                        top_k, _top_mean(score, top_k),
                        float(np.mean(usable_volumes)) if usable_volumes else None,
                        Counter(why.tolist()), failures, pc_value, pc_parts, _top_mean(pc_score, top_k),
                        rank_by, float(np.mean(top_volumes)) if top_volumes else 0.0)


def _top_mean(score: np.ndarray, k: int) -> float:
    """Mean of the ``k`` largest of ``score (n,)``, a missing grasp counting 0."""
    best = np.sort(score)[::-1][:k]
    return float(np.concatenate([best, np.zeros(max(0, k - len(best)))]).mean())


def _paper_code_column(obj_T_hand: np.ndarray, spread: np.ndarray, target: ObjectGeometry,
                       config: PaperCodeConfig) -> tuple[np.ndarray, np.ndarray]:
    """The paper code's value and touching parts of hands ``obj_T_hand (n, 4, 4)`` with
    ``spread (n,)``: ``(value (n,), parts (n,) int)``; a grasp whose computation raises on its
    own gets NaN and 0 (logged)."""
    from ddgc_bench.metrics.paper_code import paper_code_scores, target_samples

    n = len(obj_T_hand)
    samples = target_samples(target.mesh, config)

    def value(i):
        r = paper_code_scores(obj_T_hand[i], spread[i], samples, config)
        return r.value, r.n_parts

    failed: dict[int, str] = {}
    out = _scatter(_guarded("paper-code value", value, np.arange(n), failed),
                   (np.full(n, np.nan), np.zeros(n, np.int64)))
    return out
