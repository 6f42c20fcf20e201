"""Simulation of the hand on a scene.

Static: the GraspIt!-style autograsp (autograsp), the hand's surface points and their sphere trees
(hand_points), contacts between the closed hand and the object (contacts) and each contact's
soft-contact torsion limit (torsion). Dynamic: physical grasp execution in PyBullet (execution:
approach, close, lift, hold, shake; :func:`execute_grasp`).

It stands between the scenes and the metrics: it reads the distance fields of
:mod:`ddgc_bench.geometry.fields` and the hand of :mod:`ddgc_bench.hand`, and
:mod:`ddgc_bench.metrics` scores what the static part returns.

The execution names load on first use (``from ddgc_bench.sim import execute_grasp``), so that the
static modules do not import PyBullet.
"""

from ddgc_bench.lazy import lazy_getattr

#: the package's API, ``name -> submodule``, imported on first use
_API = {
    "DEFAULT_EXECUTION": "execution", "ExecutionConfig": "execution", "ExecutionResult": "execution",
    "FAILURES": "execution", "execute_grasp": "execution",
}

__all__ = sorted(_API)

__getattr__ = lazy_getattr(__name__, _API)
