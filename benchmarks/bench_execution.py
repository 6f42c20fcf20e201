"""Seconds per physical grasp attempt (ddgc_bench.sim.execute_grasp) on one core.

    python benchmarks/bench_execution.py [--set egad-val] [--scenes 5] [--level 4] [--yaws 1]
                                         [--boxes 10] [--profile]

Scenes are generated from ``--set`` (``--scenes`` scenes of ``--level`` objects, seeds 0, 1, ...;
generation is not timed); every object of a scene is grasped in turn from straight above (palm
down over its centre, 4 mm above its highest point, spread 0, ``--yaws`` yaw angles), so there
are scenes × level × yaws attempts, a mix of successes and failures (a crude grasp: many fail). ``--boxes`` adds that many
lifts of the 5 x 5 x 10 cm test box (tests/sim/test_execution.py), which succeed and so run every
phase: the longest attempts. Prints the median and mean seconds and physics steps per attempt,
and the outcomes. One process, PyBullet is single-threaded, BLAS pinned to one thread.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import collections  # noqa: E402
import cProfile  # noqa: E402
import math  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

# time this checkout, not whichever ddgc_bench an editable install points at
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

PALM_FACE = 0.0119  # the palm mesh's front face, m in front of the palm origin
GAP = 0.004
FINGERTIPS = 0.045  # the open fingertips reach this far below the palm origin (distal offset 42.46°)


def _top_grasp(mesh, world_T_object: np.ndarray, yaw: float, table_height: float) -> np.ndarray:
    """Palm down over the object's centre, ``GAP`` above its highest point (and high enough that
    the open fingertips clear the table), turned by ``yaw``."""
    pts = np.asarray(mesh.vertices) @ world_T_object[:3, :3].T + world_T_object[:3, 3]
    c, s = math.cos(yaw), math.sin(yaw)
    H = np.eye(4)
    H[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])
    z = max(pts[:, 2].max() + PALM_FACE + GAP, table_height + FINGERTIPS)
    H[:3, 3] = (*(0.5 * (pts[:, :2].min(0) + pts[:, :2].max(0))), z)
    return H


def _attempts(set_name: str, scenes: int, level: int, yaws: int, boxes: int) -> list[tuple]:
    import trimesh

    out = []
    if scenes:
        from ddgc_bench.objects import get_object_set
        from ddgc_bench.scenes import SceneConfig, generate_scene

        objects = get_object_set(set_name)
        by_id = {rec.id: rec for rec in objects}
        cfg = SceneConfig(image_size=32, textures=False)
        for seed in range(scenes):
            scene = generate_scene(objects, level, seed, config=cfg)
            meshes = [by_id[i].mesh() for i in scene.object_ids]
            for k in range(len(meshes)):
                for y in range(yaws):
                    H = _top_grasp(meshes[k], scene.world_T_object[k], math.pi * y / max(yaws, 1),
                                   scene.table.height)
                    out.append((f"scene {seed} object {k} yaw {y}", meshes, scene.world_T_object,
                                scene.table.height, k, H))
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.10))
    W = np.eye(4)[None].copy()
    W[0, 2, 3] = 0.05
    for i in range(boxes):
        out.append((f"box {i}", [box], W, 0.0, 0, _top_grasp(box, W[0], 0.0, 0.0)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", default="egad-val")
    ap.add_argument("--scenes", type=int, default=5)
    ap.add_argument("--level", type=int, default=4)
    ap.add_argument("--yaws", type=int, default=1)
    ap.add_argument("--boxes", type=int, default=10)
    ap.add_argument("--profile", action="store_true", help="cProfile the attempts, print the top 25")
    a = ap.parse_args(argv)

    from ddgc_bench.sim import execute_grasp

    t0 = time.perf_counter()
    jobs = _attempts(a.set, a.scenes, a.level, a.yaws, a.boxes)
    print(f"{len(jobs)} attempts prepared in {time.perf_counter() - t0:.1f} s (not timed)")
    execute_grasp(*jobs[0][1:], [0.0, 0.0, 0.0, 0.0])  # warm: the client, the URDF, imports
    pr = cProfile.Profile() if a.profile else None
    rows = []
    for name, meshes, W, table_h, k, H in jobs:
        if pr:
            pr.enable()
        t = time.perf_counter()
        r = execute_grasp(meshes, W, table_h, k, H, [0.0, 0.0, 0.0, 0.0])
        dt = time.perf_counter() - t
        if pr:
            pr.disable()
        rows.append((name, dt, r))
        print(f"  {name:28s} {dt:6.3f} s {r.sim_steps:5d} steps ({r.sim_time:.2f} s simulated) "
              f"{r.failure or 'success'}")
    if pr:
        pstats.Stats(pr).sort_stats("cumulative").print_stats(25)
    for label, sel in (("scenes", [x for x in rows if not x[0].startswith("box")]),
                       ("boxes", [x for x in rows if x[0].startswith("box")]), ("all", rows)):
        if not sel:
            continue
        secs = [x[1] for x in sel]
        steps = [x[2].sim_steps for x in sel]
        outcomes = collections.Counter(x[2].failure or "success" for x in sel)
        print(f"{label}: {len(sel)} attempts, median {statistics.median(secs):.3f} s, mean "
              f"{statistics.fmean(secs):.3f} s, max {max(secs):.3f} s per attempt; steps median "
              f"{statistics.median(steps):.0f}, mean {statistics.fmean(steps):.0f}; "
              f"{dict(sorted(outcomes.items()))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
