"""Paired comparison of two runs on the same targets: per-target differences A − B with bootstrap
intervals, for top-10 epsilon and the fractions below the table, collision-free and force closure.

    python benchmarks/compare_runs.py results/multifingan-egad-val results/multifingan-untrained-egad-val

Targets are matched by (scene, target object); only targets finished in both runs count. The
interval is the percentile bootstrap of the mean difference over targets (``--bootstrap``
resamples, ``--seed``); fractions are per-target fractions (each target weighted by its grasps).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

KEYS = ("top_k_epsilon", "fraction_below_table", "fraction_collision_free", "fraction_force_closure")


def _by_target(path: str) -> dict:
    from ddgc_bench.runner.run import load_records

    return {(r["scene"], r.get("target", r.get("object_id"))): r for r in load_records(path) if r["ok"]}


def main(argv=None) -> int:
    from ddgc_bench.report.tables import bootstrap_mean

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="run directory A")
    ap.add_argument("b", help="run directory B (the baseline)")
    ap.add_argument("--bootstrap", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    A, B = _by_target(args.a), _by_target(args.b)
    common = sorted(set(A) & set(B), key=str)
    print(f"A = {args.a}\nB = {args.b}\n{len(common)} common targets "
          f"({len(A)} finished in A, {len(B)} in B)")
    if not common:
        return 1
    print(f"{'figure':26s} {'A':>8s} {'B':>8s} {'A − B':>8s}  95% interval        A better / worse")
    for key in KEYS:
        a = np.array([A[t][key] for t in common], np.float64)
        b = np.array([B[t][key] for t in common], np.float64)
        w = None
        if key.startswith("fraction"):
            w = np.array([A[t]["n_grasps"] + B[t]["n_grasps"] for t in common], np.float64)
        d = bootstrap_mean(a - b, np.random.default_rng(args.seed), args.bootstrap, weights=w)
        ma = float(np.average(a, weights=w))
        mb = float(np.average(b, weights=w))
        better = int((a > b).sum()) if key != "fraction_below_table" else int((a < b).sum())
        worse = int((a < b).sum()) if key != "fraction_below_table" else int((a > b).sum())
        lo, hi = d["ci"]
        print(f"{key:26s} {ma:8.4f} {mb:8.4f} {d['mean']:+8.4f}  [{lo:+.4f}, {hi:+.4f}]  {better:4d} / {worse}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
