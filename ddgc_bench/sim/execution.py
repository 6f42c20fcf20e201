"""Physical grasp execution in PyBullet: approach, close, lift, hold, shake.

One trial, :func:`execute_grasp`, builds the scene from nothing on this process's execution client
(``resetSimulation`` first, so a trial depends only on its inputs), then runs these phases at a fixed
time step (:class:`ExecutionConfig` holds every number, with units and why):

0. **Settle**: the table and the objects alone, stepped until every object rests (at most
   ``settle_time``): a stored scene may hold an object still rocking, and that motion is not the
   grasp's. Object motions below are measured from the poses after it.
1. **Pre-grasp**: the open hand (flexions 0, or the given ones with ``approach_flexion="given"``;
   the spread always the grasp's) is placed ``pregrasp_offset`` back along its approach axis
   (palm +z) from ``world_T_hand``. A hand that penetrates the table or an object there by more
   than ``approach_penetration`` fails at once (``"approach_collision"``).
2. **Approach**: the palm is moved in a straight line at ``approach_speed`` to ``world_T_hand``,
   driven by a fixed constraint to the world (no arm: a free-floating hand) whose target pose
   moves and whose force is limited to ``hand_max_force``. The approach fails
   (``"approach_collision"``) when the palm falls behind its target by more than
   ``approach_track_tolerance`` (something stops it), a hand link penetrates the table or an object
   by more than ``approach_penetration``, or an object the hand touched, the target included, has
   been pushed by more than ``approach_object_translation`` / ``approach_object_rotation``.
3. **Close**: the spread is held by a position servo; each flexion closes under a velocity-limited
   position servo towards its limit with a torque limit: the proximal joint at ``close_speed``
   (``proximal_torque``), the distal joint at 0.333333333 of it (``distal_torque``), the BH8-280's
   coupling (:mod:`ddgc_bench.hand.model`), up to the coupled limits (140° and 46.7°). Breakaway
   as :mod:`ddgc_bench.sim.autograsp` defines it (``docs/reference/barrett-bh8-280.md`` §10): a
   proximal link stopped by contact leaves its distal joint closing (the two servos are separate,
   so this happens by itself); a distal link that touches while its proximal joint still moves
   stops the proximal joint there (its servo then holds that angle). The fingers keep their torque
   for the rest of the trial: that is the grip. Closing ends when every flexion joint has been
   still for ``close_still_time`` (after ``close_min_time``), or after ``close_max_time``. The
   target touched then by fewer than two of the hand's four parts (the palm and the three
   fingers; one part alone cannot hold it) is ``"missed"``.
4. **Lift**: the palm is raised ``lift_height`` (0.20 m) straight up in world z at ``lift_speed``;
5. **Hold**: for ``hold_time``;
6. **Shake**: an external force of ``shake_acceleration`` × the target's mass pushes the target's
   centre of mass along +x, −x, +y, −y, +z, −z of the world in turn, ``shake_time`` each, while the
   hand holds still (the disturbance test of the DexGraspNet / BODex family of benchmarks; the
   magnitude and durations here are this module's own choice).

**Held** means the target's pose relative to the palm is within ``success_translation`` (2 cm)
and ``success_rotation`` (15°) of what it was at the end of closing; it is checked every
``check_every`` steps from the lift on, and the trial ends at the first check that fails: not held
during the lift or the hold is ``"slipped"``, during the shake ``"shaken_off"``; held to the end
is success. Every other object that moved (start to end of the trial) by more than
``disturbed_translation`` (1 cm) or ``disturbed_rotation`` (10°) is listed in ``disturbed``.

Physics choices: objects are single convex hulls of their meshes (as the scene settle uses, so a
settled scene stays at rest; a concave object, a mug or a bowl, is filled in: a finger cannot enter
its cavity), masses and inertias (principal axes) from the mesh's volume at ``density``; the table
is a static box, lowered by the hull margin as in the scene settle. The hand is the URDF of
:mod:`ddgc_bench.hand.urdf` with its link meshes as convex-hull collision shapes (PyBullet's
treatment of a mesh collision shape), GraspIt! masses and centres of gravity, no self-collision
(fingers and palm pass through each other, as in the static autograsp). Friction is Coulomb with
a cone; the combined coefficient of a contact is the product of the two bodies' coefficients
(Bullet's rule), so the bodies get coefficients whose products are the configured pairs
(:func:`body_frictions`).

Limitations: no arm (a free-floating hand, so nothing of an arm's reach or its collisions); one
convex hull per object; the BH8-280's worm-gear drive (which does not back-drive) is modelled by
servos with torque limits, so the fingers give way under a torque above their limit in either
direction; the torque figures are approximate (see :class:`ExecutionConfig`). Results are
deterministic: the same inputs give bit-identical results in any process (the ``seed`` is
recorded; the protocol draws nothing at random).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from collections.abc import Sequence

import numpy as np

from ddgc_bench.config import DEFAULT_QUALITY
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.se3 import check_rigid
from ddgc_bench.hand.model import BARRETT, check_dofs

__all__ = ["DEFAULT_EXECUTION", "FAILURES", "ExecutionConfig", "ExecutionResult", "body_frictions", "execute_grasp"]

log = logging.getLogger(__name__)

#: The failure kinds of :attr:`ExecutionResult.failure`, in the order the phases can produce them:
#: ``""`` success; ``"approach_collision"``: the hand hit something on its way to the grasp pose (or
#: started in collision); ``"missed"``: after closing fewer than two parts of the hand (palm,
#: finger 1, 2, 3) touch the target, so the hand did not close on it;
#: ``"slipped"``: the target was in the hand after closing but not held at the end of the lift or
#: of the hold; ``"shaken_off"``: held until the shake, lost during it.
FAILURES = ("", "approach_collision", "missed", "slipped", "shaken_off")

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class ExecutionConfig:
    """The numbers of the execution protocol (SI units: m, rad, s, kg, N, N·m).

    Objects and friction
        density: kg/m³ of every object (mass = density × mesh volume; inertia of the uniform
            solid). 500: a plastic-ish hollow household object; the same as the scene settle's
            (``SceneConfig.density``).
        mu_hand: hand–object friction coefficient; the harness's μ (``QualityConfig.mu`` = 1.0,
            GraspIt!'s rubber on wood), so execution and the ε metric assume the same friction
            (``ddgc-bench clear --friction MU`` sets both).
        mu_table: object–table friction. 0.64 = 0.8 × 0.8, what the scene settle's objects and
            table combine to, so a settled scene stays settled.
        mu_objects: object–object friction; 0.64 for the same reason. Hand–table friction
            follows from the three (Bullet multiplies per-body coefficients, see
            :func:`body_frictions`): ``mu_hand · mu_table / mu_objects`` = 1.0.
        table_size, table_thickness: the static table box (m), top face at ``table_height``;
            ``Table``'s defaults.

    The hand (BH8-280; torques approximate)
        proximal_torque: torque limit of each proximal flexion joint, 0.5 N·m: GraspIt!'s
            breakaway torque of the BH8-280's flexion DOFs (500 N·mm,
            ``docs/reference/barrett-bh8-280.md`` §2), above which the real hand's clutch lets the
            proximal link stop; a contact 5 cm from the joint then presses with 10 N.
        distal_torque: torque limit of each distal joint, 0.25 N·m: about 5 N at a fingertip
            contact 5 cm from the distal joint. An assumption of this module, of the order of a
            BH8-series fingertip force, not a sourced figure.
        spread_torque: torque limit of the two spread joints, 2.0 N·m (the real spread is
            worm-driven and does not give way under grasp forces; large enough that it holds).
        close_speed: proximal joint speed while closing, rad/s (the distal joint moves at
            0.333333333 of it, the coupling). 2.0 rad/s: the 140° stroke in 1.2 s (an assumed
            close time of about a second; not a sourced figure).
        servo_position_gain, servo_velocity_gain: PyBullet's position-servo gains (kp, kd) of all
            finger joints: velocity demand = kp · error / time_step, clamped to the joint's speed.
        hand_max_force: the force limit (N, and N·m for its rotation) of the constraint that
            moves the palm; it carries the hand's 2 kg and the object; past it the hand is stopped.

    Motion
        pregrasp_offset: the hand starts this far back along its approach axis (0.10 m).
        approach_speed: m/s along the approach (0.25 m/s: 0.4 s for 10 cm).
        approach_flexion: ``"open"`` (flexions 0 during the approach, as the evaluator's
            ``Closing.OPEN``) or ``"given"`` (the grasp's own flexions, closing from there).
        close_min_time, close_max_time: closing takes at least / at most this long (s).
        close_still_speed, close_still_time: closing ends early once every flexion joint has
            moved slower than ``close_still_speed`` (rad/s) for ``close_still_time`` (s).
        lift_height: 0.20 m straight up in world z; lift_speed: m/s (0.25: 0.8 s).
        hold_time: s, hand still after the lift.
        shake_acceleration: m/s²; the shake force on the target is this × its mass (4.905 =
            half of gravity) along each of ±x, ±y, ±z in turn; shake_time: s per direction.

    Outcome thresholds
        success_translation, success_rotation: the target is held while its pose relative to the
            palm stays within 2 cm and 15° of that at the end of closing.
        disturbed_translation, disturbed_rotation: a non-target object that moved more than
            1 cm or 10° between the start and the end of the trial is ``disturbed``.
        approach_track_tolerance: the palm more than 1 cm from its commanded approach path is
            stopped by a collision.
        approach_penetration: a hand–scene contact deeper than 3 mm during the approach (or at
            the pre-grasp pose) is a collision.
        approach_object_translation, approach_object_rotation: an object that the hand touched
            during the approach and that has moved more than 5 mm or 5° (since the settle) is a
            collision.
        contact_distance: a hand–target contact point at most this far apart (m; Bullet reports
            points within its contact margin) counts as touching (for ``"missed"``).

    Settle
        settle_time: before the hand is added the objects alone are stepped until all rest, at
            most this long (s): a stored scene may hold an object still rocking (the scene settle
            ends after 0.5 s whatever), and its motion is not the grasp's.
        rest_speed, rest_angular_speed: all objects slower than 2 mm/s and 0.02 rad/s rest (the
            scene settle's thresholds; checked every ``check_every`` steps).

    Simulation
        time_step: 1/240 s (PyBullet's default step; the scene settle's).
        solver_iterations: constraint solver iterations per step (PyBullet's default 50).
        check_every: steps between the checks of contacts and poses (breakaway, approach).
    """

    density: float = 500.0
    mu_hand: float = DEFAULT_QUALITY.mu
    mu_table: float = 0.64
    mu_objects: float = 0.64
    table_size: tuple[float, float] = (0.8, 0.8)
    table_thickness: float = 0.05

    proximal_torque: float = 0.5
    distal_torque: float = 0.25
    spread_torque: float = 2.0
    close_speed: float = 2.0
    servo_position_gain: float = 0.1
    servo_velocity_gain: float = 1.0
    hand_max_force: float = 200.0

    pregrasp_offset: float = 0.10
    approach_speed: float = 0.25
    approach_flexion: str = "open"
    close_min_time: float = 0.25
    close_max_time: float = 1.5
    close_still_speed: float = 0.05
    close_still_time: float = 0.1
    lift_height: float = 0.20
    lift_speed: float = 0.25
    hold_time: float = 0.5
    shake_acceleration: float = 4.905
    shake_time: float = 0.25

    success_translation: float = 0.02
    success_rotation: float = 15.0 * _DEG
    disturbed_translation: float = 0.01
    disturbed_rotation: float = 10.0 * _DEG
    approach_track_tolerance: float = 0.01
    approach_penetration: float = 0.003
    approach_object_translation: float = 0.005
    approach_object_rotation: float = 5.0 * _DEG
    contact_distance: float = 0.002

    settle_time: float = 0.5
    rest_speed: float = 2.0e-3
    rest_angular_speed: float = 2.0e-2

    time_step: float = 1.0 / 240.0
    solver_iterations: int = 50
    check_every: int = 4

    def __post_init__(self) -> None:
        object.__setattr__(self, "table_size", tuple(float(x) for x in self.table_size))
        positive = ("density", "mu_hand", "mu_objects", "table_thickness", "proximal_torque", "distal_torque",
                    "spread_torque", "close_speed", "hand_max_force", "approach_speed",
                    "close_max_time", "lift_speed", "success_translation", "success_rotation",
                    "time_step")
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputError(f"ExecutionConfig.{name}: must be > 0, got {getattr(self, name)}")
        nonneg = ("mu_table", "pregrasp_offset", "close_min_time", "lift_height",
                  "hold_time", "shake_acceleration", "shake_time", "close_still_time", "settle_time")
        for name in nonneg:
            if not getattr(self, name) >= 0:
                raise InputError(f"ExecutionConfig.{name}: must be >= 0, got {getattr(self, name)}")
        if self.approach_flexion not in ("open", "given"):
            raise InputError(f"ExecutionConfig.approach_flexion: 'open' or 'given', got "
                             f"{self.approach_flexion!r}")
        if self.solver_iterations < 1 or self.check_every < 1:
            raise InputError("ExecutionConfig.solver_iterations and check_every must be >= 1")

    def to_dict(self) -> dict:
        """JSON-able dict of every field (for provenance records)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


DEFAULT_EXECUTION = ExecutionConfig()


@dataclass
class ExecutionResult:
    """The outcome of one :func:`execute_grasp` trial (K objects in the scene).

    success: held after the shake; failure: one of :data:`FAILURES` (``""`` on success).
    phase: the last phase run: ``"pregrasp"``, ``"approach"``, ``"close"``, ``"lift"``,
        ``"hold"``, ``"shake"`` (a failure ends the trial in its phase).
    disturbed: indices of the non-target objects that moved more than the ``disturbed_*``
        thresholds between the start (after the settle) and the end of the trial.
    object_motion: ``(K, 2) float64`` per object, start (after the settle) to end: translation
        (m) of its frame origin (its centre of mass) and rotation angle (rad).
    settle_motion: ``(K, 2) float64`` the same from the given poses to the start: how far the
        stored scene was from rest (zeros for a scene at rest).
    final_world_T_object: ``(K, 4, 4) float64`` object poses at the end.
    final_dofs: ``(4,) float64`` (spread, f1, f2, f3) at the end; each flexion DOF is the lead of
        its finger, max(proximal, distal / 0.333333333), as the breakaway DOF of GraspIt!;
    final_joints: ``(8,) float64`` the joint values at the end (the model's joint order).
    target_lift: m the target's centre of mass rose from the start of the lift to its end (or
        to the check at which it was lost; 0 when the trial ended before the lift).
    target_offset: ``(2,)`` the target's pose relative to the palm at the end against that at the
        end of closing: translation (m), rotation (rad) (zeros before closing ends).
    close_contacts: hand links touching the target at the end of closing; close_parts: of the
        hand's four parts (palm, fingers 1-3), how many of them touch it then (``"missed"``
        below 2).
    end_contacts: hand links touching the target at the end of the trial.
    approach_detail: why the approach failed (``""`` otherwise), e.g. ``"object 2 pushed 0.0061 m, 3.1 deg"``.
    settle_steps: physics steps of the settle (included in sim_steps).
    sim_steps: physics steps taken; sim_time: s simulated; wall_s: s of wall-clock time.
    seed: the trial's seed (recorded; nothing is drawn at random).
    """

    success: bool
    failure: str
    phase: str
    disturbed: list[int]
    object_motion: np.ndarray
    settle_motion: np.ndarray
    final_world_T_object: np.ndarray
    final_dofs: np.ndarray
    final_joints: np.ndarray
    target_lift: float
    target_offset: np.ndarray
    close_contacts: int
    close_parts: int
    end_contacts: int
    approach_detail: str
    settle_steps: int
    sim_steps: int
    sim_time: float
    wall_s: float
    seed: int = 0

    def to_dict(self) -> dict:
        """JSON-able dict (arrays as nested lists of floats)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


def body_frictions(config: ExecutionConfig) -> tuple[float, float, float]:
    """Per-body friction coefficients ``(objects, hand, table)`` whose pairwise products (Bullet's
    combined friction) are ``mu_objects`` (object–object), ``mu_hand`` (hand–object) and
    ``mu_table`` (object–table); hand–table is then ``mu_hand · mu_table / mu_objects``."""
    a = math.sqrt(config.mu_objects)
    return a, config.mu_hand / a, config.mu_table / a


def _check_inputs(meshes, world_T_object, table_height, target, world_T_hand, dofs):
    W = check_rigid(world_T_object, "world_T_object")
    if W.ndim == 2:
        W = W[None]
    K = len(W)
    if len(meshes) != K:
        raise InputError(f"meshes: {len(meshes)} meshes for {K} object poses; pass one mesh per pose")
    if not (isinstance(target, (int, np.integer)) and 0 <= int(target) < K):
        raise InputError(f"target: expected an object index in [0, {K}), got {target!r}")
    H = check_rigid(world_T_hand, "world_T_hand")
    if H.shape != (4, 4):
        raise InputError(f"world_T_hand: expected one pose (4, 4), got {H.shape}")
    d = check_dofs(np.asarray(dofs, np.float64).reshape(1, -1), "dofs")[0]
    d = np.clip(d, BARRETT.dof_lower, BARRETT.dof_upper)
    if not math.isfinite(float(table_height)):
        raise InputError(f"table_height: expected a finite height in metres, got {table_height!r}")
    return W, int(target), H, d


def execute_grasp(meshes: Sequence, world_T_object, table_height: float, target: int, world_T_hand,
                  dofs, config: ExecutionConfig = DEFAULT_EXECUTION, seed: int = 0) -> ExecutionResult:
    """Execute one grasp physically (see the module docstring for the protocol).

    meshes: K ``trimesh.Trimesh``, each in its own object frame (origin at its centre of mass, as
    the scenes' canonical frames); world_T_object ``(K, 4, 4) float64``: their poses (a stored,
    settled scene); table_height: z of the table top (m); target: index of the object to grasp;
    world_T_hand ``(4, 4)``: the palm frame at the grasp (approach = palm +z); dofs ``(4,)``
    (spread, f1, f2, f3) rad: the spread is held throughout, the flexions are used only with
    ``config.approach_flexion="given"``; seed: recorded (the protocol is deterministic).
    Returns an :class:`ExecutionResult`. Every call starts from an empty world.
    """
    from ddgc_bench.sim._bullet_grasp import pose_change, run_trial

    W, target, H, d = _check_inputs(meshes, world_T_object, table_height, target, world_T_hand, dofs)
    t0 = time.perf_counter()
    out = run_trial(list(meshes), W, float(table_height), target, H, d, config, body_frictions(config))
    wall = time.perf_counter() - t0
    final = out["final_world_T_object"]
    motion = pose_change(out["start_world_T_object"], final)
    disturbed = [k for k in range(len(W)) if k != target and (
        motion[k, 0] > config.disturbed_translation or motion[k, 1] > config.disturbed_rotation)]
    failure = out["failure"]
    res = ExecutionResult(
        success=failure == "", failure=failure, phase=out["phase"], disturbed=disturbed,
        object_motion=motion, settle_motion=pose_change(W, out["start_world_T_object"]),
        final_world_T_object=final, final_dofs=out["final_dofs"],
        final_joints=out["final_joints"], target_lift=float(out["target_lift"]),
        target_offset=np.asarray(out["target_offset"], np.float64),
        close_contacts=int(out["close_contacts"]), close_parts=int(out["close_parts"]),
        end_contacts=int(out["end_contacts"]),
        approach_detail=out["approach_detail"], settle_steps=int(out["settle_steps"]), sim_steps=int(out["steps"]),
        sim_time=float(out["steps"] * config.time_step), wall_s=wall, seed=int(seed))
    log.debug("execute_grasp target %d: %s (%s) in %d steps, %.2f s", target,
              "success" if res.success else res.failure, res.phase, res.sim_steps, wall)
    return res
