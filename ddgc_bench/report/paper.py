"""The paper's published figures, as constants, for the report to show beside our own.

Source: J. Lundell, F. Verdoja, V. Kyrki, "DDGC: Generative Deep Dexterous Grasping in Clutter",
IEEE Robotics and Automation Letters, 2021 (Table I, Table II, Fig. 4 and the text of Section
IV-A). The paper states neither the object set of Fig. 4 nor the friction
or cone model of its ε, so these figures are a reference, not a like-for-like comparison.
"""

from __future__ import annotations

CITATION = ('J. Lundell, F. Verdoja, V. Kyrki, "DDGC: Generative Deep Dexterous Grasping in '
            'Clutter", IEEE Robotics and Automation Letters, 2021')

#: our method names -> the paper's display names, in the paper's column order
PAPER_METHODS = {"graspit": "GraspIt!", "multifingan": "Multi-FinGAN", "ddgc": "DDGC"}
#: our object-set names, in the paper's column order
PAPER_SETS = ("egad-val", "kit", "egad-val+kit")
PAPER_SET_LABELS = {"egad-val": "EGAD! val", "kit": "KIT", "egad-val+kit": "EGAD! val + KIT"}

#: Table I rows (our record keys), with the paper's row titles
TABLE1_ROWS = {
    "top_k_epsilon": "Avg. ε-quality over 10 grasps ↑",
    "top_k_interpenetration_cm3": "Avg. interpenetration over 10 grasps (cm³) ↓",
    "time_n_timing_s": "Grasp sampling for 10 grasps (s) ↓",
}

#: rows shown under Table I that are not the paper's: the paper code's own "ε" (see BENCHMARK.md)
COMPAT_ROWS = {
    "top_k_paper_code": "Paper code's 'ε' over its 10 best (compatibility; not GraspIt!'s ε; ↑ as the code ranks)",
}

#: Table I: {method: {set: {row: value}}}
TABLE1 = {
    "graspit": {
        "egad-val": {"top_k_epsilon": 0.21, "top_k_interpenetration_cm3": 2.92, "time_n_timing_s": 44.09},
        "kit": {"top_k_epsilon": 0.20, "top_k_interpenetration_cm3": 4.76, "time_n_timing_s": 39.97},
        "egad-val+kit": {"top_k_epsilon": 0.20, "top_k_interpenetration_cm3": 3.63, "time_n_timing_s": 35.75},
    },
    "multifingan": {
        "egad-val": {"top_k_epsilon": 0.32, "top_k_interpenetration_cm3": 4.12, "time_n_timing_s": 9.10},
        "kit": {"top_k_epsilon": 0.38, "top_k_interpenetration_cm3": 5.92, "time_n_timing_s": 8.80},
        "egad-val+kit": {"top_k_epsilon": 0.35, "top_k_interpenetration_cm3": 5.05, "time_n_timing_s": 9.00},
    },
    "ddgc": {
        "egad-val": {"top_k_epsilon": 0.74, "top_k_interpenetration_cm3": 4.00, "time_n_timing_s": 9.60},
        "kit": {"top_k_epsilon": 0.73, "top_k_interpenetration_cm3": 3.30, "time_n_timing_s": 9.40},
        "egad-val+kit": {"top_k_epsilon": 0.72, "top_k_interpenetration_cm3": 3.64, "time_n_timing_s": 9.40},
    },
}

#: Table II (real robot, 7 scenes of 4 objects, budget of 8 grasps): no counterpart in simulation
TABLE2_ROWS = {
    "clearance_rate_pct": "Average clearance rate (%) ↑",
    "grasp_success_rate_pct": "Average grasp success rate (%) ↑",
    "time_n_timing_s": "Grasp sampling for 10 grasps (s) ↓",
}
TABLE2 = {
    "graspit": {"clearance_rate_pct": 60.71, "grasp_success_rate_pct": 32.72, "time_n_timing_s": 40.40},
    "multifingan": {"clearance_rate_pct": 57.15, "grasp_success_rate_pct": 34.90, "time_n_timing_s": 10.70},
    "ddgc": {"clearance_rate_pct": 71.43, "grasp_success_rate_pct": 40.00, "time_n_timing_s": 8.10},
}

#: Fig. 4a: ε-quality (avg. over the top 10) against the number of objects in the scene
FIG4A = {
    "graspit": {1: 0.39, 2: 0.19, 3: 0.13, 4: 0.10},
    "multifingan": {1: 0.34, 2: 0.35, 3: 0.37, 4: 0.35},
    "ddgc": {1: 0.73, 2: 0.72, 3: 0.72, 4: 0.72},
}

#: Fig. 4b: DDGC's finger-spread histogram, bins of 18° from 0° to 90°: the bar heights as printed
#: (the pgfplots coordinates of the LaTeX source, checked against it). The paper's axis reads
#: "fraction of grasps", but the five bars sum to 1.67 and the paper does not say what they are
#: relative to, so they are not a distribution over the bins and are never shown as one.
FIG4B = {"method": "ddgc", "bin_edges_deg": (0, 18, 36, 54, 72, 90),
         "bar_heights": (0.54, 0.34, 0.26, 0.20, 0.33)}
FIG4B_NOTE = ("bar heights as printed: the paper's axis reads 'fraction of grasps', but the "
              f"five bars sum to {sum(FIG4B['bar_heights']):.2f} and the paper does not say what "
              "they are relative to, so they are not a distribution; divided by their sum they "
              "show the shape only")


def fig4b_shape() -> tuple[float, ...]:
    """The paper's Fig. 4b bar heights divided by their sum: the shape of its histogram, on the
    scale of our fractions (what the paper's own fractions were is not known)."""
    total = sum(FIG4B["bar_heights"])
    return tuple(h / total for h in FIG4B["bar_heights"])

#: Section IV-A text: fraction of grasps below the table
BELOW_TABLE = {"multifingan": 0.2725, "ddgc": 0.0125}

#: the paper's run size (Section III-D / IV)
PAPER_SCENES_PER_SET = 400
PAPER_GRASPS_PER_TARGET = 100
PAPER_GRASPIT_STEPS = 75000


def as_dict() -> dict:
    """All the constants above, JSON-able (integer keys as strings)."""
    return {"citation": CITATION,
            "methods": PAPER_METHODS, "sets": list(PAPER_SETS), "table1_rows": TABLE1_ROWS,
            "table1": TABLE1, "table2_rows": TABLE2_ROWS, "table2": TABLE2,
            "fig4a": {m: {str(k): v for k, v in d.items()} for m, d in FIG4A.items()},
            "fig4b": {**FIG4B, "bin_edges_deg": list(FIG4B["bin_edges_deg"]),
                      "bar_heights": list(FIG4B["bar_heights"]), "note": FIG4B_NOTE},
            "below_table": BELOW_TABLE, "scenes_per_set": PAPER_SCENES_PER_SET,
            "grasps_per_target": PAPER_GRASPS_PER_TARGET, "graspit_steps": PAPER_GRASPIT_STEPS}
