"""Grasp sets: the struct-of-arrays :class:`GraspSet`, canonical grasps per object, transfer into scenes."""

from ddgc_bench.grasps.grasp_set import GraspSet

__all__ = ["GraspSet"]
