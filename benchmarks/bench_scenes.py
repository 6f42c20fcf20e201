"""Scenes per second for placement + settle + render (no grasps, no storage).

    python benchmarks/bench_scenes.py [--set egad-val] [--scenes 25] [--runs 3] [--workers 1]
                                      [--size 256] [--no-textures] [--profile]

Each run generates ``--scenes`` scenes per level (1-4) with seeds that differ per run; the
object meshes and stable poses are loaded (and cached) once before timing, as a dataset job
does once per process. With ``--workers N`` the scenes of a run are spread over N processes
(each warms up first) and the wall-clock rate is reported. Prints the median over runs of the
scenes/s per level and overall, and the per-scene stage counters.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# one BLAS thread per process: with --workers 2 on 2 cores this is measurably faster (16.5 vs
# 13.7 scenes/s); and benchmark this checkout, whatever ddgc_bench is installed
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse  # noqa: E402
import multiprocessing as mp
import statistics
import time

LEVELS = (1, 2, 3, 4)


def _warm(set_name: str) -> None:
    from ddgc_bench.objects import get_object_set
    from ddgc_bench.scenes.assets import object_assets

    global _SET
    _SET = get_object_set(set_name)
    for rec in _SET:
        rec.stable_poses()
        object_assets(rec)


def _one(args) -> tuple[int, float, dict]:
    from ddgc_bench.scenes import SceneConfig, generate_scene

    level, seed, size, textures = args
    t = time.perf_counter()
    scene = generate_scene(_SET, level, seed, config=SceneConfig(image_size=size, textures=textures))
    return level, time.perf_counter() - t, scene.stats


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", default="egad-val")
    ap.add_argument("--scenes", type=int, default=25, help="scenes per level per run")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--no-textures", action="store_true")
    ap.add_argument("--profile", action="store_true", help="cProfile one run in this process")
    a = ap.parse_args(argv)

    t0 = time.perf_counter()
    _warm(a.set)
    print(f"set {a.set}: {len(_SET)} objects warmed in {time.perf_counter() - t0:.1f} s")
    jobs_of = lambda r: [(lv, 1_000_000 * r + 1000 * lv + i, a.size, not a.no_textures)  # noqa: E731
                         for lv in LEVELS for i in range(a.scenes)]
    if a.profile:
        import cProfile
        import pstats

        pr = cProfile.Profile()
        pr.enable()
        for job in jobs_of(99):
            _one(job)
        pr.disable()
        pstats.Stats(pr).sort_stats("cumulative").print_stats(30)
        return 0

    per_level = {lv: [] for lv in LEVELS}
    overall = []
    redraws = unplaceable = 0
    pool = None
    if a.workers > 1:
        pool = mp.get_context("fork").Pool(a.workers, initializer=_warm, initargs=(a.set,))
        pool.map(_one, [(1, 0, a.size, True)] * a.workers)  # every worker warm before timing
    try:
        for r in range(a.runs):
            jobs = jobs_of(r)
            t = time.perf_counter()
            results = pool.map(_one, jobs, chunksize=1) if pool else [_one(j) for j in jobs]
            wall = time.perf_counter() - t
            overall.append(len(jobs) / wall)
            for lv in LEVELS:
                secs = [dt for (l2, dt, _) in results if l2 == lv]
                per_level[lv].append(len(secs) / sum(secs))
            redraws += sum(s["settle_redraws"] for *_, s in results)
            unplaceable += sum(s["unplaceable_draws"] for *_, s in results)
            print(f"run {r}: {len(jobs)} scenes in {wall:.2f} s = {len(jobs) / wall:.2f} scenes/s")
    finally:
        if pool:
            pool.close()
            pool.join()
    print(f"command: {' '.join([sys.executable.rsplit('/', 1)[-1], *sys.argv])}")
    for lv in LEVELS:
        print(f"level {lv}: median {statistics.median(per_level[lv]):.2f} scenes/s per process")
    print(f"overall ({a.workers} worker{'s' if a.workers > 1 else ''}, wall clock): median "
          f"{statistics.median(overall):.2f} scenes/s; settle redraws {redraws}, "
          f"unplaceable draws {unplaceable} over {a.runs * len(LEVELS) * a.scenes} scenes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
