"""Data that travels: a dataset or a run written in other tools' formats (``ddgc-bench export``).

* :mod:`.graspit` — GraspIt! world files per scene (objects, table, the BH8-280 at a run's
  chosen grasps), with OFF meshes and body files in GraspIt!'s folder layout;
* :mod:`.acronym` — per-object grasp sets in the ACRONYM HDF5 layout, with the hand's DOFs;
* :mod:`.tables` — flat tables (CSV or Parquet) of a run's grasps and of a dataset's labels.

Every file is written atomically; nothing here changes what it reads. Column and key meanings
are documented in README.md, section "Exports".
"""
