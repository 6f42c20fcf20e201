"""Grasp evaluations per second per core (autograsp + contacts + epsilon), and canonical grasp
generation time for one egad-val object.

The rate is the harness's path: epsilon alone (``epsilon_batch(..., volume=False)``, the compiled
wrench hull). The canonical grasp sets also store the GWS volume, which needs the full hull (the
compiled ``wrench_hull.hull_volume``; qhull before); its cost per grasp is printed beside the rate
("+ volume"). For the cold canonical grasps of several objects with a phase breakdown, see
``benchmarks/bench_canonical.py``.

    python benchmarks/bench_grasp_eval.py [--grasps 512] [--repeats 3] [--profile]

Runs single-threaded (BLAS threads pinned to 1 before numpy is imported), so the rate is per core.
Start poses are the canonical ones (Fibonacci directions × rolls × 2 standoffs × 3 spreads) of
each test object; the SDF grids are built (and cached) before timing. Prints one line per object
and phase, the median over ``--repeats``.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

# time this checkout, not whichever ddgc_bench an editable install points at
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _objects():
    from ddgc_bench.objects.sources import egad_val_records

    objs = {"box 5x7x9 cm": trimesh.creation.box((0.05, 0.07, 0.09)),
            "capsule r3 h8 cm": trimesh.creation.capsule(height=0.08, radius=0.03)}
    val = egad_val_records()
    objs[val[0].id] = val[0]
    return objs, val[0]


def _mesh(obj):
    return obj if isinstance(obj, trimesh.Trimesh) else obj.mesh()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=512, help="grasps per timed batch and object")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="print a cProfile of one batch")
    ap.add_argument("--no-canonical", action="store_true", help="skip the canonical generation timing")
    args = ap.parse_args(argv)
    if "DDGC_BENCH_CACHE" not in os.environ:  # time from a cold, private cache
        os.environ["DDGC_BENCH_CACHE"] = tempfile.mkdtemp(prefix="ddgc-bench-cache-")

    from ddgc_bench.grasps.canonical import CanonicalParams, approach_poses, load_or_generate
    from ddgc_bench.metrics.quality import epsilon_batch
    from ddgc_bench.metrics.scene import object_field
    from ddgc_bench.sim.autograsp import autograsp
    from ddgc_bench.sim.hand_points import hand_points

    print("command:", " ".join([os.path.basename(sys.executable), *sys.argv]))
    hand_points()  # build the hand lattice once (cached per process)
    params = CanonicalParams()
    objs, egad = _objects()
    rng = np.random.default_rng(0)
    total_rates = []
    for name, obj in objs.items():
        mesh = _mesh(obj)
        key = getattr(obj, "content_key", None)
        field = object_field(mesh, params.sdf_resolution, key)
        cand = approach_poses(mesh, params, field)
        pick = rng.choice(len(cand["poses"]), size=min(args.grasps, len(cand["poses"])), replace=False)
        W, spread = cand["poses"][pick], cand["spread"][pick]
        com = np.asarray(mesh.center_mass)
        r_max = float(np.linalg.norm(mesh.vertices - com, axis=1).max())
        t_ag, t_eps, t_vol = [], [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = autograsp(W, spread, field)
            t1 = time.perf_counter()
            p, n, m = res.contacts.padded(len(W))
            q = epsilon_batch(p, n, com, r_max, m, volume=False)
            t2 = time.perf_counter()
            qv = epsilon_batch(p, n, com, r_max, m)
            t3 = time.perf_counter()
            t_ag.append(t1 - t0)
            t_eps.append(t2 - t1)
            t_vol.append(t3 - t2)
        assert np.array_equal(q.epsilon, qv.epsilon)
        ag, ep, vo = statistics.median(t_ag), statistics.median(t_eps), statistics.median(t_vol)
        rate = len(W) / (ag + ep)
        total_rates.append(rate)
        fc = float((q.epsilon > 0).mean())
        print(f"{name:>26}: {len(W)} grasps  autograsp+contacts {ag / len(W) * 1e3:6.2f} ms/grasp  "
              f"epsilon {ep / len(W) * 1e3:6.2f} ms/grasp  => {rate:6.1f} grasp evals/s/core  "
              f"[epsilon + volume {vo / len(W) * 1e3:.2f} ms/grasp]  "
              f"(force closure {fc:.0%}, mean cycles {res.cycles.mean():.1f}, "
              f"contacts/grasp {len(res.contacts) / len(W):.1f}, start collisions "
              f"{res.start_collision.mean():.0%})")
        if args.profile:
            pr = cProfile.Profile()
            pr.enable()
            res = autograsp(W, spread, field)
            p, n, m = res.contacts.padded(len(W))
            epsilon_batch(p, n, com, r_max, m, volume=False)
            pr.disable()
            pstats.Stats(pr).sort_stats("cumulative").print_stats(15)
    print(f"median over objects: {statistics.median(total_rates):.1f} grasp evaluations/s/core")

    if not args.no_canonical:
        from ddgc_bench.metrics import scene

        scene._FIELDS.clear()  # build the field again (its SDF grid comes from the disk cache)
        t0 = time.perf_counter()
        field = object_field(egad.mesh(), params.sdf_resolution, egad.content_key)
        t1 = time.perf_counter()
        gs, hit = load_or_generate(egad, params)
        t2 = time.perf_counter()
        _, hit2 = load_or_generate(egad, params)
        t3 = time.perf_counter()
        s = gs.summary()
        print(f"canonical grasps {egad.id}: {len(gs)} candidates, field {t1 - t0:.2f} s (grid cached), "
              f"grasps {t2 - t1:.1f} s (cache hit: {hit}), reload {t3 - t2:.3f} s (cache hit: {hit2}); "
              f"force closure {s['force_closure']}, collision-free {s['collision_free']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
