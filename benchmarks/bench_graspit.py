"""GraspIt! SA baseline: planner speed and the quality of its grasps after autograsp + epsilon.

Part A: one target in a 4-object egad-val scene (``generate_scene(get_object_set("egad-val"), 4,
seed)``): seconds for ``GraspItMethod.plan_grasps(..., n_grasps=10)`` at ``--steps`` (default 75000),
planner evaluations per second (all chains), then autograsp + epsilon (``evaluate_grasps``, the
harness's μ = 1 8-edge 6-D L1 epsilon) and the top-10 average epsilon with −1 counted as 0.
Part B: the embedded random_urdfs objects 000–004, 010, 020, 050, 100, 200 alone on the table
in their most likely stable pose; the same figures per object.

    python benchmarks/bench_graspit.py [--steps 75000] [--chains 4] [--strong] [--part A|B|AB]
        [--objects 0,1,2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from baselines.graspit.method import GraspItMethod, scene_fields
from ddgc_bench.grasps.canonical import evaluate_grasps, object_field
from ddgc_bench.metrics.contacts import PlaneField, TransformedField
from ddgc_bench.objects import get_object_set, record_for_id

RANDOM_IDS = (0, 1, 2, 3, 4, 10, 20, 50, 100, 200)


def _inv(T):
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def score(records, W, target, world_T_hand, dofs):
    """Autograsp + epsilon in the target's frame; returns epsilon (n,)."""
    Wt = W[target]
    inv = _inv(Wt)
    rec = records[target]
    field = object_field(rec.mesh(), content_key=rec.content_key)
    obst = [TransformedField(object_field(r.mesh(), content_key=r.content_key), inv @ W[i])
            for i, r in enumerate(records) if i != target]
    obst.append(TransformedField(PlaneField(0.0), inv))
    if len(world_T_hand) == 0:
        return np.zeros(0)
    _, eps, _, _ = evaluate_grasps(inv @ world_T_hand, dofs[:, 0], field, np.zeros(3), rec.max_radius, obst)
    return eps


def run_one(method, records, W, target, rng, label):
    # build the cached SDF grids first (a one-off per object, like the dataset's cache)
    scene_fields(records, W, target)
    t = time.perf_counter()
    out = method.plan_grasps({"objects": records, "world_T_object": W, "table_height": 0.0}, target, 10, rng)
    secs = time.perf_counter() - t
    eps = score(records, W, target, out["world_T_hand"], out["dofs"])
    top = np.sort(np.where(eps < 0, 0.0, eps))[::-1][:10]
    st = out["info"]["stats"]
    row = {"case": label, "seconds_10_grasps": round(secs, 2), "n_returned": len(eps),
           "evaluations": st["evaluations"], "evals_per_second": round(st["steps_per_second"]),
           "iterations": st["iterations"], "jumps": st["jumps"], "tries": st["tries"],
           "illegal": st["illegal"], "stuck_chains": st["stuck_chains"],
           "best_energy": float(out["info"]["energy"][0]) if len(eps) else None,
           "n_potential_fc": int((out["info"]["potential_quality"] > 0).sum()),
           "top10_eps_mean": float(np.sum(top) / 10.0), "n_force_closure": int((eps > 0).sum())}
    print(json.dumps(row), flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=75000)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--strong", action="store_true")
    ap.add_argument("--part", default="AB")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--objects", default=",".join(str(i) for i in RANDOM_IDS))
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    method = GraspItMethod(steps=a.steps, chains=a.chains, strong=a.strong, seed=a.seed)
    rows = []
    if "A" in a.part:
        from ddgc_bench.scenes import generate_scene

        objs = get_object_set("egad-val")
        scene = generate_scene(objs, 4, a.seed)
        records = [objs.get(i) for i in scene.object_ids]
        rows.append(run_one(method, records, scene.world_T_object, 0, np.random.default_rng(a.seed),
                            f"egad-val level 4 seed {a.seed} target 0"))
    if "B" in a.part:
        for i in (int(x) for x in a.objects.split(",") if x):
            rec = record_for_id(f"pyb-random:{i:03d}")
            poses, probs = rec.stable_poses()
            W = poses[int(np.argmax(probs))][None]
            rows.append(run_one(method, [rec], W, 0, np.random.default_rng(a.seed), f"pyb-random:{i:03d}"))
        b = [r for r in rows if r["case"].startswith("pyb-random")]
        if b:
            print(json.dumps({"random_urdfs_mean_top10_eps": float(np.mean([r["top10_eps_mean"] for r in b])),
                              "mean_seconds": float(np.mean([r["seconds_10_grasps"] for r in b]))}))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"args": vars(a), "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
