"""Reader of GraspIt!'s own grasp results (the golden files of ``graspit-golden``), to compare with.

A golden file holds, for one object, what the real GraspIt! did from given pre-grasps and what its
simulated-annealing planner returned: every contact (point, inward normal, cof, per-contact soft
torsion) and the ``eps_L1`` / ``vol_L1`` it reported. This module turns one file into a struct of
arrays; it ships no data (the files are test data, never part of the package).
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddgc_bench.errors import DataError

#: GraspIt!'s BH8-280 body names -> our link index (order of :data:`ddgc_bench.hand.BARRETT`:
#: palm, c0 knuckle, proximal, distal, c1 knuckle, proximal, distal, c2 proximal, distal)
GRASPIT_LINK_INDEX = {"BarrettBH8_280Base": 0,
                      **{f"BarrettBH8_280_chain{c}_link{k}": 1 + 3 * c + k for c in (0, 1) for k in range(3)},
                      "BarrettBH8_280_chain2_link0": 7, "BarrettBH8_280_chain2_link1": 8}


def link_index(names) -> np.ndarray:
    """Our link indices ``(n,) int64`` of GraspIt! body names (DataError for an unknown one)."""
    try:
        return np.array([GRASPIT_LINK_INDEX[str(n)] for n in names], dtype=np.int64)
    except KeyError as exc:
        raise DataError(f"GraspIt! body {exc.args[0]!r} is not a BH8-280 link") from None


@dataclass(frozen=True)
class GraspItPregrasps:
    """GraspIt!'s 200 pre-grasps of one object and what its autoGrasp made of them.

    pose ``(G, 4, 4)`` palm in the object frame (metres); dofs ``(G, 4)`` given (spread, f1, f2,
    f3); prefree ``(G,) bool`` no collision at the given pose; dofs_post ``(G, 4)`` after
    autoGrasp; link_contact ``(G, 9) bool`` links with a contact; eps ``(G,)``; repeatable
    ``(G,) bool`` as in :class:`GraspItContactSets`.
    """

    name: str
    pose: np.ndarray
    dofs: np.ndarray
    prefree: np.ndarray
    dofs_post: np.ndarray
    link_contact: np.ndarray
    eps: np.ndarray
    repeatable: np.ndarray


def load_pregrasps(path: str | Path) -> GraspItPregrasps:
    """The pre-grasps of one golden file; DataError naming it when it is not one."""
    with _golden(path) as d:
        pg = d["pregrasps"]
        links = np.zeros((len(pg), 9), bool)
        for i, g in enumerate(pg):
            links[i, link_index(c["hand_link"] for c in g["autograsp"]["contacts"])] = True
        return GraspItPregrasps(
            name=str(d["object"]),
            pose=np.array([g["input"]["pose_obj"] for g in pg], dtype=np.float64),
            dofs=np.array([g["input"]["dofs"] for g in pg], dtype=np.float64),
            prefree=np.array([bool(g["prefree"]) for g in pg]),
            dofs_post=np.array([g["autograsp"]["dofs_post"] for g in pg], dtype=np.float64),
            link_contact=links,
            eps=np.array([g["autograsp"]["eps_L1"] for g in pg], dtype=np.float64),
            repeatable=_repeatable(g.get("repeat_check") or {} for g in pg))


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


@contextlib.contextmanager
def _golden(path: str | Path):
    """The parsed golden file ``path``; any missing or malformed part is one DataError naming it."""
    path = Path(path)
    try:
        yield json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{path}: no such GraspIt! golden file") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataError(f"{path}: not a GraspIt! golden file ({exc.__class__.__name__}: {exc}); "
                        "give one of graspit-golden/<object>.json") from None


def _repeatable(checks) -> np.ndarray:
    return np.array([bool(rc.get("soft_torsion_identical", True)) and not rc.get("force_closure_flips")
                     for rc in checks])


def load_contact_sets(path: str | Path) -> GraspItContactSets:
    """Read one golden file (``<object>.json``); DataError naming it when it is not one."""
    with _golden(path) as d:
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
            repeatable=_repeatable(rc for _, rc, _ in recs),
            from_planner=np.array([p for _, _, p in recs]),
            com=np.asarray(d["cog_obj_m"], dtype=np.float64),
            max_radius=float(d["maxRadius_m"]), mu=float(d["cof_hand_object"]))


def pregrasp_agreement(pregrasps: GraspItPregrasps, evaluation) -> dict:
    """How our evaluation of GraspIt!'s pre-grasps agrees with what GraspIt! did.

    evaluation: the :class:`~ddgc_bench.metrics.evaluator.GraspEvaluation` of ``pregrasps.pose``
    / ``pregrasps.dofs``. Returns the start-collision agreement (all pre-grasps); over those
    collision-free in both (``free_both``): force-closure agreement and counts, the contact-link-set
    agreement and the median |ΔDOF| of the flexions; Spearman ρ of ε where both are force closure.
    """
    from scipy.stats import spearmanr

    pg, ev = pregrasps, evaluation
    free = pg.prefree & ~ev.start_collision
    ours, theirs = ev.epsilon > 0, pg.eps > 0
    both = free & ours & theirs
    rho = float(spearmanr(ev.epsilon[both], pg.eps[both]).statistic) if both.sum() >= 3 else float("nan")
    return {"n": len(pg.eps), "start_agree": float(np.mean(pg.prefree == ~ev.start_collision)),
            "free_both": int(free.sum()), "fc_agree": float(np.mean(ours[free] == theirs[free])),
            "fc_ours": int(ours[free].sum()), "fc_graspit": int(theirs[free].sum()),
            "rho": rho, "both_fc": int(both.sum()),
            "links_agree": float(np.mean((ev.link_contact[free] == pg.link_contact[free]).all(axis=1))),
            "dof_error": float(np.median(np.abs(ev.dofs[free, 1:] - pg.dofs_post[free, 1:])))}
