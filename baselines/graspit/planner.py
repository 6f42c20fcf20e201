"""GraspIt!'s ``SimAnnPlanner`` for many independent chains at once
(``docs/reference/graspit-planner.md`` §4, §7).

Each chain is one GraspIt! run: it starts at the reset state (hand open, 0.35 m above the object
in its frame) with energy 1e8 and step counter K0, and stops when the counter reaches
``steps``; the counter grows by one per legal evaluation, so 75000 steps are 45000 evaluations.
Illegal neighbours (collisions) are rejected without an energy and do not advance the counter.

Backends: ``numba`` (default when installed) runs each chain sequentially and exactly in a
compiled kernel (:mod:`.kernel_chain`), chains on parallel threads, one xoshiro stream per chain
(a chain's result does not depend on how many run beside it); ``numpy`` is the vectorised
reference below, kept for testing.

Speculative blocks (numpy backend): per iteration every chain draws ``block`` neighbours of its current state at
once and they are evaluated together; they are then taken in order as GraspIt! would try them —
illegal ones skipped, each legal one tested for acceptance at its own step's temperature — up to
the first jump, and the rest are discarded. Since a rejected neighbour leaves the state unchanged,
this is the sequential algorithm, except that a block's neighbours are drawn with the
temperature of the block's first step (T_y changes by under 0.2 % over 16 steps at k ≥ 30000);
``block=1`` is exact.

Best list (per chain): 20 entries; a jump whose energy is below the worst entry (or below 1e5
while the list is not full) is offered; if a listed state lies within 0.2 (``state_distance``,
translation ÷ the target's max radius, rotation 0.5·angle/π) only the lower-energy one is kept.

A wider search (``restarts``, ``random_start_fraction``; the ``graspit`` method's ``restarts`` and
``random_starts`` options): some chains start from uniformly drawn states, and in further rounds
every chain restarts the schedule (counter back to K0, energy 1e8) from the best state of its
list — GraspIt!'s ``mRepeat`` loop. (The method's strong configuration is GraspIt!'s
GuidedPlanner stage, :mod:`.guided`.)
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from ddgc_bench.errors import InputError
from ddgc_bench.jobs.executors import thread_budget

from .energy import ENERGIES, Evaluator, SceneGeometry, hand_collider
from .schedule import ANNEAL_DEFAULT, AnnealParams, accept_probability, evaluations, neighbours
from .state import AXIS_ANGLE, state_distance, state_to_dofs, state_to_transform, state_to_world

__all__ = ["PlannerConfig", "PlanResult", "plan", "BestList", "merge_best"]

log = logging.getLogger(__name__)

BACKENDS = ("auto", "numba", "numpy")
_START_ENERGY = 1.0e8
_OFFER_BELOW = 1.0e5


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings. ``steps``: GraspIt!'s max_steps (the counter starts at ``params.k0``);
    ``chains``: independent runs; ``block``: neighbours drawn per chain and iteration;
    ``best_size`` / ``unique_distance``: the best list; ``spacing``: hand lattice spacing (m) of
    the collision test; ``restarts``, ``random_start_fraction``: the wider search above;
    ``max_tries_factor``: a chain stops after this many × its evaluations in tries (stuck in
    illegal states); ``backend``: ``"numba"`` (compiled sequential chains, :mod:`.kernel_chain`),
    ``"numpy"`` (the vectorised reference with speculative blocks) or ``"auto"`` (numba when
    installed and the scene has only grids and planes); ``threads``: worker threads for the
    compiled chains (0: :func:`~ddgc_bench.jobs.executors.thread_budget`, one per CPU core, but
    1 inside a harness work unit; results do not depend on it)."""

    steps: int = 75000
    chains: int = 4
    energy: str = "guided_potential_quality"
    params: AnnealParams = ANNEAL_DEFAULT
    block: int = 8
    best_size: int = 20
    unique_distance: float = 0.2
    spacing: float = 3.0e-3
    restarts: int = 0
    random_start_fraction: float = 0.0
    max_tries_factor: float = 4.0
    backend: str = "auto"
    threads: int = 0

    def check(self) -> None:
        if self.energy not in ENERGIES:
            from ddgc_bench.errors import unknown_name_error

            raise unknown_name_error("energy", self.energy, ENERGIES)
        if self.steps < 1 or self.chains < 1 or self.block < 1 or self.best_size < 1:
            raise InputError("PlannerConfig: steps, chains, block and best_size must be >= 1")
        if self.restarts < 0 or not 0.0 <= self.random_start_fraction <= 1.0:
            raise InputError("PlannerConfig: restarts >= 0 and random_start_fraction in [0, 1] needed")
        if self.backend not in BACKENDS:
            from ddgc_bench.errors import unknown_name_error

            raise unknown_name_error("backend", self.backend, BACKENDS)


class BestList:
    """Per-chain best lists as arrays: states ``(C, S, 8)``, energies ``(C, S)`` (inf = empty),
    gq ``(C, S)``, approach-frame positions ``(C, S, 3)`` and rotations ``(C, S, 3, 3)``."""

    def __init__(self, chains: int, size: int, max_radius: float, unique_distance: float):
        self.states = np.zeros((chains, size, 8))
        self.energy = np.full((chains, size), np.inf)
        self.gq = np.full((chains, size), -1.0)
        self.pos = np.zeros((chains, size, 3))
        self.rot = np.tile(np.eye(3), (chains, size, 1, 1))
        self.max_radius = float(max_radius)
        self.unique_distance = float(unique_distance)
        self.offers = 0

    def offer(self, chain: np.ndarray, states: np.ndarray, energy: np.ndarray, gq: np.ndarray) -> None:
        """Offer one state per listed (distinct) chain: ``chain (n,)``, ``states (n, 8)``, ``energy (n,)``."""
        worst = self.energy[chain].max(axis=1)
        ok = (energy < _OFFER_BELOW) & (energy < worst)
        if not ok.any():
            return
        chain, states, energy, gq = chain[ok], states[ok], energy[ok], gq[ok]
        self.offers += len(chain)
        T = state_to_transform(states)
        pos, rot = T[:, :3, 3], T[:, :3, :3]
        E = self.energy[chain]
        d = state_distance(pos[:, None], rot[:, None], self.pos[chain], self.rot[chain], self.max_radius)
        near = np.isfinite(E) & (d < self.unique_distance)
        keep = ~(near & (E <= energy[:, None])).any(axis=1)
        if not keep.any():
            return
        chain, states, energy, gq, pos, rot = (a[keep] for a in (chain, states, energy, gq, pos, rot))
        E = np.where(near[keep], np.inf, E[keep])  # drop the listed states the new one beats
        slot = np.argmax(E, axis=1)
        E[np.arange(len(chain)), slot] = energy
        self.energy[chain] = E
        self.states[chain, slot] = states
        self.gq[chain, slot] = gq
        self.pos[chain, slot] = pos
        self.rot[chain, slot] = rot

    def sorted(self):
        """Entries of all chains: ``states (n, 8)``, ``energy (n,)``, ``gq (n,)``, ``chain (n,)``
        sorted by energy (empty slots left out)."""
        c, s = np.nonzero(np.isfinite(self.energy))
        order = np.argsort(self.energy[c, s], kind="stable")
        c, s = c[order], s[order]
        return self.states[c, s], self.energy[c, s], self.gq[c, s], c


def merge_best(states, energy, max_radius: float, unique_distance: float) -> np.ndarray:
    """Indices of the entries (sorted by energy) kept by the uniqueness rule across chains."""
    T = state_to_transform(states)
    kept: list[int] = []
    for i in range(len(states)):
        if kept:
            d = state_distance(T[i, :3, 3], T[i, :3, :3], T[kept, :3, 3], T[kept, :3, :3], max_radius)
            if (d < unique_distance).any():
                continue
        kept.append(i)
    return np.array(kept, dtype=np.int64)


@dataclass
class PlanResult:
    """Outcome of :func:`plan` (entries sorted by energy, best first).

    states ``(n, 8)``; energy ``(n,)``; gq ``(n,)`` potential quality (−1: none); chain ``(n,)``;
    world_T_hand ``(n, 4, 4)``; dofs ``(n, 4)``; stats: counters (steps_counted: counter advances
    = legal evaluations GraspIt! would make; evaluations: energies computed, discarded
    speculative ones included; tries, illegal, iterations, jumps, best-list offers, seconds,
    steps_per_second = steps_counted / seconds, per-chain final step counter).
    """

    states: np.ndarray
    energy: np.ndarray
    gq: np.ndarray
    chain: np.ndarray
    world_T_hand: np.ndarray
    dofs: np.ndarray
    stats: dict = field(default_factory=dict)


def _target_radius(target_field, scene: SceneGeometry) -> float:
    mesh = getattr(target_field, "mesh", None)
    if mesh is not None:
        return float(np.linalg.norm(np.asarray(mesh.vertices), axis=1).max())
    return float(np.linalg.norm(scene.sphere_centre[0]) + scene.sphere_radius[0])


def _run_round(ev: Evaluator, x: np.ndarray, cfg: PlannerConfig, best: BestList,
               rng: np.random.Generator, stats: dict) -> None:
    P = cfg.params
    C = len(x)
    e = np.full(C, _START_ENERGY)
    k = np.full(C, int(P.k0), dtype=np.int64)
    tries = np.zeros(C, dtype=np.int64)
    max_tries = int(cfg.max_tries_factor * max(evaluations(cfg.steps, P), 1)) + cfg.block
    M = cfg.block
    cols = np.arange(M)
    while True:
        act = np.flatnonzero((k < cfg.steps) & (tries < max_tries))
        if len(act) == 0:
            break
        stats["iterations"] += 1
        Ty = P.neighbour_temperature(k[act])
        cand = neighbours(np.broadcast_to(x[act, None, :], (len(act), M, 8)), Ty[:, None], rng, AXIS_ANGLE)
        legal, E, gq = ev.evaluate(cand.reshape(-1, 8))
        legal, E, gq = legal.reshape(-1, M), E.reshape(-1, M), gq.reshape(-1, M)
        kj = k[act, None] + np.cumsum(legal, axis=1) - legal  # counter before each candidate
        legal &= kj < cfg.steps
        Th = P.accept_temperature(kj)
        u = rng.random(legal.shape)
        with np.errstate(invalid="ignore"):
            jump = legal & (accept_probability(e[act, None], np.where(legal, E, np.inf), Th, P.err_adj) > u)
        has = jump.any(axis=1)
        first = np.where(has, np.argmax(jump, axis=1), M - 1)
        used = cols[None, :] <= first[:, None]
        tries[act] += used.sum(axis=1)
        k[act] += (legal & used).sum(axis=1)
        stats["tries"] += int(used.sum())
        stats["illegal"] += int((~legal & used).sum())
        if has.any():
            r = np.flatnonzero(has)
            ch = act[r]
            j = first[r]
            x[ch] = cand[r, j]
            e[ch] = E[r, j]
            stats["jumps"] += len(r)
            best.offer(ch, cand[r, j], E[r, j], gq[r, j])
    stats["steps_counted"] += int((k - int(P.k0)).sum())
    stats["final_step"] = k.tolist()
    stats["stuck_chains"] = int(((k < cfg.steps) & (tries >= max_tries)).sum())


def _use_kernel(cfg: PlannerConfig, scene: SceneGeometry) -> bool:
    from ddgc_bench.jit import AVAILABLE

    if cfg.backend == "numpy":
        return False
    ok = AVAILABLE and not scene.generic
    if cfg.backend == "numba" and not ok:
        raise InputError("PlannerConfig.backend='numba' needs numba installed and a scene of SDF grids and "
                         "planes only; use backend='auto' or 'numpy'")
    return ok


def _chain_rng_states(rng: np.random.Generator, chains: int) -> np.ndarray:
    """``(chains, 4) uint64`` xoshiro states: chain c's depends only on one draw of ``rng`` and c."""
    entropy = int(rng.integers(0, 2**63))
    return np.stack([np.random.SeedSequence(entropy, spawn_key=(c,)).generate_state(4, np.uint64)
                     for c in range(chains)])


def _run_kernel(ev: Evaluator, x: np.ndarray, cfg: PlannerConfig, best: BestList,
                rng: np.random.Generator, stats: dict) -> None:
    """All rounds of every chain with the compiled kernel, chains spread over threads."""
    from . import kernel_chain as KC
    from . import kernel_eval as KE
    from ddgc_bench.hand.virtual_contacts import MU

    P = cfg.params
    fk, col, geo, vc = KE.pack(ev.scene, ev.collider, ev.vc_link, ev.vc_loc, ev.vc_normal, MU)
    sched = np.array([P.t0, P.yc, P.ydims, P.hc, P.hdims, P.nbr_adj, P.err_adj], dtype=np.float64)
    sp = AXIS_ANGLE
    space = (sp.lower.copy(), sp.upper.copy(), sp.jump.copy(), sp.circular.copy())
    code = KE.ENERGY_CODES[cfg.energy]
    max_tries = int(cfg.max_tries_factor * max(evaluations(cfg.steps, P), 1)) + 1
    seeds = _chain_rng_states(rng, len(x))
    C = len(x)
    chain_stats = np.zeros((C, len(KC.STAT_NAMES)), dtype=np.int64)
    final_k = np.zeros(C, dtype=np.int64)
    stuck = np.zeros(C, dtype=bool)

    def one(c: int) -> None:
        ws = KE.workspace()
        lists = (best.states[c], best.energy[c], best.gq[c], best.pos[c], best.rot[c])
        xc = x[c].copy()
        for r in range(cfg.restarts + 1):
            if r > 0 and np.isfinite(best.energy[c]).any():  # restart from the chain's best state
                xc = best.states[c, int(np.argmin(best.energy[c]))].copy()
            s0 = chain_stats[c, 0]
            _, k = KC.run_chain(xc, _START_ENERGY, int(P.k0), int(cfg.steps), max_tries, sched, space, code,
                                fk, col, geo, vc, ws, seeds[c], lists, float(best.max_radius),
                                float(best.unique_distance), chain_stats[c])
            final_k[c] = k
            stuck[c] |= k < cfg.steps and chain_stats[c, 0] - s0 >= max_tries
        x[c] = xc

    threads = min(cfg.threads or thread_budget(), C)
    stats["threads"] = threads
    if threads <= 1:
        for c in range(C):
            one(c)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(one, range(C)))
    tot = dict(zip(KC.STAT_NAMES, chain_stats.sum(axis=0).tolist()))
    best.offers += tot["offers"]
    ev.n_evaluated += tot["tries"] - tot["illegal"]
    for key in ("tries", "illegal", "jumps", "steps_counted"):
        stats[key] += tot[key]
    stats["iterations"] += tot["tries"]
    stats.update(hull_calls=tot["hull_calls"], hull_failures=tot["hull_failures"],
                 iterations_failed=tot["iterations_failed"], final_step=final_k.tolist(),
                 stuck_chains=int(stuck.sum()))


def plan(target_field, obstacle_field, world_T_object, n_chains: int | None = None,
         steps: int | None = None, energy: str | None = None, rng: np.random.Generator | None = None,
         config: PlannerConfig | None = None, max_radius: float | None = None,
         world_T_reference=None) -> PlanResult:
    """Run GraspIt!'s simulated-annealing planner on one target.

    target_field: the target's SDF grid field in its own frame (``GridDistanceField`` /
    ``RefinedGridField``); obstacle_field: world-frame field of everything else (other objects as
    ``TransformedField``\\ s, the table as ``PlaneField``, combined by ``UnionField``) or ``None``;
    world_T_object ``(4, 4)``: the target's pose; ``n_chains``, ``steps``, ``energy`` override
    ``config``; rng: the random stream (default seed 0); max_radius: the target's max radius (m;
    default from the field's mesh); world_T_reference ``(4, 4)``: the frame the state is relative
    to (default ``world_T_object``, as GraspIt!). Returns :class:`PlanResult` with the merged best lists.
    """
    cfg = config or PlannerConfig()
    over = {k: v for k, v in (("chains", n_chains), ("steps", steps), ("energy", energy)) if v is not None}
    cfg = replace(cfg, **over)
    cfg.check()
    rng = rng if rng is not None else np.random.default_rng(0)
    t0 = time.perf_counter()
    scene = SceneGeometry(target_field, obstacle_field, world_T_object, world_T_reference)
    radius = float(max_radius) if max_radius is not None else _target_radius(target_field, scene)
    ev = Evaluator(scene, cfg.energy, hand_collider(cfg.spacing))
    best = BestList(cfg.chains, cfg.best_size, radius, cfg.unique_distance)
    x = np.tile(AXIS_ANGLE.reset_state, (cfg.chains, 1))
    n_rand = int(round(cfg.random_start_fraction * cfg.chains))
    if n_rand:
        sp = AXIS_ANGLE
        x[cfg.chains - n_rand:] = sp.lower + rng.random((n_rand, 8)) * (sp.upper - sp.lower)
    stats = {"iterations": 0, "tries": 0, "illegal": 0, "jumps": 0, "steps_counted": 0}
    kernel = _use_kernel(cfg, scene)
    if kernel:
        _run_kernel(ev, x, cfg, best, rng, stats)
    for r in range(0 if kernel else cfg.restarts + 1):
        if r > 0:  # restart every chain from the best state of its own list
            have = np.isfinite(best.energy).any(axis=1)
            b = np.argmin(best.energy, axis=1)
            x = np.where(have[:, None], best.states[np.arange(cfg.chains), b], x)
        _run_round(ev, x, cfg, best, rng, stats)
    states, en, gq, chain = best.sorted()
    seconds = time.perf_counter() - t0
    stats.update(evaluations=ev.n_evaluated, offers=best.offers, seconds=seconds,
                 steps_per_second=stats["steps_counted"] / max(seconds, 1e-9), chains=cfg.chains,
                 steps=cfg.steps, energy=cfg.energy, block=cfg.block, restarts=cfg.restarts,
                 max_radius=radius, backend="numba" if kernel else "numpy")
    log.debug("graspit plan: %s", stats)
    W = state_to_world(states, scene.world_T_object) if len(states) else np.zeros((0, 4, 4))
    return PlanResult(states, en, gq, chain, W, state_to_dofs(states), stats)
