"""Paired comparison of two clearance runs (`ddgc-bench clear`) on the same scenes: A − B of the
clearance rate and of the grasp success rate, with bootstrap intervals over scenes.

    python benchmarks/compare_clearance.py results/clear-ddgc-egad-val results/clear-graspit-egad-val

Scenes are matched by index; only scenes finished (``ok``) in both runs count. One bootstrap
resample draws scenes with replacement and computes, on the same draw for both runs, the clearance
rate (mean over scenes of objects removed / objects) and the grasp success rate (successful
attempts / attempts, pooled over the drawn scenes, as the report defines it); the interval is the
percentile interval of the difference (``--bootstrap`` resamples, ``--seed``).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _by_scene(path: str) -> dict:
    from ddgc_bench.runner.clearance import load_episodes

    return {e["scene"]: e for e in load_episodes(path) if e["ok"]}


def paired_differences(a: dict, b: dict, scenes: list, n_boot: int, seed: int) -> dict:
    """``{figure: (A, B, A − B, (lo, hi), A better, A worse)}`` over ``scenes`` (keys of both)."""
    def arrays(runs):
        removed = np.array([runs[s]["successes"] for s in scenes], np.float64)
        objects = np.array([runs[s]["objects"] for s in scenes], np.float64)
        attempts = np.array([runs[s]["n_attempts"] for s in scenes], np.float64)
        return removed, objects, attempts

    ra, oa, ta = arrays(a)
    rb, ob, tb = arrays(b)
    clear_a, clear_b = ra / oa, rb / ob
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(scenes), size=(n_boot, len(scenes)))  # (n_boot, scenes) int
    d_clear = clear_a[idx].mean(axis=1) - clear_b[idx].mean(axis=1)
    d_succ = ra[idx].sum(axis=1) / ta[idx].sum(axis=1) - rb[idx].sum(axis=1) / tb[idx].sum(axis=1)
    succ_a, succ_b = ra.sum() / ta.sum(), rb.sum() / tb.sum()
    per_a, per_b = ra / ta, rb / tb
    return {
        "clearance rate": (clear_a.mean(), clear_b.mean(), clear_a.mean() - clear_b.mean(),
                           tuple(np.percentile(d_clear, [2.5, 97.5])),
                           int((clear_a > clear_b).sum()), int((clear_a < clear_b).sum())),
        "grasp success rate": (succ_a, succ_b, succ_a - succ_b, tuple(np.percentile(d_succ, [2.5, 97.5])),
                               int((per_a > per_b).sum()), int((per_a < per_b).sum())),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="clear folder A")
    ap.add_argument("b", help="clear folder B (the baseline)")
    ap.add_argument("--bootstrap", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    A, B = _by_scene(args.a), _by_scene(args.b)
    common = sorted(set(A) & set(B))
    print(f"A = {args.a}\nB = {args.b}\n{len(common)} common scenes ({len(A)} finished in A, {len(B)} in B)")
    if not common:
        return 1
    print(f"{'figure':20s} {'A':>7s} {'B':>7s} {'A − B':>7s}  95% interval      scenes A better / worse")
    for name, (a, b, d, (lo, hi), better, worse) in paired_differences(
            A, B, common, args.bootstrap, args.seed).items():
        print(f"{name:20s} {a:7.3f} {b:7.3f} {d:+7.3f}  [{lo:+.3f}, {hi:+.3f}]  {better:4d} / {worse}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
