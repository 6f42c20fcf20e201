"""Static simulation of closing the hand on a scene: the GraspIt!-style autograsp (autograsp), the
hand's surface points and their sphere trees (hand_points), contacts between the closed hand and
the object (contacts) and each contact's soft-contact torsion limit (torsion).

It stands between the scenes and the metrics: it reads the distance fields of
:mod:`ddgc_bench.geometry.fields` and the hand of :mod:`ddgc_bench.hand`, and
:mod:`ddgc_bench.metrics` scores what it returns.
"""
