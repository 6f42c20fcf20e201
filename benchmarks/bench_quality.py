"""Epsilon-only throughput (grasps/s on one core) for typical 4-12-contact grasps.

Run: python benchmarks/bench_quality.py [--repeats 5] [--batch 200]
Prints, per contact count, the median over repeats of grasps/s for contacts all around a 4 cm
sphere (nearly all force closure) and for one-sided contacts (within 60° of a pole: most are
certified "origin outside" by the cheap pre-check), for the point8 and soft20 cones:
"epsilon" is ``epsilon_batch(..., volume=False)`` (the compiled wrench hull, the harness's path),
"+ volume" adds qhull's full hull for the GWS volume (the canonical grasp sets' path).
ok% = share of force-closure grasps; fallback = sets the wrench hull left to qhull.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ddgc_bench.metrics.quality import epsilon_batch  # noqa: E402


def contact_sets(rng, B, n, spread):
    """Contacts on a 4 cm sphere; normals into the object with angular noise. ``spread`` is the
    polar half-angle of the contact region (180° all around, smaller = one-sided grasps)."""
    cos_t = rng.uniform(np.cos(np.radians(spread)), 1.0, size=(B, n))
    phi = rng.uniform(0, 2 * np.pi, size=(B, n))
    sin_t = np.sqrt(1 - cos_t ** 2)
    d = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], -1)
    pts = 0.04 * d
    nrm = -d + 0.2 * rng.normal(size=d.shape)
    return pts, nrm


def rate(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        k = fn()
        times.append(time.perf_counter() - t)
    return k / float(np.median(times))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch", type=int, default=200)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    from ddgc_bench.metrics import wrench_hull

    print(f"{'cone':7s} {'contacts':>8s} {'set':>10s} {'ok%':>5s} {'epsilon/s':>10s} {'+ volume/s':>10s} "
          f"{'fallback':>8s}")
    fallbacks = []
    hull = wrench_hull.hull_epsilon

    def counting(W, counts, tol):
        e, st = hull(W, counts, tol)
        fallbacks.append(int((st == wrench_hull.FAIL).sum()))
        return e, st
    for cone, tau in (("point8", None), ("soft20", 1.64e-3)):
        for n in (3, 4, 6, 8, 12):
            for label, spread in (("around", 180.0), ("one-sided", 60.0)):
                pts, nrm = contact_sets(rng, args.batch, n, spread)
                fallbacks.clear()
                wrench_hull.hull_epsilon = counting
                res = epsilon_batch(pts, nrm, np.zeros(3), 0.04, cone=cone, torsion_limits=tau)
                wrench_hull.hull_epsilon = hull
                ok = 100.0 * res.counts.get("ok", 0) / args.batch
                r = rate(lambda: len(epsilon_batch(pts, nrm, np.zeros(3), 0.04, cone=cone, torsion_limits=tau,
                                                   volume=False).epsilon), args.repeats)
                rv = rate(lambda: len(epsilon_batch(pts, nrm, np.zeros(3), 0.04, cone=cone,
                                                    torsion_limits=tau).epsilon), args.repeats)
                print(f"{cone:7s} {n:8d} {label:>10s} {ok:5.0f} {r:10.0f} {rv:10.0f} {sum(fallbacks):8d}")


if __name__ == "__main__":
    main()
