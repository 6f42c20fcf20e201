"""Hand poses shared by the metric tests."""

import numpy as np


def palm_down(height, yaw=0.0):
    """``(4, 4)`` palm facing down (approach −z) at ``height``, rotated by ``yaw`` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    T[2, 3] = height
    return T
