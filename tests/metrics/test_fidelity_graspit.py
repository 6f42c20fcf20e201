"""GraspIt!'s 200 pre-grasps per object through the public evaluator, against what GraspIt! did.

Soft 20-edge contacts with curvature torsion and GraspIt!'s own qhull call (``--quality
graspit``), on GraspIt!'s own meshes. The goals of the fidelity issue are asserted; those not
reached yet are marked xfail with the measured figures (strict: a pass is reported, so the mark is
removed when they are met). BENCHMARK.md's fidelity section explains what limits them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ddgc_bench.config import QualityConfig
from ddgc_bench.metrics import evaluate_grasps
from ddgc_bench.metrics.graspit_reference import load_pregrasps, pregrasp_agreement

OBJECTS = ("mug", "cylinder", "box", "flask")


@pytest.fixture(scope="module")
def agreement(graspit_golden, graspit_ref):
    import trimesh

    from ddgc_bench.metrics.scene import object_geometry

    out = {}
    for name in OBJECTS:
        pg = load_pregrasps(graspit_golden / f"{name}.json")
        mesh = trimesh.load(graspit_ref / f"{name}.obj", force="mesh", process=False)
        mu = json.loads((graspit_golden / f"{name}.json").read_text())["cof_hand_object"]
        ev = evaluate_grasps(pg.pose, pg.dofs, object_geometry(mesh), closing="from_dofs",
                             quality=QualityConfig(mu=float(mu), cone="soft20", hull="graspit"))
        out[name] = pregrasp_agreement(pg, ev)
    return out


def test_start_collision_agrees_and_fingers_stop_where_graspit_stops_them(agreement):
    for name, f in agreement.items():
        assert f["start_agree"] >= 0.95, (name, f)
        assert f["dof_error"] < 0.03, (name, f)  # median |Δflexion| after closing, rad
        assert f["free_both"] > 100, (name, f)


@pytest.mark.xfail(strict=True, reason="goal not reached: force-closure agreement 60-78 % and rho "
                                       "0.67-0.85 with GraspIt!'s failing qhull (BENCHMARK.md)")
def test_force_closure_and_epsilon_rank_agree(agreement):
    for name, f in agreement.items():
        assert f["fc_agree"] >= 0.90, (name, f)
        assert f["rho"] >= 0.8 and np.isfinite(f["rho"]), (name, f)
