"""The benchmark run: the harness that scores a method's grasps per target, and the resumable run loop."""
