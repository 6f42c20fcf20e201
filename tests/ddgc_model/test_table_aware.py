"""Inference that respects the table (issue #16): the table-aware refinement, the lift of an open
hand under the table, and the rejection of colliding candidates with their replacement."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ddgc_bench.methods.conformance import tiny_scene_input
from ddgc_model.geometry import PosedHand
from ddgc_model.method import DDGCMethod
from ddgc_model.refinement import FingerRefinement


@pytest.fixture(scope="module")
def posed():
    return PosedHand(dtype=torch.float32)


@pytest.fixture(scope="module")
def scene():
    return tiny_scene_input()


def _down(z: float) -> torch.Tensor:
    """``(1, 4, 4)``: palm at height ``z`` approaching straight down (palm +z = world −z)."""
    T = torch.eye(4)[None].clone()
    T[0, :3, :3] = torch.tensor([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    T[0, 2, 3] = z
    return T


def test_refinement_stops_fingers_at_the_table_and_clamps_the_spread(posed):
    refine = FingerRefinement(posed, touch_distance=0.01, n_steps=24)
    T = _down(0.08)  # fingertips reach below z = 0 when fully closed
    far = torch.full((1, 1, 3), 1e3)
    spread = torch.tensor([4.0])  # above the 180° limit
    free, _ = refine(T, spread, far)
    on_table, touched = refine(T, spread, far, table_height=0.0)
    hi = float(posed.dof_upper[1])
    assert free[0, 1:].tolist() == pytest.approx([0.0] * 3)  # nothing to touch: stays open
    assert touched.all() and (on_table[0, 1:] > 0).all() and (on_table[0, 1:] < hi).all()
    assert float(on_table[0, 0]) == pytest.approx(float(posed.dof_upper[0]))
    lowest = posed.points(T, on_table, "surface")[..., 2].min()
    assert float(lowest) > 0.0  # the refined fingers stay above the table top


def test_lift_backs_an_open_hand_out_of_the_table(posed, scene):
    method = DDGCMethod()
    method._model()
    T = torch.cat([_down(0.02), _down(0.3), _down(-0.5)])  # through the table, clear, far under
    spread = torch.zeros(3)
    lifted, moved = method._lift(T, spread, scene.table_height)
    open_dofs = torch.zeros(3, 4)
    low = posed.points(lifted, open_dofs, "surface")[..., 2].amin(1) - scene.table_height
    assert moved.tolist() == [True, False, False]  # the last needs more than lift_max
    assert float(low[0]) >= 1e-3 and torch.equal(lifted[1], T[1]) and torch.equal(lifted[2], T[2])


def test_rejected_candidates_are_replaced_in_order(scene):
    method = DDGCMethod()
    method._model()
    target = np.asarray(scene.world_T_object)[scene.target, :3, 3]
    T = _down(float(target[2]) + 0.25).expand(6, 4, 4).clone()
    T[:, 0, 3], T[:, 1, 3] = float(target[0]), float(target[1])
    T[[0, 2], 2, 3] = scene.table_height - 0.05  # open hands through the table
    dofs = torch.zeros(6, 4)
    blocked = torch.tensor([False, False, False, True, False, False])
    keep, n_free = method._reject(T, dofs, blocked, torch.arange(6), scene, 3)
    assert n_free == 3 and keep.tolist() == [1, 4, 5]
    keep, n_free = method._reject(T, dofs, blocked, torch.arange(6), scene, 5)
    assert n_free == 3 and keep.tolist() == [1, 4, 5, 3, 0]  # then the fewest failed tests


@pytest.mark.parametrize("name", ["ddgc", "multifingan"])
def test_returned_hands_are_open_above_the_table_and_n_long(name, posed, scene):
    from ddgc_bench.methods.registry import load_method_class

    method = load_method_class(name)()
    out = method.sample(scene, 6, np.random.default_rng(0))
    assert len(out.world_T_hand) == 6 and out.closing == "open"
    assert (out.dofs[:, 1:] == 0).all()  # the harness closes from the open hand
    lo, hi = posed.dof_lower.numpy(), posed.dof_upper.numpy()
    assert ((out.dofs >= lo) & (out.dofs <= hi)).all()
    free = out.info["returned_free"]
    T = torch.as_tensor(out.world_T_hand[:free], dtype=torch.float32)
    low = posed.points(T, torch.as_tensor(out.dofs[:free], dtype=torch.float32), "surface")[..., 2]
    assert (low.amin(1) >= scene.table_height - 1e-3).all()
    legacy = load_method_class(name)(table_aware=False).sample(scene, 6, np.random.default_rng(0))
    assert legacy.closing == "from_dofs" and len(legacy.world_T_hand) == 6
