"""The whole ``gen``: wall time and scenes/s of a real dataset build, as a user runs it.

    python benchmarks/bench_gen.py [--set egad-val] [--scenes-per-level 100] [--workers 2]
                                   [--grasps] [--runs 3] [--image-size 256] [--levels 1,2,3,4]
                                   [--grasp-directions 64] [--grasp-rolls 8] [--grasp-standoffs 0.02,0.08]

Each run builds the dataset from scratch into a temporary folder (object meshes, stable poses
and, with --grasps, canonical grasps come from the warm cache after the first run; run once with
an empty DDGC_BENCH_CACHE for the cold figure). Prints every run and the median.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", default="egad-val")
    ap.add_argument("--scenes-per-level", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--grasps", action="store_true")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--image-size", type=int, default=256)
    ap.add_argument("--levels", default="1,2,3,4")
    ap.add_argument("--grasp-directions", type=int, default=64)
    ap.add_argument("--grasp-rolls", type=int, default=8)
    ap.add_argument("--grasp-standoffs", default="0.02,0.08")
    args = ap.parse_args()

    from ddgc_bench.cli.gen import _grasp_params, parse_levels, parse_standoffs

    from ddgc_bench.data import GenConfig, generate_dataset
    from ddgc_bench.data.build import WORKER_PRELOAD
    from ddgc_bench.jobs.executors import make_executor

    config = GenConfig(object_set=args.set, levels=parse_levels(args.levels),
                       scenes_per_level=args.scenes_per_level, image_size=args.image_size,
                       grasps=args.grasps,
                       grasp_params=_grasp_params(args.grasp_directions, args.grasp_rolls,
                                                  parse_standoffs(args.grasp_standoffs)))
    walls = []
    for run in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            s = generate_dataset(Path(tmp) / "ds", config, make_executor(args.workers, preload=WORKER_PRELOAD))
            wall = time.perf_counter() - t0
        walls.append(wall)
        print(f"run {run}: {s.n_scenes} scenes in {wall:.1f} s ({s.n_scenes / wall:.2f} scenes/s), "
              f"grasps phase {s.grasp_seconds:.1f} s", flush=True)
    med = statistics.median(walls)
    print(f"median over {args.runs} runs: {med:.1f} s, {config.n_scenes / med:.2f} scenes/s "
          f"({args.set}, levels {args.levels}, {args.scenes_per_level} per level, {args.workers} workers, "
          f"grasps {'on' if args.grasps else 'off'}, {args.image_size} px)")


if __name__ == "__main__":
    main()
