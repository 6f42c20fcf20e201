"""The two BH8-280 eigengrasps (``barrett_eigen.xml``; ``docs/reference/graspit-planner.md`` §1)
and the amplitude ↔ DOF map.

EG0 = (1, 0, 0, 0) (spread), EG1 = (0, 1, 1, 1)/√3 (all flexions), origin (1.13, 0.79, 0.79, 0.79)
rad, norm factors 1. ``dof = clamp(origin + Eᵀ a)``; ``a = (E Eᵀ)⁻¹ E (dof − origin)``.
Amplitude search range [−4, 4], max jump 2, reset value −4 (hand fully open).
"""

from __future__ import annotations

import numpy as np

from ddgc_bench.hand.model import BARRETT, HandModel

__all__ = ["EIGENGRASPS", "ORIGIN", "AMPLITUDE_RANGE", "AMPLITUDE_JUMP", "AMPLITUDE_RESET",
           "amplitudes_to_dofs", "dofs_to_amplitudes"]

_RAW = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 1.0, 1.0]])
#: ``(2, 4) float64`` unit-length eigengrasp vectors (rows).
EIGENGRASPS = _RAW / np.linalg.norm(_RAW, axis=1, keepdims=True)
#: ``(4,) float64`` eigengrasp origin, clamped to the DOF ranges (``checkOrigin``).
ORIGIN = np.clip(np.array([1.13, 0.79, 0.79, 0.79]), BARRETT.dof_lower, BARRETT.dof_upper)
AMPLITUDE_RANGE = (-4.0, 4.0)
AMPLITUDE_JUMP = 2.0  # range / 4
AMPLITUDE_RESET = -4.0


def amplitudes_to_dofs(amplitudes, hand: HandModel = BARRETT) -> np.ndarray:
    """Amplitudes ``(..., 2)`` -> DOFs ``(..., 4) float64`` (spread, f1, f2, f3), clamped to the DOF
    limits as GraspIt!'s ``checkSetDOFVals`` does."""
    a = np.asarray(amplitudes, dtype=np.float64)
    return np.clip(ORIGIN + a @ EIGENGRASPS, hand.dof_lower, hand.dof_upper)


def dofs_to_amplitudes(dofs) -> np.ndarray:
    """DOFs ``(..., 4)`` -> least-squares amplitudes ``(..., 2) float64``."""
    d = np.asarray(dofs, dtype=np.float64) - ORIGIN
    E = EIGENGRASPS
    return d @ E.T @ np.linalg.inv(E @ E.T).T
