"""Contact-model fidelity against the real GraspIt!: which links touch, how many contacts, torsion, ε.

For each of GraspIt!'s 200 autograsp results per object (``graspit-golden``), our hand is put at
GraspIt!'s own final pose and DOFs with GraspIt!'s object mesh at the identity, and the contacts
are taken with the closed-hand path (no closing: the contact model alone is compared). Per
object, for the old model (``merged``: 5 mm cells, up to 2 per link; no torsion of its own, so
every contact gets the 20 mm default of the mattress model) and the new (``graspit``: one
contact per link, torsion from curvature):

* link set: fraction of grasps whose set of links in contact equals GraspIt!'s;
* count: fraction of grasps with as many contacts as GraspIt!;
* torsion: median |τ − τ_GraspIt!| / τ_GraspIt! over the links in contact in both;
* ε FC: fraction of grasps where ε > 0 agrees with GraspIt!'s ``eps_L1`` (soft 20-edge cones,
  ``hull="graspit"``), and Spearman ρ of ε against ``eps_L1``.

Grasps that GraspIt! started in collision (``prefree`` false) are left out (``--all`` keeps
them). Needs the reference data (``shared/reference-data/graspit-golden`` and
``graspit-meshes``, or ``DDGC_BENCH_GRASPIT_GOLDEN`` / ``DDGC_BENCH_GRASPIT_REF``)::

    PYTHONPATH=. python benchmarks/fidelity_contacts.py [--threshold 0.2] [--all]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
from pathlib import Path

import numpy as np

log = logging.getLogger("fidelity_contacts")

ROOT = Path(__file__).resolve().parents[1]
OBJECTS = ("mug", "cylinder", "box", "flask")
#: GraspIt! link names ``..._chainC_linkL`` -> our link order (README "The hand")
GRASPIT_LINKS = {"Base": 0, "chain0_link0": 1, "chain0_link1": 2, "chain0_link2": 3,
                 "chain1_link0": 4, "chain1_link1": 5, "chain1_link2": 6,
                 "chain2_link0": 7, "chain2_link1": 8}


def graspit_link_index(name: str) -> int:
    """Our link index of a GraspIt! BH8-280 link name."""
    for suffix, i in GRASPIT_LINKS.items():
        if name.endswith(suffix):
            return i
    raise KeyError(name)


def _dir(env: str, sub: str, probe: str) -> Path:
    p = Path(os.environ.get(env, ROOT.parent / "shared" / "reference-data" / sub))
    if not (p / probe).is_file():
        raise SystemExit(f"{p}: no GraspIt! reference data ({probe}); set {env}")
    return p


def golden_grasps(path: Path, keep_all: bool):
    """``(obj_T_hand (G, 4, 4), dofs (G, 4), per-link counts (G, 9), per-link torsion (G, 9) m,
    eps (G,), max_radius, mu)`` of one golden file."""
    d = json.loads(path.read_text(encoding="utf-8"))
    recs = [p for p in d["pregrasps"] if keep_all or p["prefree"]]
    counts = np.zeros((len(recs), 9), int)
    tors = np.full((len(recs), 9), np.nan)
    for i, p in enumerate(recs):
        for c in p["autograsp"]["contacts"]:
            l = graspit_link_index(c["hand_link"])
            counts[i, l] += 1
            tors[i, l] = c["soft_torsion_edge_max_mm"] / 1000.0
    pose = np.array([p["autograsp"]["pose_obj_post"] for p in recs], dtype=np.float64)
    dofs = np.array([p["autograsp"]["dofs_post"] for p in recs], dtype=np.float64)
    eps = np.array([p["autograsp"]["eps_L1"] for p in recs], dtype=np.float64)
    return pose, dofs, counts, tors, eps, float(d["maxRadius_m"]), float(d["cof_hand_object"])


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic) if len(a) > 2 else float("nan")


def compare(name: str, golden: Path, meshes: Path, model: str, threshold: float, keep_all: bool):
    import trimesh

    from ddgc_bench.config import DEFAULT_TOLERANCES
    from ddgc_bench.hand.kinematics import forward_kinematics_joints
    from ddgc_bench.hand.meshgen import load_link_meshes
    from ddgc_bench.hand.model import BARRETT, dofs_to_joints
    from ddgc_bench.metrics.quality import epsilon_batch
    from ddgc_bench.metrics.scene import object_geometry
    from ddgc_bench.sim.autograsp import hand_contacts
    from ddgc_bench.sim.contacts import contact_torsion
    from ddgc_bench.sim.hand_points import hand_points
    from ddgc_bench.sim.torsion import mattress_torsion

    tol = dataclasses.replace(DEFAULT_TOLERANCES, contact_model=model, contact_distance=threshold)
    pose, dofs, ref_counts, ref_tors, ref_eps, max_radius, mu = golden_grasps(golden / f"{name}.json",
                                                                          keep_all)
    mesh = trimesh.load(meshes / f"{name}.obj", process=False)
    geo = object_geometry(mesh)
    links = pose[:, None] @ forward_kinematics_joints(dofs_to_joints(dofs))
    c = hand_contacts(links, geo.field, hand_points(tol.hand_point_spacing), threshold=threshold,
                      merge_cell=tol.contact_merge_distance, max_per_link=tol.max_contacts_per_link,
                      model=model)
    if model == "graspit":
        lm = load_link_meshes()
        c = contact_torsion(c, mesh, links, [lm[l.mesh] for l in BARRETT.links], tol)
    else:
        c = c.with_torsion(np.full(len(c), float(mattress_torsion(tol.torsion_default_radius,
                                                                  tol.torsion_default_radius))))
    G = len(pose)
    counts = np.zeros((G, 9), int)
    np.add.at(counts, (c.grasp, c.link), 1)
    link_set = ((counts > 0) == (ref_counts > 0)).all(axis=1)
    count = counts.sum(axis=1) == ref_counts.sum(axis=1)
    ours_t = np.full((G, 9), np.nan)
    ours_t[c.grasp[::-1], c.link[::-1]] = c.torsion[::-1]  # the first contact of a link
    both = np.isfinite(ours_t) & np.isfinite(ref_tors)
    rel = np.abs(ours_t[both] - ref_tors[both]) / ref_tors[both]
    p, n, m = c.padded(G)
    tau = np.zeros(m.shape)
    order = np.argsort(c.grasp, kind="stable")
    slot = np.arange(len(c)) - (np.cumsum(c.counts(G)) - c.counts(G))[c.grasp[order]]
    tau[c.grasp[order], slot] = c.torsion[order]
    q = epsilon_batch(p, n, np.zeros(3), max_radius, m, mu=mu, cone="soft20", torsion_limits=tau,
                      hull="graspit", volume=False)
    fc = (q.epsilon > 0) == (ref_eps > 0)
    return {"object": name, "model": model, "grasps": G, "link_set": float(link_set.mean()),
            "count": float(count.mean()), "torsion_rel_median": float(np.median(rel)) if len(rel) else np.nan,
            "torsion_within_5pct": float((rel < 0.05).mean()) if len(rel) else np.nan,
            "eps_fc": float(fc.mean()), "eps_spearman": _spearman(q.epsilon, ref_eps)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threshold", type=float, default=0.2, help="contact distance, mm (default 0.2)")
    ap.add_argument("--all", action="store_true", help="keep grasps GraspIt! started in collision")
    ap.add_argument("--objects", default=",".join(OBJECTS))
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    golden = _dir("DDGC_BENCH_GRASPIT_GOLDEN", "graspit-golden", "box.json")
    meshes = _dir("DDGC_BENCH_GRASPIT_REF", "graspit-meshes", "meshes.json")
    rows = [compare(o, golden, meshes, model, a.threshold * 1e-3, a.all)
            for o in a.objects.split(",") for model in ("merged", "graspit")]
    log.info("contact threshold %.2f mm, %s grasps", a.threshold,
             "all" if a.all else "GraspIt!'s collision-free")
    log.info("%-9s %-8s %6s %9s %6s %12s %9s %6s %9s", "object", "model", "grasps", "link set",
             "count", "torsion err", "τ ≤ 5 %", "ε FC", "ε ρ")
    for r in rows:
        log.info("%-9s %-8s %6d %9.3f %6.3f %12.3f %9.3f %6.3f %9.3f", r["object"], r["model"],
                 r["grasps"], r["link_set"], r["count"], r["torsion_rel_median"],
                 r["torsion_within_5pct"], r["eps_fc"], r["eps_spearman"])
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
