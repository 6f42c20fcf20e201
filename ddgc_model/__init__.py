"""The learned grasp generators, as trainable ddgc-bench method plug-ins: DDGC
(:mod:`ddgc_model.method`, :func:`ddgc_model.config.ddgc_config`) and Multi-FinGAN
(:mod:`ddgc_model.multifingan`), two configurations of the same parts (encoder, generator and
critic, finger refinement, losses, training, checkpoints)."""
