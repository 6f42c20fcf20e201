"""Physics sanity of the PyBullet grasp execution (ddgc_bench.sim.execution).

Scenes are boxes on a table at z = 0; the hand comes straight down (palm facing down) onto a
5 x 5 x 10 cm box with the spread at 0, so that finger 3 (the thumb) opposes fingers 1 and 2
across the box's y faces. The palm mesh's front face is 11.9 mm in front of the palm origin; the
grasp pose leaves 4 mm between it and the box top.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ddgc_bench.errors import InputError
from ddgc_bench.sim import FAILURES, ExecutionConfig, ExecutionResult, execute_grasp

from ._poses import palm_down

BOX = (0.05, 0.05, 0.10)
PALM_FACE = 0.0119  # palm mesh: largest z (m) in the palm frame
GAP = 0.004
REPO = Path(__file__).resolve().parents[2]


def box_scene(boxes):
    """``boxes``: [(extents (3,), (x, y))] standing on the table -> (meshes, world_T_object)."""
    meshes = [trimesh.creation.box(extents=e) for e, _ in boxes]
    W = np.repeat(np.eye(4)[None], len(boxes), axis=0)
    for k, (e, (x, y)) in enumerate(boxes):
        W[k, :3, 3] = (x, y, e[2] / 2)
    return meshes, W


def top_grasp(height=BOX[2], dx=0.0, dy=0.0):
    """Palm down over the box centre, ``GAP`` above its top, shifted by (dx, dy)."""
    H = palm_down(height + PALM_FACE + GAP)
    H[:2, 3] += (dx, dy)
    return H


def comparable(res: ExecutionResult) -> dict:
    d = res.to_dict()
    d.pop("wall_s")
    return json.loads(json.dumps(d))


@pytest.fixture(scope="module")
def box_lift():
    meshes, W = box_scene([(BOX, (0.0, 0.0))])
    return execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0])


def test_two_opposing_fingers_lift_a_box(box_lift):
    r = box_lift
    assert r.success and r.failure == "" and r.phase == "shake"
    assert r.close_parts >= 2 and r.close_contacts >= 3
    # it went up with the hand: 20 cm lift, less a few mm of settling into the grasp
    assert 0.18 < r.target_lift <= 0.201
    assert r.final_world_T_object[0, 2, 3] > BOX[2] / 2 + 0.18
    assert r.target_offset[0] < 0.02 and r.target_offset[1] < math.radians(15)
    assert r.end_contacts >= 2
    # breakaway: a proximal link stopped on the box and its distal joint closed on past the coupling
    q = r.final_joints
    assert any(q[d] > q[p] * 0.333333333 + 0.05 for p, d in ((1, 2), (4, 5), (6, 7)))
    assert abs(r.final_dofs[0]) < 0.01  # the spread held
    assert r.disturbed == []
    assert r.sim_steps > 0 and r.sim_time == pytest.approx(r.sim_steps / 240.0)


def test_hand_5cm_off_the_object_misses():
    """5 cm along x: finger 2 (palm x = -25 mm) comes down on the box's edge at most, the thumb
    (palm x = 0.8 mm) and finger 1 beside it: at most one part of the hand touches the box."""
    meshes, W = box_scene([(BOX, (0.0, 0.0))])
    r = execute_grasp(meshes, W, 0.0, 0, top_grasp(dx=0.05), [0.0, 0.0, 0.0, 0.0])
    assert not r.success and r.failure == "missed" and r.phase == "close"
    assert r.close_parts <= 1
    assert r.target_lift == 0.0
    assert r.object_motion[0, 0] < 0.01  # the box stays on the table


def test_object_too_heavy_for_the_torque_limit_slips():
    """Torques cut to a tenth (0.05 N·m proximal, 0.025 N·m distal) and the box at 10,000 kg/m³
    (2.5 kg, 24.5 N). Friction must carry the weight: the fingers must press with at least
    m·g/μ = 24.5 N in all. The fingertips touch the box's side faces 5–10 cm below the proximal
    axes; crediting every joint with a lever arm of only 2 cm (an estimate, generous to the grip),
    the three fingers press with at most 3 × (0.05 + 0.025) / 0.02 = 11 N, less than half of
    what it takes: it must slip. With the default torques the same grasp holds a 0.5 kg box."""
    meshes, W = box_scene([(BOX, (0.0, 0.0))])
    cfg = ExecutionConfig(density=10000.0, proximal_torque=0.05, distal_torque=0.025)
    weight = cfg.density * np.prod(BOX) * 9.81
    most = 3 * (cfg.proximal_torque + cfg.distal_torque) / 0.02 * cfg.mu_hand
    assert most < weight / 2
    r = execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0], config=cfg)
    assert r.close_parts >= 2  # the hand did close on it ...
    assert not r.success and r.failure == "slipped" and r.phase == "lift"  # ... and lost it
    assert r.target_lift < 0.02  # it never went up with the hand
    assert r.target_offset[0] > cfg.success_translation
    light = execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0],
                          config=ExecutionConfig(density=2000.0))
    assert light.success  # 0.5 kg with the default torques


def test_a_weak_grip_lifts_the_box_and_loses_it_in_the_shake():
    """A tenth of the torque holds the 0.125 kg box against gravity (1.2 N) through the lift and
    the hold, not against the shake's extra half of its weight (it goes in the third direction,
    +y: across the fingers)."""
    meshes, W = box_scene([(BOX, (0.0, 0.0))])
    cfg = ExecutionConfig(proximal_torque=0.05, distal_torque=0.025)
    r = execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0], config=cfg)
    assert r.target_lift > 0.18
    assert not r.success and r.failure == "shaken_off" and r.phase == "shake"


_SUBPROCESS = """
import json, sys
sys.path.insert(0, {repo!r})
from tests.sim.test_execution import box_scene, top_grasp, comparable, BOX
from ddgc_bench.sim import execute_grasp
meshes, W = box_scene([(BOX, (0.0, 0.0)), (BOX, (0.0, 0.09))])
print(json.dumps(comparable(execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0], seed=3))))
"""


def test_same_inputs_same_result_here_and_in_a_fresh_process():
    meshes, W = box_scene([(BOX, (0.0, 0.0)), (BOX, (0.0, 0.09))])
    a = comparable(execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0], seed=3))
    other, Wo = box_scene([(BOX, (0.0, 0.0))])  # another trial in between must not matter
    execute_grasp(other, Wo, 0.0, 0, top_grasp(dx=0.05), [0.0, 0.0, 0.0, 0.0])
    b = comparable(execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0], seed=3))
    assert a == b
    code = _SUBPROCESS.format(repo=str(REPO))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == a
    assert a["sim_steps"] > 100  # a real trial, not an early exit


def test_approach_through_a_neighbour_is_a_collision():
    """A 15 cm tall box 3 cm beside the target, where the open thumb comes down (world +y)."""
    meshes, W = box_scene([(BOX, (0.0, 0.0)), ((0.05, 0.05, 0.15), (0.0, 0.13))])
    r = execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0])
    assert not r.success
    assert r.failure == "approach_collision" and r.phase == "approach", r.approach_detail
    assert r.approach_detail
    assert r.sim_steps < 0.10 / 0.25 * 240 + 1  # stopped on the way down


def test_a_neighbour_knocked_by_the_closing_fingers_is_disturbed():
    """A box of the target's height 4 cm away: the open thumb passes over it, then closes onto it."""
    meshes, W = box_scene([(BOX, (0.0, 0.0)), (BOX, (0.0, 0.09))])
    r = execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0])
    assert r.failure != "approach_collision"
    assert 1 in r.disturbed
    assert r.object_motion[1, 0] > 0.01 or r.object_motion[1, 1] > math.radians(10)


def test_result_is_json_and_failures_documented(box_lift):
    d = json.loads(json.dumps(box_lift.to_dict()))
    assert d["failure"] in FAILURES
    assert np.asarray(d["final_world_T_object"]).shape == (1, 4, 4)
    assert np.asarray(d["object_motion"]).shape == (1, 2)
    assert len(d["final_dofs"]) == 4 and len(d["final_joints"]) == 8
    assert json.loads(json.dumps(ExecutionConfig().to_dict()))["mu_hand"] == 1.0


def test_bad_inputs_are_named():
    meshes, W = box_scene([(BOX, (0.0, 0.0))])
    with pytest.raises(InputError, match="target"):
        execute_grasp(meshes, W, 0.0, 1, top_grasp(), [0, 0, 0, 0])
    with pytest.raises(InputError, match="meshes"):
        execute_grasp(meshes * 2, W, 0.0, 0, top_grasp(), [0, 0, 0, 0])
    with pytest.raises(InputError, match="dofs"):
        execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0, 3.0, 0, 0])
    with pytest.raises(InputError, match="approach_flexion"):
        ExecutionConfig(approach_flexion="closed")
    with pytest.raises(InputError, match="density"):
        ExecutionConfig(density=0.0)


def test_a_scene_not_at_rest_settles_before_the_hand_comes():
    """The box stored 5 mm above the table falls onto it before the approach: that motion is
    reported as settle_motion, not blamed on the hand, and the grasp still lifts it."""
    meshes, W = box_scene([(BOX, (0.0, 0.0))])
    W[0, 2, 3] += 0.005
    r = execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.0, 0.0, 0.0])
    assert r.settle_steps > 0
    assert r.settle_motion[0, 0] == pytest.approx(0.005, abs=0.001)
    assert r.success, r.failure


def test_closing_from_given_flexions():
    """``approach_flexion="given"``: the fingers approach half closed and close on from there."""
    meshes, W = box_scene([(BOX, (0.0, 0.0))])
    cfg = ExecutionConfig(approach_flexion="given")
    r = execute_grasp(meshes, W, 0.0, 0, top_grasp(), [0.0, 0.4, 0.4, 0.4], config=cfg)
    assert r.success, r.failure
    assert r.target_lift > 0.18
