"""Reader of GraspIt!'s own grasp results (the golden files of ``graspit-golden``), to compare with.

A golden file holds, for one object, what the real GraspIt! did from given pre-grasps and what its
simulated-annealing planner returned: every contact (point, inward normal, cof, per-contact soft
torsion) and the ``eps_L1`` / ``vol_L1`` it reported. This module turns one file into a struct of
arrays; it ships no data (the files are test data, never part of the package).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddgc_bench.errors import DataError


@dataclass(frozen=True)
class GraspItContactSets:
    """The contact sets of one object, G of them (pre-grasps after autoGrasp, then planner results).

    points, normals: lists of ``(n_i, 3) float64`` (object frame, metres; normals into the object);
    torsion: list of ``(n_i,) float64`` soft-contact torsion limits, metres;
    links: list of ``(n_i,)`` GraspIt! link names; eps, vol: ``(G,) float64`` as GraspIt! reported;
    repeatable: ``(G,) bool``, False where GraspIt! itself gave another torsion or force closure in
    a repeated process; from_planner: ``(G,) bool``; com ``(3,)``, max_radius, mu: the object's.
    """

    name: str
    points: list
    normals: list
    torsion: list
    links: list
    eps: np.ndarray
    vol: np.ndarray
    repeatable: np.ndarray
    from_planner: np.ndarray
    com: np.ndarray
    max_radius: float
    mu: float


def load_contact_sets(path: str | Path) -> GraspItContactSets:
    """Read one golden file (``<object>.json``); DataError naming it when it is not one."""
    path = Path(path)
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        recs = [(pg["autograsp"], pg.get("repeat_check") or {}, False) for pg in d["pregrasps"]]
        recs += [(top, {}, True) for run in d.get("simann", []) for top in run["top"]]
        contacts = [r[0]["contacts"] for r in recs]
        return GraspItContactSets(
            name=str(d["object"]),
            points=[np.array([c["p_obj_m"] for c in cs], dtype=np.float64).reshape(-1, 3)
                    for cs in contacts],
            normals=[np.array([c["n_obj"] for c in cs], dtype=np.float64).reshape(-1, 3)
                     for cs in contacts],
            torsion=[np.array([c["soft_torsion_edge_max_mm"] for c in cs], dtype=np.float64) / 1000.0
                     for cs in contacts],
            links=[np.array([c["hand_link"] for c in cs], dtype=object) for cs in contacts],
            eps=np.array([r[0]["eps_L1"] for r in recs], dtype=np.float64),
            vol=np.array([r[0]["vol_L1"] for r in recs], dtype=np.float64),
            repeatable=np.array([bool(rc.get("soft_torsion_identical", True))
                                 and not rc.get("force_closure_flips") for _, rc, _ in recs]),
            from_planner=np.array([p for _, _, p in recs]),
            com=np.asarray(d["cog_obj_m"], dtype=np.float64),
            max_radius=float(d["maxRadius_m"]), mu=float(d["cof_hand_object"]))
    except FileNotFoundError:
        raise DataError(f"{path}: no such GraspIt! golden file") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataError(f"{path}: not a GraspIt! golden file ({exc.__class__.__name__}: {exc}); "
                        "give one of graspit-golden/<object>.json") from None
