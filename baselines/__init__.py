"""Baseline grasp planners shipped with ddgc-bench (GraspIt! simulated annealing, Multi-FinGAN)."""
