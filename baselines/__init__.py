"""Baseline grasp planners shipped with ddgc-bench (GraspIt! simulated annealing); the learned
baseline Multi-FinGAN lives with DDGC in :mod:`ddgc_model`."""
