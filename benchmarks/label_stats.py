"""What a dataset's stored grasp labels give a learner, and what the in-scene labelling pruned.

    python benchmarks/label_stats.py DATASET [DATASET ...]

Per dataset: targets (scene objects with grasps), **usable** targets (at least one grasp that is
collision-free and force closure, ε > 0, as the stored labels say) and usable grasps per target
(mean, median), the fraction of usable grasps at each standoff; for in-scene labels (those with
``extra["scene_evaluated"]``) also the fraction of grasps skipped because they start inside
their object, skipped because the palm or a knuckle touches the table or another object,
evaluated, and how many grasps approach from below the table's horizon (world approach z > 0)
and how many of those the palm/knuckle check removes. The datasets' gen seconds come from their manifests (shard finish times).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def stats(path: Path) -> dict:
    from ddgc_bench.data.reader import open_dataset

    per_target, standoff_usable, n_total = [], {}, 0
    start = palm = evaluated = below = below_palm = 0
    in_scene = False
    with open_dataset(path) as ds:
        for i in ds.indices:
            sc = ds.scene(i, images=False)
            for g in sc.grasps.values():
                usable = g.collision_free & (np.nan_to_num(g.epsilon, nan=-1.0) > 0)
                per_target.append(int(usable.sum()))
                for s in np.unique(g.standoff):
                    standoff_usable[float(s)] = standoff_usable.get(float(s), 0) + int(usable[g.standoff == s].sum())
                n_total += len(g)
                if "scene_evaluated" in g.extra:
                    in_scene = True
                    st = g.extra["object_start_collision"].astype(bool)
                    pa = g.extra["static_collision"].astype(bool)
                    start += int(st.sum())
                    palm += int((pa & ~st).sum())
                    evaluated += int(g.extra["scene_evaluated"].sum())
                    up = g.approach[:, 2] > 0
                    below += int(up.sum())
                    below_palm += int((up & pa).sum())
    t = np.asarray(per_target)
    out = {"dataset": str(path), "targets": len(t), "usable_targets": int((t > 0).sum()),
           "usable_per_target_mean": float(t.mean()) if len(t) else 0.0,
           "usable_per_usable_target_median": float(np.median(t[t > 0])) if (t > 0).any() else 0.0,
           "usable_grasps": int(t.sum()), "grasps": n_total,
           "usable_by_standoff": {f"{s:.3f}": v for s, v in sorted(standoff_usable.items())}}
    if in_scene and n_total:
        out.update(pruned_start=start / n_total, pruned_static=palm / n_total,
                   evaluated=evaluated / n_total, approach_from_below=below / n_total,
                   from_below_removed_by_static=below_palm / below if below else 0.0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("datasets", nargs="+", type=Path)
    args = ap.parse_args()
    for p in args.datasets:
        for k, v in stats(p).items():
            print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")
        print()


if __name__ == "__main__":
    main()
