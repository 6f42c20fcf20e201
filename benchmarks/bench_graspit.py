"""GraspIt! SA baseline: planner speed and the quality of its grasps, scored by the harness.

Part A: one target in a 4-object egad-val scene (``generate_scene(get_object_set("egad-val"), 4,
seed)`` per run seed): seconds for ``GraspItMethod.sample(scene, 10, rng)`` at ``--steps`` (default 75000;
SDF grids are built before the clock starts, as the dataset cache holds them), planner steps
per second (counter advances = legal evaluations, all chains), then the harness path
(``ddgc_bench.runner.evaluate.score_grasps``: autograsp from the returned spread, fcl
collision filter, μ = 1 8-edge 6-D L1 epsilon; top-10 epsilon = mean score of the 10 best
with −1 and colliding grasps counted as 0, missing grasps as 0).
Part B: the embedded random_urdfs objects 000–004, 010, 020, 050, 100, 200, each alone on the
table in its most likely stable pose; the same figures per object and run seed (``--seeds``),
their means and the median time.

Diagnostics per case: ``top10_eps_planned_closed`` scores the planned postures as final grasps
(``closing="none"``: contacts at the planned DOFs, no autograsp); ``sweep_free`` is the fraction of
returned grasps whose fingers sweep collision-free from flexion 0 to the planned flexion (for
those, the harness's autograsp from 0 passes through the planned posture, so starting it from
the plan, as GraspIt! does, would give the same grasp).

    python benchmarks/bench_graspit.py [--steps 75000] [--chains 2] [--strong [--child-steps 30] [--child-start 70]] [--part A|B|AB]
        [--seeds 0,1,2] [--objects 0,1,2] [--backend auto|numba|numpy] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ddgc_baselines.graspit.eigengrasps import ORIGIN, dofs_to_amplitudes
from ddgc_baselines.graspit.method import GraspItMethod, scene_fields, upright_reference
from ddgc_bench.methods.contract import MethodOutput, SceneInput
from ddgc_bench.objects import get_object_set, record_for_id
from ddgc_bench.metrics.scene import object_geometry
from ddgc_bench.runner.evaluate import score_grasps

RANDOM_IDS = (0, 1, 2, 3, 4, 10, 20, 50, 100, 200)


def _scene_input(meshes, W, target, table_height=0.0, ids=None) -> SceneInput:
    z = np.zeros((2, 2))
    return SceneInput(rgb=np.zeros((2, 2, 3), np.uint8), depth=z.astype(np.float32),
                      masks=z.astype(np.int16), intrinsics=np.eye(3), world_T_camera=np.eye(4),
                      object_ids=tuple(ids or [str(i) for i in range(len(meshes))]),
                      world_T_object=np.asarray(W, np.float64), meshes=tuple(meshes),
                      table_height=float(table_height), target=int(target))


def sweep_free(method, records, W, target, out: MethodOutput) -> float:
    """Fraction of grasps whose hand is collision-free at every flexion from 0 to the planned one."""
    from ddgc_baselines.graspit.energy import Evaluator, SceneGeometry, hand_collider

    if len(out.dofs) == 0:
        return 0.0
    t, o, _ = scene_fields(records, W, target, 0.0, method.config.sdf_resolution)
    ref = upright_reference(W[target])
    ev = Evaluator(SceneGeometry(t, o, W[target], ref), "contact", hand_collider())
    obj_T_hand = np.linalg.inv(ref)[None] @ out.world_T_hand
    from ddgc_baselines.graspit.state import transform_to_state

    free = []
    for T, d in zip(obj_T_hand, out.dofs):
        fracs = np.linspace(0.0, 1.0, 25)
        flex = np.outer(fracs, d[1:])
        dofs = np.column_stack([np.full(len(fracs), d[0]), flex])
        amp = dofs_to_amplitudes(dofs)
        amp[:, 1] = np.where(flex.max(axis=1) <= 0, -4.0, amp[:, 1])
        amp[:, 0] = d[0] - ORIGIN[0]
        x = transform_to_state(np.repeat(T[None], len(fracs), 0), amp)
        legal, _, _ = ev.evaluate(x)
        free.append(bool(legal.all()))
    return float(np.mean(free))


def run_one(method, records, W, target, rng, label, scene=None):
    meshes = [r.mesh() for r in records]
    # build the cached SDF grids first (a one-off per object, like the dataset's cache)
    scene_fields(records, W, target, 0.0, method.config.sdf_resolution)
    si = scene if scene is not None else _scene_input(meshes, W, target)
    t = time.perf_counter()
    out = method.sample(si, 10, rng)
    secs = time.perf_counter() - t
    geo = [object_geometry(m, getattr(r, "content_key", None)) for m, r in zip(meshes, records)]
    sc = score_grasps(si, out, geo, top_k=10)
    planned = score_grasps(si, MethodOutput(out.world_T_hand, out.dofs, closing="none"), geo, top_k=10)
    info = out.info
    row = {"case": label, "seconds_10_grasps": round(secs, 2), "n_returned": len(out.dofs),
           "steps_per_second": round(info.get("steps_per_second", 0.0)),
           "plan_seconds": round(info.get("plan_seconds", 0.0), 2),
           "children_seconds": round(info.get("children_seconds", 0.0), 2),
           "best_energy": info["energy"][0] if info["energy"] else None,
           "n_potential_fc": int(sum(g > 0 for g in info["potential_quality"])),
           "children": int(info.get("children", 0)),
           "top10_eps": round(sc.top_k_epsilon, 5),
           "n_force_closure": int((sc.epsilon > 0).sum()),
           "n_collision_free": int(sc.collision_free.sum()),
           "top10_eps_planned_closed": round(planned.top_k_epsilon, 5),
           "sweep_free": sweep_free(method, records, W, target, out)}
    print(json.dumps(row), flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=75000)
    ap.add_argument("--chains", type=int, default=2)
    ap.add_argument("--strong", action="store_true")
    ap.add_argument("--child-steps", type=int, default=None, help="strong: evaluations per child (method default)")
    ap.add_argument("--child-start", type=int, default=None, help="strong: children's first counter value (method default)")
    ap.add_argument("--part", default="AB")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", default=None, help="part B: comma-separated run seeds (default: --seed)")
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--objects", default=",".join(str(i) for i in RANDOM_IDS))
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    extra = {k: v for k, v in (("child_steps", a.child_steps), ("child_start", a.child_start)) if v is not None}
    method = GraspItMethod(steps=a.steps, chains=a.chains, strong=a.strong, seed=a.seed, backend=a.backend, **extra)
    # compile (or load) the kernels outside the timings
    from ddgc_bench.objects import record_for_id as _r

    warm = _r("pyb-random:000")
    # (with --strong also the children's closing: hand lattice, field kernels), as a run's
    # worker does once for all its targets
    method_w = GraspItMethod(steps=30010, chains=1, backend=a.backend, strong=a.strong,
                             **({"child_steps": 2} if a.strong else {}))
    method_w.plan_grasps({"objects": [warm], "world_T_object": warm.stable_poses()[0][:1]}, 0, 1)
    rows = []
    seeds = [int(x) for x in a.seeds.split(",")] if a.seeds else [a.seed]
    if "A" in a.part:
        from ddgc_bench.methods.conformance import scene_input_from
        from ddgc_bench.scenes import generate_scene

        objs = get_object_set("egad-val")
        for seed in seeds:
            scene = generate_scene(objs, 4, seed)
            records = [objs.get(i) for i in scene.object_ids]
            si = scene_input_from(scene, [r.mesh() for r in records], 0)
            rows.append(run_one(method, records, scene.world_T_object, 0, np.random.default_rng(seed),
                                f"egad-val level 4 seed {seed} target 0", scene=si))
        part_a = [r for r in rows if r["case"].startswith("egad-val")]
        print(json.dumps({"median_seconds_10_grasps": float(np.median([r["seconds_10_grasps"] for r in part_a])),
                          "top10_eps": float(np.mean([r["top10_eps"] for r in part_a])),
                          "summary": f"4-object egad-val scenes, {len(part_a)} seed(s)"}))
    if "B" in a.part:
        for seed in seeds:
            for i in (int(x) for x in a.objects.split(",") if x):
                rec = record_for_id(f"pyb-random:{i:03d}")
                poses, probs = rec.stable_poses()
                W = poses[int(np.argmax(probs))][None]
                rows.append(run_one(method, [rec], W, 0, np.random.default_rng(seed), f"pyb-random:{i:03d} seed {seed}"))
        b = [r for r in rows if r["case"].startswith("pyb-random")]
        if b:
            keys = ("top10_eps", "top10_eps_planned_closed", "seconds_10_grasps", "n_force_closure", "sweep_free")
            print(json.dumps({k: float(np.mean([r[k] for r in b])) for k in keys}
                             | {"median_seconds_10_grasps": float(np.median([r["seconds_10_grasps"] for r in b])),
                                "top10_eps_per_seed": [float(np.mean([r["top10_eps"] for r in b
                                                                      if r["case"].endswith(f"seed {s}")]))
                                                       for s in seeds],
                                "summary": f"random_urdfs means over {len(seeds)} seed(s)"}))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"args": vars(a), "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
