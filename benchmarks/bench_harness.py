"""The harness's scoring of one target's grasps (``score_grasps``: closing in the scene, collision
check, ε, interpenetration of the top k, paper-code value), seconds per target on one core.

    python benchmarks/bench_harness.py [--data datasets/kit-40] [--method ddgc] [--grasps 100]
        [--per-level 2] [--repeats 3] [--profile] [--save out.npz | --load out.npz]

The method's grasps of each target are made once (untimed; ``--save`` keeps them, ``--load``
scores stored ones, so two versions of the harness can be timed on the same grasps), then
``score_grasps`` runs ``--repeats`` times per target; prints each target's median and the median
over targets, and with ``--profile`` the functions that took the time. Without ``--data`` a kit
dataset of 2 scenes per clutter level is made in a temporary folder (``ddgc-bench gen``).
Single-threaded: BLAS threads pinned to 1 before numpy is imported.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _targets(dataset, per_level: int) -> list[tuple[int, int]]:
    """(scene, target) pairs: every target of the first ``per_level`` scenes of each level."""
    seen: dict[int, int] = {}
    out = []
    for i in range(len(dataset)):
        scene = dataset.scene(i, images=False, grasps=False)
        if seen.get(scene.level, 0) >= per_level:
            continue
        seen[scene.level] = seen.get(scene.level, 0) + 1
        out += [(i, t) for t in range(len(scene.object_ids))]
    return out


def main(argv=None) -> int:
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.jobs.executors import single_threaded
    from ddgc_bench.methods.conformance import scene_input_from
    from ddgc_bench.methods.contract import MethodOutput
    from ddgc_bench.runner import run as R
    from ddgc_bench.runner.evaluate import score_grasps

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help="dataset folder (default: a small kit dataset made here)")
    ap.add_argument("--method", default="ddgc")
    ap.add_argument("--option", action="append", default=[], help="method option KEY=VALUE")
    ap.add_argument("--grasps", type=int, default=100)
    ap.add_argument("--per-level", type=int, default=2, help="scenes per clutter level")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--save", help="store the method's grasps here (.npz)")
    ap.add_argument("--load", help="score the grasps stored by --save instead of sampling")
    a = ap.parse_args(argv)

    tmp = None
    data = a.data
    if data is None:
        tmp = tempfile.TemporaryDirectory()
        data = os.path.join(tmp.name, "kit")
        subprocess.run([sys.executable, "-m", "ddgc_bench", "gen", "--set", "kit", "--levels", "1,2,3,4",
                        "--scenes-per-level", str(a.per_level), "--seed", "0", "--no-grasps",
                        "--renderer", "tiny", "--image-size", "256", "--out", data],
                       check=True, stdout=subprocess.DEVNULL)
    dataset = open_dataset(data)
    opts = dict(kv.split("=", 1) for kv in a.option)
    config = R.RunConfig(method=a.method, data=data, method_options=opts, n_grasps=a.grasps)
    pairs = _targets(dataset, a.per_level)
    stored = dict(np.load(a.load, allow_pickle=False)) if a.load else {}
    prof = cProfile.Profile() if a.profile else None
    per_target, keep = [], {}
    with single_threaded():
        method = None if a.load else R._method(config)
        for si, t in pairs:
            scene = dataset.scene(si, images=True, grasps=False)
            objset = R._scene_objects(dataset, scene)
            geometry = [R._geometry(objset, oid) for oid in scene.object_ids]
            inp = scene_input_from(scene, [g.mesh for g in geometry], t)
            key = f"{si}_{t}"
            if a.load:
                out = MethodOutput(stored[key + "_T"], stored[key + "_d"], closing=str(stored[key + "_c"]))
            else:
                seed = R.target_seed(0, si, t).spawn(2)[1]
                out = method.sample(inp, a.grasps, np.random.default_rng(seed))
                keep.update({key + "_T": out.world_T_hand, key + "_d": out.dofs, key + "_c": np.array(out.closing)})
            score_grasps(inp, out, geometry, top_k=10)  # warm: compiled kernels, caches
            times = []
            for _ in range(a.repeats):
                if prof:
                    prof.enable()
                t0 = time.perf_counter()
                score_grasps(inp, out, geometry, top_k=10)
                times.append(time.perf_counter() - t0)
                if prof:
                    prof.disable()
            per_target.append(statistics.median(times))
            print(f"scene {si:3d} target {t} (level {scene.level}): {per_target[-1]:.3f} s")
    if a.save:
        np.savez(a.save, **keep)
    print(f"\n{a.method}: {len(per_target)} targets, {a.grasps} grasps each; harness median "
          f"{statistics.median(per_target):.3f} s per target, mean {statistics.mean(per_target):.3f} s")
    if prof:
        pstats.Stats(prof).sort_stats("cumulative").print_stats(30)
    return 0


if __name__ == "__main__":
    sys.exit(main())
