"""Fidelity to the real GraspIt!: our evaluator against GraspIt!'s own results on its own objects.

Run: python benchmarks/fidelity_graspit.py [--golden DIR] [--meshes DIR] [--hull graspit|exact]
                                           [--cone soft20|point8] [--objects mug,cylinder,box,flask]

Needs GraspIt!'s golden results and meshes (test data, not shipped: by default
``../shared/reference-data/graspit-golden`` and ``graspit-meshes`` beside the checkout). Prints two
tables per object:

* from GraspIt!'s own contacts (points, normals, cof, torsion): ε agreement with its ``eps_L1``
  (same force closure and |Δε| ≤ 1e-6) over the contact sets GraspIt! itself repeats, and how
  many sets its qhull options fail on;
* from its 200 pre-grasps, through :func:`ddgc_bench.metrics.evaluate_grasps` on GraspIt!'s mesh:
  start-collision agreement, force-closure agreement after closing (pre-grasps collision-free in
  both), Spearman ρ of ε where both are force closure, contact-link-set agreement, median |ΔDOF|.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ddgc_bench.config import QualityConfig  # noqa: E402
from ddgc_bench.metrics import evaluate_grasps  # noqa: E402
from ddgc_bench.metrics.graspit_reference import (  # noqa: E402
    load_contact_sets, load_pregrasps, pregrasp_agreement)
from ddgc_bench.metrics.quality import Reason, epsilon_batch  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "reference-data"


def contact_set_figures(golden: Path, name: str, hull: str) -> dict:
    g = load_contact_sets(golden / f"{name}.json")
    q = epsilon_batch(g.points, g.normals, g.com, g.max_radius, mu=g.mu, cone="soft20",
                      torsion_limits=g.torsion, hull=hull, volume=False)
    ok = ((q.epsilon > 0) == (g.eps > 0)) & ((g.eps <= 0) | (np.abs(q.epsilon - g.eps) <= 1e-6))
    return {"sets": int(g.repeatable.sum()), "agree": int(ok[g.repeatable].sum()),
            "qhull_failures": int(q.counts.get(str(Reason.QHULL_ERROR), 0)), "all_sets": len(ok)}


def pregrasp_figures(golden: Path, meshes: Path, name: str, quality: QualityConfig) -> dict:
    import trimesh

    from ddgc_bench.metrics.scene import object_geometry

    pg = load_pregrasps(golden / f"{name}.json")
    mesh = trimesh.load(meshes / f"{name}.obj", force="mesh", process=False)
    ev = evaluate_grasps(pg.pose, pg.dofs, object_geometry(mesh), closing="from_dofs", quality=quality)
    return pregrasp_agreement(pg, ev)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--golden", type=Path, default=SHARED / "graspit-golden")
    ap.add_argument("--meshes", type=Path, default=SHARED / "graspit-meshes")
    ap.add_argument("--hull", default="graspit", choices=["graspit", "exact"])
    ap.add_argument("--cone", default="soft20", choices=["soft20", "point8"])
    ap.add_argument("--objects", default="mug,cylinder,box,flask")
    args = ap.parse_args(argv)
    print("command:", " ".join([os.path.basename(sys.executable), *sys.argv]))
    names = args.objects.split(",")
    print(f"\nε from GraspIt!'s own contacts (soft20, hull={args.hull}):")
    print(f"{'object':>9} {'agree':>12} {'qhull fails':>12}")
    tot = [0, 0]
    for name in names:
        f = contact_set_figures(args.golden, name, args.hull)
        tot[0] += f["agree"]
        tot[1] += f["sets"]
        print(f"{name:>9} {f['agree']:>5}/{f['sets']:<6} {f['qhull_failures']:>5}/{f['all_sets']}")
    print(f"{'all':>9} {tot[0]:>5}/{tot[1]:<6} ({100 * tot[0] / tot[1]:.2f} %)")

    import json

    mu = {n: json.loads((args.golden / f"{n}.json").read_text())["cof_hand_object"] for n in names}
    print(f"\nfrom GraspIt!'s pre-grasps through evaluate_grasps (cone={args.cone}, hull={args.hull}):")
    print(f"{'object':>9} {'start':>7} {'free':>5} {'FC agree':>9} {'FC ours/GraspIt':>16} "
          f"{'rho':>6} {'n':>4} {'links':>6} {'|dDOF|':>8}")
    for name in names:
        quality = QualityConfig(mu=float(mu[name]), cone=args.cone, hull=args.hull)
        f = pregrasp_figures(args.golden, args.meshes, name, quality)
        print(f"{name:>9} {f['start_agree']:>7.1%} {f['free_both']:>5} {f['fc_agree']:>9.1%} "
              f"{f['fc_ours']:>7}/{f['fc_graspit']:<8} {f['rho']:>6.3f} {f['both_fc']:>4} "
              f"{f['links_agree']:>6.1%} {f['dof_error']:>8.4f}")


if __name__ == "__main__":
    main()
