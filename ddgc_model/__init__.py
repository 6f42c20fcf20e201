"""DDGC: the generative deep dexterous grasping model, as a trainable ddgc-bench method plug-in."""
