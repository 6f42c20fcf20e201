"""What the paper-size Table I costs on this machine, from finished runs: per-target compute of
each run (the method's timed request for ``n_grasps``, its timed request for ``n_timing``, and
the harness's scoring, as the run records them) and the projection to the paper's size.

    python benchmarks/table1_cost.py results/graspit-egad-val-80 results/ddgc-kit-40 ... \
        [--targets-per-set 1000] [--sets 3] [--workers 2]

The paper's three sets (EGAD! val, KIT, EGAD! val + KIT) have 400 scenes each, 100 per level
of 1–4 objects, so 1000 targets per set. The
projection is per-target compute × targets ÷ workers (it leaves out loading, start-up and the
dataset generation, which is measured separately), from the mean and from the median per-target
time (a busy machine's stalls inflate the mean); the runs' figures are from whatever machine and
load they ran on.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

PARTS = ("time_n_grasps_s", "time_n_timing_s", "harness_s")


def _label(doc: dict) -> str:
    c = doc["config"]
    opts = ",".join(f"{k}={v}" for k, v in sorted((c.get("method_options") or {}).items()))
    return c["method"] + (f" ({opts})" if opts else "")


def target_seconds(records: list[dict]) -> np.ndarray:
    """``(n, 3)`` seconds of each finished record: its method's request for ``n_grasps``, for
    ``n_timing``, and the harness's scoring (a missing part counts 0)."""
    ok = [r for r in records if r.get("ok")]
    return np.array([[float(r.get(k) or 0.0) for k in PARTS] for r in ok], np.float64).reshape(-1, len(PARTS))


def projection(per_target: dict[str, list[float]], targets: int, workers: int) -> dict[str, np.ndarray]:
    """Hours for ``targets`` targets on ``workers`` workers per method label, ``(2,)`` from the
    mean and the median per-target seconds; ``"all methods"`` is their sum."""
    out = {label: np.array([np.mean(t), np.median(t)]) * targets / workers / 3600.0
           for label, t in per_target.items()}
    out["all methods"] = sum(out.values(), np.zeros(2))
    return out


def main(argv=None) -> int:
    from ddgc_bench.runner.run import load_records, load_run

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run directories")
    ap.add_argument("--targets-per-set", type=int, default=1000)
    ap.add_argument("--sets", type=int, default=3, help="object sets in the table (egad-val, kit, egad-val+kit)")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    per_method: dict[str, list[float]] = {}
    print(f"{'run':48s} {'targets':>7s} {'method n':>9s} {'method 10':>9s} {'harness':>8s} "
          f"{'total':>7s} {'median':>7s}   (s per target)")
    for run in a.runs:
        doc = load_run(run)
        parts = target_seconds(load_records(run))
        if not len(parts):
            print(f"{run:48s} no finished targets")
            continue
        tot = parts.sum(axis=1)
        per_method.setdefault(_label(doc), []).extend(tot.tolist())
        m = parts.mean(axis=0)
        print(f"{run:48s} {len(parts):7d} {m[0]:9.2f} {m[1]:9.2f} {m[2]:8.2f} {tot.mean():7.2f} {np.median(tot):7.2f}")
    n = a.targets_per_set * a.sets
    print(f"\nprojection: {n} targets ({a.sets} sets of {a.targets_per_set}), {a.workers} workers")
    print(f"  {'':40s} {'mean s':>8s} {'median s':>9s}   hours (mean, median)")
    hours = projection(per_method, n, a.workers)
    for label, t in per_method.items():
        h = hours[label]
        print(f"  {label:40s} {np.mean(t):8.2f} {np.median(t):9.2f}   {h[0]:6.2f} {h[1]:6.2f}")
    h = hours["all methods"]
    print(f"  {'all methods':40s} {'':8s} {'':9s}   {h[0]:6.2f} {h[1]:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
