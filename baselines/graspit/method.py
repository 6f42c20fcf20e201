"""The ``graspit`` method: GraspIt!'s simulated-annealing planner on one target of a scene.

Thin on purpose (the harness owns timing, autograsp, filtering and scoring): it builds the SDF
grids of the scene's objects (cached by content), plans with :func:`~.planner.plan` and returns
the best-list states in order of energy, hand as the eigengrasp amplitudes put it. The search
frame is :func:`upright_reference` of the target (GraspIt! uses the object's own pose). The
strong configuration adds GraspIt!'s GuidedPlanner stage (:mod:`.guided`), whose energy is the
harness's own closing and ε (the harness still closes and scores the returned grasps itself).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from typing import ClassVar

import numpy as np

from ddgc_bench.config import Closing
from ddgc_bench.errors import InputError
from ddgc_bench.methods.contract import MethodOutput, SceneInput
from ddgc_bench.geometry.fields import GridDistanceField, PlaneField, TransformedField, UnionField

from .planner import PlannerConfig, merge_best, plan
from .schedule import ANNEAL_STRICT
from .state import state_to_dofs, state_to_transform

__all__ = ["GraspItConfig", "GraspItMethod", "scene_fields", "upright_reference"]


def upright_reference(world_T_object) -> np.ndarray:
    """The search frame for an object resting in a scene: at its centre of mass, z = world up,
    x = the object's x (or y) axis projected on the table -> ``(4, 4)``.

    GraspIt! searches relative to the object's pose and starts 0.35 m along its +z; objects loaded
    upright in GraspIt! have +z up, but a settled scene object's frame can point anywhere (the
    start state would then lie under the table and every neighbour be illegal)."""
    T = np.asarray(world_T_object, dtype=np.float64)
    z = np.array([0.0, 0.0, 1.0])
    x = T[:3, 0] - (T[:3, 0] @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = T[:3, 1] - (T[:3, 1] @ z) * z
    x /= np.linalg.norm(x)
    out = np.eye(4)
    out[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    out[:3, 3] = T[:3, 3]
    return out


@dataclass(frozen=True)
class GraspItConfig:
    """steps: GraspIt!'s max_steps (counter from K0 = 30000); chains: independent GraspIt! runs
    whose best lists are merged (default 2: one per core of a 2-core machine costs the wall time
    of one; raised to ``ceil(n_grasps / 20)`` when more grasps are asked for); energy: ``contact``,
    ``potential_quality`` or ``guided_potential_quality``; strong: the stronger configuration,
    GraspIt!'s GuidedPlanner (:mod:`.guided`): the best planned states seed children that search
    on the strict auto-grasp energy (the harness's own ε after closing), one child per requested
    grasp up to 20, each making ``child_steps`` evaluations with its ANNEAL_STRICT counter
    starting at ``child_start`` (GraspIt!: 200 from 0; from 70 the children skip the hot phase in
    which they wander far from their seeds, and fewer evaluations then do better in less time:
    BENCHMARK.md, GraspIt! baseline); restarts, random_starts: a wider parent search
    (every chain restarts its schedule from its best state this many times; this fraction of
    the chains starts from uniformly drawn states), off by default; seed: used when ``sample``
    gets no rng; sdf_resolution: grid nodes per axis of the objects' fields; block: neighbours
    per chain and iteration of the numpy backend; backend: ``auto`` / ``numba`` / ``numpy``
    (:class:`~.planner.PlannerConfig`); approach: when > 0 (m), each returned hand is opened
    (flexions 0, spread kept) and moved along its approach direction (palm +z) by up to this
    distance, in 1 mm steps, to the last collision-free pose before contact (GraspIt!'s
    ``approachToContact``; not in SimAnnPlanner; not applied to the strong configuration's
    children, whose energy approaches by itself); threads: threads for the chains (0: one per
    core when called directly, 1 inside the harness's work units, as every method gets;
    results do not depend on it)."""

    steps: int = 75000
    chains: int = 2
    energy: str = "guided_potential_quality"
    strong: bool = False
    child_steps: int = 30
    child_start: int = 70
    restarts: int = 0
    random_starts: float = 0.0
    seed: int = 0
    sdf_resolution: int = 64
    block: int = 8
    backend: str = "auto"
    approach: float = 0.0
    threads: int = 0


def _get(scene_input, name, default=None):
    if isinstance(scene_input, dict):
        return scene_input.get(name, default)
    return getattr(scene_input, name, default)


def scene_fields(objects, world_T_object, target_index: int, table_height: float | None = 0.0,
                 resolution: int = 64):
    """Fields for :func:`plan`: ``(target_field, obstacle_field, max_radius)``.

    objects: K ObjectRecords (or watertight meshes, centre of mass at the origin);
    world_T_object ``(K, 4, 4)``; table_height: the table plane z (``None``: no table)."""
    from ddgc_bench.objects import cache as obj_cache

    W = np.asarray(world_T_object, dtype=np.float64)
    if W.ndim != 3 or W.shape[1:] != (4, 4) or len(W) != len(objects):
        raise InputError(f"world_T_object: expected shape ({len(objects)}, 4, 4), got {W.shape}")
    if not 0 <= int(target_index) < len(objects):
        raise InputError(f"target_index: {target_index} is not an object of the scene (0..{len(objects) - 1})")
    fields, radius = [], 0.0
    for i, obj in enumerate(objects):
        mesh = obj.mesh() if hasattr(obj, "mesh") and callable(obj.mesh) else obj
        key = getattr(obj, "content_key", None)
        grid = obj_cache.sdf_grid(mesh, resolution=resolution, content_key=key)
        fields.append(GridDistanceField.from_sdf_grid(grid))
        if i == int(target_index):
            radius = float(np.linalg.norm(np.asarray(mesh.vertices), axis=1).max())
    others = [TransformedField(f, W[i]) for i, f in enumerate(fields) if i != int(target_index)]
    if table_height is not None:
        others.append(PlaneField(float(table_height)))
    obstacle = UnionField(others) if others else None
    return fields[int(target_index)], obstacle, radius


def approach_to_contact(states, target, obstacle, world_T_object, world_T_reference, distance: float,
                        step: float = 1.0e-3):
    """Open each hand of ``states (n, 8)`` (flexions 0, spread kept) and slide it along its palm
    +z: a hand that is collision-free open moves forward by the largest multiple of ``step`` up
    to ``distance`` (m) with a collision-free path (``approachToContact``); one that collides
    once opened backs off by the smallest multiple of ``step`` up to ``distance`` that frees it
    (or stays). Returns ``world_T_hand (n, 4, 4)``, ``dofs (n, 4)``."""
    from .energy import Evaluator, SceneGeometry
    from .state import state_to_dofs, state_to_transform

    scene = SceneGeometry(target, obstacle, world_T_object, world_T_reference)
    ev = Evaluator(scene, "contact")
    x = np.array(states, dtype=np.float64)
    x[:, 7] = -4.0  # all flexions 0 (eigengrasp 1 at its reset value)
    T = state_to_transform(x)
    k = int(round(distance / step))
    offs = np.arange(-k, k + 1) * step
    n, m = len(x), len(offs)
    # states of the slid hands (translation only changes; may leave the search box, which is fine here)
    cand = np.repeat(x[:, None], m, axis=1)
    cand[..., :3] += offs[None, :, None] * T[:, None, :3, 2]
    legal = _legal(ev, cand.reshape(-1, 8)).reshape(n, m)
    fwd = np.cumprod(legal[:, k:], axis=1).astype(bool)
    back = legal[:, :k + 1][:, ::-1]  # offsets 0, -1, -2, ...
    pick = np.where(legal[:, k], k + fwd.sum(axis=1) - 1, k - np.where(back.any(axis=1), back.argmax(axis=1), 0))
    out = cand[np.arange(n), pick]
    W = world_T_reference[None] @ state_to_transform(out)
    return W, state_to_dofs(out)


def _legal(ev, states):
    from ddgc_bench.jit import AVAILABLE

    if AVAILABLE and not ev.scene.generic:
        from ddgc_bench.hand.virtual_contacts import MU

        from . import kernel_chain as KC
        from . import kernel_eval as KE

        packed = KE.pack(ev.scene, ev.collider, ev.vc_link, ev.vc_loc, ev.vc_normal, MU)
        return KC.evaluate_batch(np.ascontiguousarray(states), 0, *packed, KE.workspace())[0]
    return ev.evaluate(states)[0]


class GraspItMethod:
    """GraspIt!'s SA eigengrasp planner as a grasp method (``name = "graspit"``)."""

    name = "graspit"

    def __init__(self, config: GraspItConfig | None = None, **overrides):
        self.config = replace(config or GraspItConfig(), **overrides)
        if self.config.child_steps < 0 or self.config.child_start < 0:
            raise InputError("graspit: child_steps and child_start must be >= 0")

    def planner_config(self, n_grasps: int) -> PlannerConfig:
        c = self.config
        return PlannerConfig(steps=c.steps, chains=max(c.chains, math.ceil(n_grasps / 20)),
                             energy=c.energy, block=c.block, backend=c.backend, restarts=c.restarts,
                             random_start_fraction=c.random_starts, threads=c.threads)

    #: small enough for the conformance check's tiny scene
    conformance_options: ClassVar[dict] = {"steps": 31000, "chains": 2, "block": 4, "child_steps": 3}

    def config_dict(self) -> dict:
        return asdict(self.config)

    def sample(self, scene: SceneInput, n: int, rng: np.random.Generator) -> MethodOutput:
        """The method contract (:mod:`ddgc_bench.methods.contract`): plan on ``scene.target``
        with the scene's meshes as obstacles; fingers are left for the harness to close."""
        out = self.plan_grasps({"objects": list(scene.meshes), "world_T_object": scene.world_T_object,
                                "table_height": scene.table_height}, scene.target, n, rng)
        info = {"energy": [float(e) for e in out["info"]["energy"]],
                "potential_quality": [float(g) for g in out["info"]["potential_quality"]],
                "steps_per_second": float(out["info"]["stats"].get("steps_per_second", 0.0)),
                "strong": bool(self.config.strong),
                "children": int(out["info"]["stats"].get("children", 0)),
                "plan_seconds": float(out["info"]["stats"]["plan_seconds"]),
                "children_seconds": float(out["info"]["stats"].get("children_seconds", 0.0))}
        # the harness auto-grasps from the planned posture, as GraspIt! does
        return MethodOutput(out["world_T_hand"], out["dofs"], closing=Closing.FROM_DOFS, info=info)

    def plan_grasps(self, scene_input, target_index: int, n_grasps: int, rng: np.random.Generator | None = None) -> dict:
        """Grasps for object ``target_index`` of ``scene_input`` (a dict or object with
        ``objects`` (K ObjectRecords or meshes), ``world_T_object (K, 4, 4)`` and optionally
        ``table_height`` (default 0)). Returns ``world_T_hand (n, 4, 4)``, ``dofs (n, 4)`` with
        n ≤ ``n_grasps`` (fewer when the best lists hold fewer unique states) and ``info``."""
        if n_grasps < 1:
            raise InputError(f"n_grasps: must be >= 1, got {n_grasps}")
        objects = _get(scene_input, "objects")
        if objects is None:
            raise InputError("scene_input: the graspit method needs the object meshes ('objects') and poses")
        W = _get(scene_input, "world_T_object")
        target, obstacle, radius = scene_fields(objects, W, target_index, _get(scene_input, "table_height", 0.0),
                                                self.config.sdf_resolution)
        rng = rng if rng is not None else np.random.default_rng(self.config.seed)
        pc = self.planner_config(n_grasps)
        Wt = np.asarray(W, dtype=np.float64)[int(target_index)]
        t0 = time.perf_counter()
        res = plan(target, obstacle, Wt, config=pc, rng=rng, max_radius=radius,
                   world_T_reference=upright_reference(Wt))
        timing = {"plan_seconds": time.perf_counter() - t0}
        keep = merge_best(res.states, res.energy, radius, pc.unique_distance)
        states, energy, gq = res.states[keep], res.energy[keep], res.gq[keep]
        child = {}
        if self.config.strong:
            t0 = time.perf_counter()
            states, energy, gq, child = self._guided(states, energy, gq, objects, W, int(target_index),
                                                     _get(scene_input, "table_height", 0.0), radius, n_grasps,
                                                     target, obstacle, rng)
            timing["children_seconds"] = time.perf_counter() - t0
        states, energy, gq = states[:n_grasps], energy[:n_grasps], gq[:n_grasps]
        ref = upright_reference(Wt)
        world_T_hand, dofs = ref[None] @ state_to_transform(states), state_to_dofs(states)
        if self.config.approach > 0 and len(states) and not self.config.strong:
            world_T_hand, dofs = approach_to_contact(states, target, obstacle, Wt, ref, self.config.approach)
        return {"world_T_hand": world_T_hand, "dofs": dofs,
                "info": {"energy": energy, "potential_quality": gq, "states": states,
                         "stats": res.stats | child | timing, "strong": self.config.strong}}

    def _guided(self, states, energy, gq, objects, W, target_index, table_height, radius, n_grasps,
                target_field, obstacle_field, rng):
        """GraspIt!'s GuidedPlanner children on the best planned states (:mod:`.guided`): the
        children's best grasps first (by strict energy), then the other planned states."""
        from ddgc_bench.metrics.scene import object_geometry, target_frame

        from .energy import Evaluator, SceneGeometry
        from .guided import ChildConfig, StrictAutoGraspEnergy, child_seeds, refine_children

        start = int(self.config.child_start)
        cfg = ChildConfig(steps=start + int(self.config.child_steps), params=replace(ANNEAL_STRICT, k0=start))
        seeds = child_seeds(states, energy, radius, cfg, limit=n_grasps)
        if len(seeds) == 0 or self.config.child_steps < 1:
            return states, energy, gq, {"children": 0}
        Wt = np.asarray(W, dtype=np.float64)[target_index]
        ref = upright_reference(Wt)
        meshes = [o.mesh() if hasattr(o, "mesh") and callable(o.mesh) else o for o in objects]
        geometry = [object_geometry(m, getattr(o, "content_key", None)) for m, o in zip(meshes, objects)]
        obj_T_world, target, obstacles = target_frame(W, target_index, float(table_height), geometry)
        ev = Evaluator(SceneGeometry(target_field, obstacle_field, Wt, ref), "contact")
        strict = StrictAutoGraspEnergy(lambda x: _legal(ev, x), obj_T_world @ ref, target, obstacles, cfg)
        out = refine_children(states[seeds], strict, rng, cfg)
        order = np.argsort(out["energy"], kind="stable")
        rest = np.setdiff1d(np.arange(len(states)), seeds)
        new_states = np.concatenate([out["states"][order], states[rest]])
        new_energy = np.concatenate([out["energy"][order], energy[rest]])
        new_gq = np.concatenate([gq[seeds][order], gq[rest]])
        st = out["stats"]
        return new_states, new_energy, new_gq, {"children": len(seeds), "child_steps": self.config.child_steps,
                                                "child_start": start,
                                                "child_evaluations": st["evaluations"],
                                                "child_failed_iterations": st["failed"]}
