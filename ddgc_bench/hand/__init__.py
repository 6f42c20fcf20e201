"""The Barrett BH8-280 hand: model data, numpy FK, URDF assets, virtual contacts, torch twin.

``TorchHand`` is imported lazily, so ``import ddgc_bench.hand`` does not import torch; it needs
the ``[learned]`` extra (torch, pytorch-kinematics), and without it is the one-line error naming it.
"""

from __future__ import annotations

from ddgc_bench.hand.kinematics import (
    forward_kinematics,
    forward_kinematics_joints,
    pose_link_points,
    posed_points,
    stack_link_points,
    world_link_poses,
)
from ddgc_bench.hand.model import (
    BARRETT,
    NUM_DOFS,
    NUM_JOINTS,
    NUM_LINKS,
    HandModel,
    check_dofs,
    check_joints,
    clamp_dofs,
    dofs_to_joints,
    load_hand,
)
from ddgc_bench.hand.urdf import urdf_path
from ddgc_bench.hand.virtual_contacts import pose_virtual_contacts, virtual_contacts

__all__ = [
    "BARRETT",
    "NUM_DOFS",
    "NUM_JOINTS",
    "NUM_LINKS",
    "HandModel",
    "TorchHand",
    "check_dofs",
    "check_joints",
    "clamp_dofs",
    "dofs_to_joints",
    "forward_kinematics",
    "forward_kinematics_joints",
    "load_hand",
    "pose_link_points",
    "pose_virtual_contacts",
    "posed_points",
    "stack_link_points",
    "urdf_path",
    "virtual_contacts",
    "world_link_poses",
]


def __getattr__(name: str):
    if name == "TorchHand":  # the [learned] extra: torch and pytorch-kinematics
        from ddgc_bench.extras import require

        require("learned", "ddgc_bench.hand.TorchHand")
        from ddgc_bench.hand.torch_fk import TorchHand

        return TorchHand
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
