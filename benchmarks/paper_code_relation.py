"""How the paper code's value relates to GraspIt!'s ε on the same grasps, from run folders.

    python benchmarks/paper_code_relation.py results/random-x results/graspit-x

Per run and pooled: Pearson and Spearman correlation between the paper-code value and ε over the
force-closure grasps (ε > 0; also over the collision-free ones), and the ranking of the runs by
top-10 ε and by top-10 paper-code value. Logs its lines (INFO) to stdout.
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
from scipy.stats import pearsonr, spearmanr

from ddgc_bench.report.tables import load_results

log = logging.getLogger("paper_code_relation")


def pairs(records: list[dict], collision_free_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(epsilon (n,), paper-code value (n,))`` of the force-closure grasps of ``records``."""
    eps, pc = [], []
    for r in records:
        if not r["ok"] or "paper_code" not in r:
            continue
        e = np.array(r["epsilon"], float)
        v = np.array([np.nan if x is None else x for x in r["paper_code"]], float)
        keep = (e > 0) & np.isfinite(v)
        if collision_free_only:
            keep &= np.array(r["collision_free"], bool)
        eps.append(e[keep])
        pc.append(v[keep])
    return (np.concatenate(eps), np.concatenate(pc)) if eps else (np.zeros(0), np.zeros(0))


def _corr(e: np.ndarray, v: np.ndarray) -> str:
    if len(e) < 3:
        return f"n={len(e)}: too few"
    return (f"n={len(e)}: Pearson {pearsonr(e, v)[0]:+.3f}, Spearman {spearmanr(e, v)[0]:+.3f}; "
            f"ε mean {e.mean():.4f}, paper-code mean {v.mean():.4f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    runs = load_results(args.runs)
    everything = []
    for r in runs:
        everything += r.records
        log.info("%s: force closure %s", r.label, _corr(*pairs(r.records)))
        log.info("%s: collision-free force closure %s", r.label, _corr(*pairs(r.records, True)))
    log.info("pooled: force closure %s", _corr(*pairs(everything)))
    log.info("pooled: collision-free force closure %s", _corr(*pairs(everything, True)))
    for key in ("top_k_epsilon", "top_k_paper_code"):
        means = {r.label: float(np.mean([x[key] for x in r.records if x["ok"] and key in x])) for r in runs}
        order = sorted(means, key=means.get, reverse=True)
        log.info("ranking by %s: %s", key, " > ".join(f"{m} ({means[m]:.4f})" for m in order))


if __name__ == "__main__":
    main()
