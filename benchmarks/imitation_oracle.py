"""The imitation oracle: what a method that returned the dataset's own usable grasps would score.

For each target of a dataset with grasps (the first ``--scenes-per-level`` scenes of each level),
draw up to ``--grasps`` of its stored grasps labelled usable (collision-free in the scene and force
closure), submit them to the harness as a learned method's output would be (the open hand at the
grasp's spread, closed by the harness from open) and report the mean top-10 ε over targets. It is
the ceiling of a generator that imitates its training labels perfectly, and a check that the
labels are the harness's own: every submitted grasp should score above 0 again.

    python benchmarks/imitation_oracle.py datasets/egad-val --scenes-per-level 20

Targets with no usable label score 0 (as a method that returns nothing usable would).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main(argv=None) -> int:
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.methods.conformance import scene_input_from
    from ddgc_bench.methods.contract import MethodOutput
    from ddgc_bench.objects import get_object_set
    from ddgc_bench.report.tables import bootstrap_mean
    from ddgc_bench.runner.evaluate import score_grasps
    from ddgc_bench.runner.run import plan_targets
    from ddgc_bench.metrics import object_geometry

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", help="dataset folder made by `ddgc-bench gen` (with grasps)")
    ap.add_argument("--scenes-per-level", type=int, default=20)
    ap.add_argument("--grasps", type=int, default=100, help="usable grasps drawn per target")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    top, n_usable, rescored, submitted = [], [], 0, 0
    t0 = time.perf_counter()
    with open_dataset(args.data) as ds:
        objset = get_object_set(ds.config.object_set)
        geo: dict[str, object] = {}
        for scene_index, target in plan_targets(ds, scenes_per_level=args.scenes_per_level):
            sc = ds.scene(scene_index)
            for oid in sc.object_ids:
                if oid not in geo:
                    rec = objset.get(oid)
                    geo[oid] = object_geometry(rec.mesh(), rec.content_key)
            geometry = [geo[oid] for oid in sc.object_ids]
            g = sc.grasps.get(target)
            usable = np.flatnonzero(g.collision_free & (g.epsilon > 0)) if g is not None else np.zeros(0, int)
            n_usable.append(len(usable))
            if len(usable) == 0:
                top.append(0.0)
                continue
            pick = rng.choice(usable, size=min(args.grasps, len(usable)), replace=False)
            dofs = np.zeros((len(pick), 4))
            dofs[:, 0] = g.spread[pick]
            out = MethodOutput(world_T_hand=g.poses[pick], dofs=dofs)
            s = score_grasps(scene_input_from(sc, [x.mesh for x in geometry], target), out, geometry,
                             top_k=10, method="imitation-oracle")
            top.append(s.top_k_epsilon)
            rescored += int((s.score > 0).sum())
            submitted += len(pick)
    top_a = np.asarray(top)
    ci = bootstrap_mean(top_a, np.random.default_rng(args.seed), 2000)["ci"]
    print(f"{args.data}: {len(top_a)} targets, {time.perf_counter() - t0:.0f} s")
    print(f"usable labelled grasps per target: median {np.median(n_usable):.0f}, "
          f"targets with none {int((np.asarray(n_usable) == 0).sum())}")
    print(f"imitation oracle top-10 ε: {top_a.mean():.4f}  (95% interval [{ci[0]:.4f}, {ci[1]:.4f}])")
    print(f"submitted usable grasps the harness scores usable again: {rescored} / {submitted}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
