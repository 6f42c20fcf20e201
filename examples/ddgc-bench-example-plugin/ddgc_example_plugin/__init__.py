"""An example ddgc-bench method plug-in (see README.md): :class:`.planner.TopDownPlanner`."""
