"""GraspIt!'s simulated-annealing eigengrasp planner (``SimAnnPlanner``), re-implemented in numpy.

Reference: ``docs/reference/graspit-planner.md``. Modules: :mod:`.eigengrasps` (the two Barrett
eigengrasps), :mod:`.state` (the 8-D axis-angle search state), :mod:`.schedule` (annealing
parameter sets, VFSR temperatures, Ingber neighbours, acceptance), :mod:`.energy` (collision
legality and the contact / potential-quality energies, batched), :mod:`.planner` (many chains at
once, best lists) and :mod:`.method` (the ``graspit`` method plug-in).
"""

from .planner import PlanResult, PlannerConfig, plan

__all__ = ["PlanResult", "PlannerConfig", "plan"]
