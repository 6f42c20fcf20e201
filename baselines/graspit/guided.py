"""GraspIt!'s GuidedPlanner refinement: the ``graspit`` method's stronger configuration
(``docs/reference/graspit-planner.md`` §10 and §9.6).

GraspIt!'s GuidedPlanner runs the SimAnnPlanner (the parent, guided potential-quality energy)
and hands the states with energy below −0.1 (at most 20, unique at state distance 0.3) to child
planners: one SimAnnPlanner per seed with STRICT_AUTO_GRASP_ENERGY and ANNEAL_STRICT for 200
steps, its neighbours drawn toward the seed (confidence 0.65 for the six pose variables, 0.5 for
the two eigengrasp amplitudes). Here the parent runs to its end first and then all children run
at once, one neighbour per child per iteration evaluated in one batch (GraspIt! runs one child at
a time beside the parent; the children do not interact, so only the order differs). The
``graspit`` method's strong configuration starts the children's counter later (K0 = 70) and
stops it sooner (100) than GraspIt! (0 to 200); :class:`ChildConfig` holds GraspIt!'s values.

The strict auto-grasp energy of a state (:class:`StrictAutoGraspEnergy`) is computed with the
harness's own closing and scoring (:func:`ddgc_bench.metrics.evaluate_grasps`), so the
grasp a child returns scores exactly what the child measured when the harness evaluates it
(closing with a coarser 3 mm hand lattice is cheaper, but its picks score worse under the
harness's 1.5 mm one: BENCHMARK.md, GraspIt! baseline):

1. ``approachToContact(30)``: the hand slides along its approach direction (palm +z) in 2 mm
   steps, up to 30 mm, to the last collision-free pose before the first collision (the planner's
   collision test, then backed off by the depth where the harness's exact distance field finds
   the hand touching); the move is kept only when the palm ends within 2.5 mm of a surface
   (GraspIt! restores the pose when the palm makes no contact);
2. the fingers close from the state's posture (autograsp, other objects and the table stop them);
3. ``E = −(30·volume + 100·max(ε, 0))``, or ``1e8`` where that is exactly 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .schedule import ANNEAL_STRICT, AnnealParams, accept_probability, biased_neighbours
from .state import AXIS_ANGLE, state_to_dofs, state_to_transform

__all__ = ["ChildConfig", "StrictAutoGraspEnergy", "child_seeds", "refine_children", "CHILD_CONFIDENCE"]

#: GuidedPlanner's bias toward the seed: position (6 variables) 0.65, posture (2) 0.5
CHILD_CONFIDENCE = np.array([0.65] * 6 + [0.5] * 2)
_NO_GRASP = 1.0e8


@dataclass(frozen=True)
class ChildConfig:
    """steps: the step counter's limit (GraspIt!: 200); params: the schedule (ANNEAL_STRICT, its
    counter from K0 = 0; a child makes ``steps − params.k0`` legal evaluations); tries:
    neighbours drawn per iteration before the iteration fails (11, as ``SimAnn::iterate``);
    max_seeds: children at most (20); seed_energy, seed_distance: a parent state seeds a child
    when its energy is below this and it lies at least this far from every better seed;
    approach, approach_step, palm_gap (m): ``approachToContact`` as above;
    max_iterations_factor: a child stops after this many × ``steps`` iterations."""

    steps: int = 200
    params: AnnealParams = ANNEAL_STRICT
    tries: int = 11
    max_seeds: int = 20
    seed_energy: float = -0.1
    seed_distance: float = 0.3
    approach: float = 0.030
    approach_step: float = 0.002
    palm_gap: float = 0.0025
    max_iterations_factor: float = 4.0


def child_seeds(states, energy, max_radius: float, config: ChildConfig = ChildConfig(),
                limit: int | None = None) -> np.ndarray:
    """Indices into ``states (n, 8)`` / ``energy (n,)`` (sorted best first) of the child seeds:
    energy below ``config.seed_energy``, unique at ``config.seed_distance``, at most
    ``min(config.max_seeds, limit)``."""
    from .planner import merge_best

    energy = np.asarray(energy, dtype=np.float64)
    ok = np.flatnonzero(energy < config.seed_energy)
    if len(ok) == 0:
        return np.zeros(0, dtype=np.int64)
    keep = ok[merge_best(np.asarray(states)[ok], energy[ok], max_radius, config.seed_distance)]
    return keep[: min(config.max_seeds, limit or config.max_seeds)]


class StrictAutoGraspEnergy:
    """STRICT_AUTO_GRASP_ENERGY on the harness's scoring (module notes).

    legal: ``states (n, 8) -> (n,) bool`` (the planner's collision test); object_T_reference
    ``(4, 4)``: the search frame in the target's frame; target: the harness's
    :class:`~ddgc_bench.metrics.evaluator.ObjectGeometry` of the target; obstacles: the fields that
    stop fingers, in the target's frame (:func:`~ddgc_bench.metrics.scene.target_frame`).
    Calling it on ``states (n, 8)`` returns ``energy (n,)``, the states after the approach
    ``(n, 8)`` and ``epsilon (n,)``.
    """

    def __init__(self, legal: Callable[[np.ndarray], np.ndarray], object_T_reference, target, obstacles,
                 config: ChildConfig = ChildConfig()):
        from ddgc_bench.geometry.fields import UnionField

        self.legal = legal
        self.object_T_reference = np.asarray(object_T_reference, dtype=np.float64)
        self.target = target
        self.obstacles = list(obstacles)
        self.scene_field = UnionField([target.field, *self.obstacles])
        self.config = config

    def approach(self, states: np.ndarray) -> np.ndarray:
        """``approachToContact``: the states ``(n, 8)`` moved toward contact (or left as they are)."""
        from ddgc_bench.hand.kinematics import forward_kinematics
        from ddgc_bench.sim.autograsp import link_min_distance
        from ddgc_bench.sim.hand_points import hand_points

        c = self.config
        n = len(states)
        offs = np.arange(1, int(round(c.approach / c.approach_step)) + 1) * c.approach_step
        T = state_to_transform(states)
        cand = np.repeat(states[:, None], len(offs), axis=1)
        cand[..., :3] += offs[None, :, None] * T[:, None, :3, 2]
        legal = self.legal(cand.reshape(-1, 8)).reshape(n, len(offs))
        free = np.cumprod(legal, axis=1).sum(axis=1)  # collision-free steps before the first collision
        moved = (free < len(offs)) & (free > 0)
        out = states.copy()
        if not moved.any():
            return out
        i = np.flatnonzero(moved)
        x = cand[i, free[i] - 1]
        pts = hand_points()
        for attempt in range(4):
            links = self._object_T_hand(x)[:, None] @ forward_kinematics(state_to_dofs(x), validate=False)
            d = link_min_distance(links, self.scene_field, pts, band=2 * c.palm_gap)
            inside = d.min(axis=1) < 0  # the planner's coarser collision test let it touch
            if attempt == 3 or not inside.any():
                break
            # back off along the approach by the depth (+0.1 mm); again if a slanted surface needs more
            depth = -d.min(axis=1)[inside] + 1e-4
            x[inside, :3] -= depth[:, None] * state_to_transform(x[inside])[:, :3, 2]
        touch = ~inside & (d[:, 0] <= c.palm_gap)
        out[i[touch]] = x[touch]
        return out

    def _close(self, x: np.ndarray):
        from ddgc_bench.metrics.evaluator import evaluate_grasps

        ev = evaluate_grasps(self._object_T_hand(x), state_to_dofs(x), self.target, self.obstacles,
                             closing="from_dofs", volume=True)
        return ev.epsilon, ev.volume

    def _object_T_hand(self, states: np.ndarray) -> np.ndarray:
        return self.object_T_reference[None] @ state_to_transform(states)

    def __call__(self, states):
        x = self.approach(np.asarray(states, dtype=np.float64))
        eps, vol = self._close(x)
        e = -(30.0 * vol + 100.0 * np.maximum(eps, 0.0))
        return np.where(e == 0.0, _NO_GRASP, e), x, eps


def refine_children(seeds: np.ndarray, energy: StrictAutoGraspEnergy, rng: np.random.Generator,
                    config: ChildConfig = ChildConfig()) -> dict:
    """Run one child per seed ``(C, 8)``; returns ``states (C, 8)`` (each child's best evaluated
    state, after its approach), ``energy (C,)``, ``epsilon (C,)`` and ``stats`` (iterations,
    evaluations, failed iterations, per-child final step counter)."""
    P = config.params
    seeds = np.asarray(seeds, dtype=np.float64)
    C = len(seeds)
    x = seeds.copy()
    e = np.full(C, _NO_GRASP)  # GraspIt!: a reset planner starts at 1e8, so its first neighbour is taken
    k = np.full(C, int(P.k0), dtype=np.int64)
    best_x, best_e, best_eps = seeds.copy(), np.full(C, np.inf), np.full(C, -1.0)
    stats = {"iterations": 0, "evaluations": 0, "failed": 0}
    max_iter = int(config.max_iterations_factor * config.steps) + 1
    it = 0
    while C and it < max_iter:
        act = np.flatnonzero(k < config.steps)
        if len(act) == 0:
            break
        it += 1
        m = config.tries
        Ty = P.neighbour_temperature(k[act])
        cand = biased_neighbours(np.repeat(x[act, None], m, axis=1), np.repeat(seeds[act, None], m, axis=1),
                                 np.repeat(Ty[:, None], m, axis=1), CHILD_CONFIDENCE, rng, AXIS_ANGLE)
        legal = energy.legal(cand.reshape(-1, 8)).reshape(len(act), m)
        ok = legal.any(axis=1)
        stats["failed"] += int((~ok).sum())
        if not ok.any():
            continue
        ch = act[ok]
        xn = cand[np.flatnonzero(ok), np.argmax(legal[ok], axis=1)]
        en, moved, eps = energy(xn)
        stats["evaluations"] += len(ch)
        jump = accept_probability(e[ch], en, P.accept_temperature(k[ch]), P.err_adj) > rng.random(len(ch))
        x[ch[jump]], e[ch[jump]] = xn[jump], en[jump]
        k[ch] += 1
        better = en < best_e[ch]
        b = ch[better]
        best_x[b], best_e[b], best_eps[b] = moved[better], en[better], eps[better]
    stats["iterations"] = it
    stats["final_step"] = k.tolist()
    best_e = np.where(np.isfinite(best_e), best_e, _NO_GRASP)
    return {"states": best_x, "energy": best_e, "epsilon": best_eps, "stats": stats}
