"""The PyBullet side of :func:`ddgc_bench.sim.execution.execute_grasp`: the world, the hand and the
phases of one trial (the protocol and its numbers are documented in :mod:`.execution`).

One DIRECT client per process, reset at the start of every trial; nothing of one trial survives
into the next. Bodies are added in a fixed order (table, objects in index order, hand) and every
query is made in a fixed order, so a trial is a function of its inputs alone.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import math
import os

import numpy as np

from ddgc_bench.geometry.se3 import invert_pose, make_pose, matrix_to_quat_xyzw
from ddgc_bench.hand.model import BARRETT
from ddgc_bench.hand.urdf import revolute_joint_name, urdf_path
from ddgc_bench.pybullet_client import _silence_c_output, p
from ddgc_bench.scenes.settle import HULL_MARGIN

log = logging.getLogger(__name__)

#: our joint order (hand/model.py): spread, proximal and distal joints by index
SPREAD_JOINTS = (0, 3)
PROXIMAL_JOINTS = (1, 4, 6)
DISTAL_JOINTS = (2, 5, 7)
#: the GraspIt! links of the proximal / distal joints (hand/model.py link order)
PROXIMAL_LINKS = (2, 5, 7)
DISTAL_LINKS = (3, 6, 8)
_DISTAL_RATIO = float(BARRETT.joints[DISTAL_JOINTS[0]].ratio)
_GRAVITY = 9.81
_SHAKE_DIRECTIONS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float64)

_CLIENTS: dict[int, int] = {}


def _client() -> int:
    """This process's execution client (created on first use; a forked child makes its own)."""
    pid = os.getpid()
    cid = _CLIENTS.get(pid)
    if cid is None:
        for k in [k for k in _CLIENTS if k != pid]:
            _CLIENTS.pop(k)  # inherited through fork: the parent's, not ours to use
        with _silence_c_output():
            cid = _CLIENTS[pid] = p.connect(p.DIRECT)
    return cid


@atexit.register
def _close_clients() -> None:
    cid = _CLIENTS.get(os.getpid())
    if cid is not None:
        with contextlib.suppress(Exception):
            p.disconnect(physicsClientId=cid)


def pose_change(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """``(K, 2)``: translation (m) and rotation angle (rad) from poses ``before`` to ``after``
    (both ``(K, 4, 4)``)."""
    t = np.linalg.norm(after[:, :3, 3] - before[:, :3, 3], axis=1)
    rel = np.einsum("kji,kjl->kil", before[:, :3, :3], after[:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return np.stack([t, np.arccos(cos)], axis=1)


def _pose(pos, quat) -> np.ndarray:
    """A PyBullet (position, quaternion) -> ``(4, 4)`` (PyBullet's own conversion: this runs
    every few steps, where the batched numpy one costs more than the physics)."""
    T = np.eye(4)
    T[:3, :3] = np.reshape(p.getMatrixFromQuaternion(quat), (3, 3))
    T[:3, 3] = pos
    return T


def _pq(T: np.ndarray) -> tuple[list[float], list[float]]:
    return T[:3, 3].tolist(), matrix_to_quat_xyzw(T[:3, :3])[0].tolist()


def _solid(mesh):
    """The mesh if it encloses a volume, else its convex hull: what mass and inertia come from."""
    return mesh if mesh.is_volume else mesh.convex_hull


class _Objects:
    """The scene's objects as dynamic bodies; poses read back in their own (mesh) frames."""

    def __init__(self, cid: int, meshes, W: np.ndarray, density: float, friction: float):
        self.cid = cid
        self.bodies: list[int] = []
        self.inertial_T_object: list[np.ndarray] = []
        self.masses: list[float] = []
        for mesh, T in zip(meshes, W):
            solid = _solid(mesh)
            volume = abs(float(solid.volume))
            com = np.asarray(solid.center_mass, np.float64)
            inertia = np.asarray(solid.moment_inertia, np.float64) / float(solid.density)  # per kg/m³
            vals, vecs = np.linalg.eigh(0.5 * (inertia + inertia.T))
            if np.linalg.det(vecs) < 0:
                vecs[:, 2] *= -1.0
            object_T_inertial = make_pose(vecs, com)
            mass = density * volume
            hull = np.asarray(mesh.convex_hull.vertices, np.float64)
            col = p.createCollisionShape(p.GEOM_MESH, vertices=hull.tolist(), physicsClientId=cid)
            pos, quat = _pq(T)
            body = p.createMultiBody(mass, col, -1, pos, quat, baseInertialFramePosition=com.tolist(),
                                     baseInertialFrameOrientation=matrix_to_quat_xyzw(vecs)[0].tolist(),
                                     physicsClientId=cid)
            diag = np.maximum(density * vals, 1e-9)
            p.changeDynamics(body, -1, lateralFriction=friction, localInertiaDiagonal=diag.tolist(),
                             physicsClientId=cid)
            self.bodies.append(body)
            self.inertial_T_object.append(invert_pose(object_T_inertial))
            self.masses.append(mass)

    def poses(self) -> np.ndarray:
        """``(K, 4, 4)`` world_T_object now."""
        out = np.empty((len(self.bodies), 4, 4))
        for k, b in enumerate(self.bodies):
            out[k] = _pose(*p.getBasePositionAndOrientation(b, physicsClientId=self.cid)) @ self.inertial_T_object[k]
        return out

    def pose(self, k: int) -> np.ndarray:
        return _pose(*p.getBasePositionAndOrientation(self.bodies[k], physicsClientId=self.cid)) @ self.inertial_T_object[k]

    def at_rest(self, speed: float, angular_speed: float) -> bool:
        for b in self.bodies:
            lin, ang = p.getBaseVelocity(b, physicsClientId=self.cid)
            if math.hypot(*lin) > speed or math.hypot(*ang) > angular_speed:
                return False
        return True

    def com(self, k: int) -> np.ndarray:
        return np.asarray(p.getBasePositionAndOrientation(self.bodies[k], physicsClientId=self.cid)[0])


class _Hand:
    """The BH8-280 from its URDF, a free base moved by a fixed constraint, servoed joints."""

    def __init__(self, cid: int, world_T_palm: np.ndarray, start_joints: np.ndarray, config, friction: float):
        self.cid, self.config = cid, config
        pos, quat = _pq(world_T_palm)
        with _silence_c_output():
            self.body = p.loadURDF(str(urdf_path()), pos, quat, useFixedBase=False,
                                   flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        names = {}
        links = {}
        for j in range(p.getNumJoints(self.body, physicsClientId=cid)):
            info = p.getJointInfo(self.body, j, physicsClientId=cid)
            names[info[1].decode()] = j
            links[info[12].decode()] = j
        self.joint_index = [names[revolute_joint_name(jt.name)] for jt in BARRETT.joints]
        #: bullet link index of each GraspIt! link (the palm is the base, -1)
        self.link_index = [-1 if l.joint < 0 else links[l.name] for l in BARRETT.links]
        self.link_of_bullet = {b: i for i, b in enumerate(self.link_index)}
        for li in range(-1, p.getNumJoints(self.body, physicsClientId=cid)):
            p.changeDynamics(self.body, li, lateralFriction=friction, physicsClientId=cid)
        for j, q in zip(self.joint_index, start_joints):
            p.resetJointState(self.body, j, float(q), 0.0, physicsClientId=cid)
        dyn = p.getDynamicsInfo(self.body, -1, physicsClientId=cid)
        self.inertial_T_palm = invert_pose(_pose(dyn[3], dyn[4]))
        ppos, pquat = _pq(self.inertial_T_palm)
        self.constraint = p.createConstraint(self.body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], ppos, pos,
                                             pquat, quat, physicsClientId=cid)
        self._quat = quat
        p.changeConstraint(self.constraint, pos, quat, maxForce=config.hand_max_force, physicsClientId=cid)
        self.torque = np.empty(8)
        self.torque[list(SPREAD_JOINTS)] = config.spread_torque
        self.torque[list(PROXIMAL_JOINTS)] = config.proximal_torque
        self.torque[list(DISTAL_JOINTS)] = config.distal_torque
        self.speed = np.empty(8)
        self.speed[list(SPREAD_JOINTS)] = config.close_speed
        self.speed[list(PROXIMAL_JOINTS)] = config.close_speed
        self.speed[list(DISTAL_JOINTS)] = config.close_speed * _DISTAL_RATIO
        self.hold(start_joints)

    def servo(self, j: int, target: float) -> None:
        """Joint ``j`` (our order) to ``target`` rad, at most its speed, with its torque limit."""
        c = self.config
        p.setJointMotorControl2(self.body, self.joint_index[j], p.POSITION_CONTROL, targetPosition=float(target),
                                force=float(self.torque[j]), positionGain=c.servo_position_gain,
                                velocityGain=c.servo_velocity_gain, maxVelocity=float(self.speed[j]),
                                physicsClientId=self.cid)

    def hold(self, joints: np.ndarray) -> None:
        for j in range(8):
            self.servo(j, joints[j])

    def move_to(self, world_T_palm: np.ndarray) -> None:
        """Set the constraint's target to the palm pose ``world_T_palm`` (4, 4)."""
        self._quat = _pq(world_T_palm)[1]
        self.move_palm_to(world_T_palm[:3, 3])

    def move_palm_to(self, position: np.ndarray) -> None:
        """Move the constraint's target to ``position`` (3,), the orientation kept."""
        p.changeConstraint(self.constraint, position.tolist(), self._quat, maxForce=self.config.hand_max_force,
                           physicsClientId=self.cid)

    def palm(self) -> np.ndarray:
        return _pose(*p.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)) @ self.inertial_T_palm

    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        states = p.getJointStates(self.body, self.joint_index, physicsClientId=self.cid)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def contacts(self, link: int | None = None, other: int | None = None) -> list:
        """Contact points of the hand (GraspIt! link ``link``, or any) with body ``other`` (or any)."""
        kw = {}
        if link is not None:
            kw["linkIndexA"] = self.link_index[link]
        if other is not None:
            kw["bodyB"] = other
        return [c for c in p.getContactPoints(bodyA=self.body, physicsClientId=self.cid, **kw) if c[2] != self.body]

    def touching(self, link: int | None, other: int | None, within: float) -> bool:
        return any(c[8] <= within for c in self.contacts(link, other))

    def links_touching(self, other: int, within: float) -> list[int]:
        """GraspIt! links (sorted) with a contact point on body ``other`` at most ``within`` apart."""
        return sorted({self.link_of_bullet[c[3]] for c in self.contacts(None, other) if c[8] <= within})


class _Trial:
    def __init__(self, meshes, W, table_height, target, H, dofs, config, frictions):
        self.c = config
        self.target, self.H = target, H
        f_obj, f_hand, f_table = frictions
        cid = self.cid = _client()
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0.0, 0.0, -_GRAVITY, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=config.time_step, numSubSteps=0,
                                    numSolverIterations=config.solver_iterations,
                                    deterministicOverlappingPairs=1, physicsClientId=cid)
        sx, sy = config.table_size
        th = config.table_thickness
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[sx / 2, sy / 2, th / 2],
                                     collisionFramePosition=[0.0, 0.0, -HULL_MARGIN], physicsClientId=cid)
        self.table = p.createMultiBody(0.0, col, -1, [0.0, 0.0, table_height - th / 2], physicsClientId=cid)
        p.changeDynamics(self.table, -1, lateralFriction=f_table, physicsClientId=cid)
        self.objects = _Objects(cid, meshes, W, config.density, f_obj)
        self.target_body = self.objects.bodies[target]
        self.steps = 0
        self.out = {"failure": "", "phase": "pregrasp", "target_lift": 0.0, "target_offset": [0.0, 0.0],
                    "close_contacts": 0, "close_parts": 0, "end_contacts": 0, "approach_detail": "",
                    "settle_steps": 0}
        self.settle()
        #: the poses the trial's motions are measured from: the scene after the settle
        self.W_start = self.objects.poses()
        start = np.zeros(8)
        start[list(SPREAD_JOINTS)] = dofs[0]
        if config.approach_flexion == "given":
            for f in range(3):
                start[PROXIMAL_JOINTS[f]] = dofs[1 + f]
                start[DISTAL_JOINTS[f]] = dofs[1 + f] * _DISTAL_RATIO
        self.start_joints = start
        self.approach_dir = H[:3, 2].copy()
        self.pregrasp = H.copy()
        self.pregrasp[:3, 3] -= config.pregrasp_offset * self.approach_dir
        self.hand = _Hand(cid, self.pregrasp, start, config, f_hand)
        self.touched: set[int] = set()  # objects the hand touched during the approach

    def step(self, force: np.ndarray | None = None) -> None:
        if force is not None:
            p.applyExternalForce(self.target_body, -1, force.tolist(), self.objects.com(self.target).tolist(),
                                 p.WORLD_FRAME, physicsClientId=self.cid)
        p.stepSimulation(physicsClientId=self.cid)
        self.steps += 1

    def n_steps(self, seconds: float) -> int:
        return max(1, int(math.ceil(seconds / self.c.time_step - 1e-9)))

    # ------------------------------------------------------------------ phases
    def settle(self) -> None:
        """The objects alone, until all rest or ``settle_time`` is spent (a stored scene may hold
        an object still rocking; the trial should not blame that on the hand)."""
        c = self.c
        n = round(c.settle_time / c.time_step)
        for i in range(1, n + 1):
            self.step()
            if i % c.check_every == 0 and self.objects.at_rest(c.rest_speed, c.rest_angular_speed):
                break
        self.out["settle_steps"] = self.steps

    def approach_problem(self, commanded: np.ndarray | None) -> str:
        c = self.c
        for ct in self.hand.contacts():
            if ct[8] < -c.approach_penetration:
                what = "the table" if ct[2] == self.table else f"object {self.objects.bodies.index(ct[2])}"
                return f"hand penetrates {what} by {-ct[8]:.4f} m"
            if ct[2] != self.table:
                self.touched.add(self.objects.bodies.index(ct[2]))
        if commanded is not None:
            lag = float(np.linalg.norm(self.hand.palm()[:3, 3] - commanded[:3, 3]))
            if lag > c.approach_track_tolerance:
                return f"palm {lag:.4f} m off its approach path"
        if self.touched:
            moved = pose_change(self.W_start, self.objects.poses())
            for k in sorted(self.touched):
                t, r = moved[k]
                if t > c.approach_object_translation or r > c.approach_object_rotation:
                    return f"object {k} pushed {t:.4f} m, {math.degrees(r):.1f} deg"
        return ""

    def approach(self) -> bool:
        c = self.c
        p.performCollisionDetection(physicsClientId=self.cid)
        problem = self.approach_problem(None)
        if not problem:
            self.out["phase"] = "approach"
            n = self.n_steps(c.pregrasp_offset / c.approach_speed) if c.pregrasp_offset > 0 else 0
            cmd = self.pregrasp.copy()
            for i in range(1, n + 1):
                cmd[:3, 3] = self.pregrasp[:3, 3] + (i / n) * c.pregrasp_offset * self.approach_dir
                self.hand.move_palm_to(cmd[:3, 3])
                self.step()
                if i % c.check_every == 0 or i == n:
                    problem = self.approach_problem(cmd)
                    if problem:
                        break
        if problem:
            self.out["failure"], self.out["approach_detail"] = "approach_collision", problem
            return False
        return True

    def close(self) -> bool:
        c, hand = self.c, self.hand
        self.out["phase"] = "close"
        upper = BARRETT.dof_upper
        for f in range(3):
            hand.servo(PROXIMAL_JOINTS[f], upper[1 + f])
            hand.servo(DISTAL_JOINTS[f], upper[1 + f] * _DISTAL_RATIO)
        prox_done = [False, False, False]
        flex = list(PROXIMAL_JOINTS + DISTAL_JOINTS)
        n_max = self.n_steps(c.close_max_time)
        n_min = self.n_steps(c.close_min_time) if c.close_min_time > 0 else 0
        still_needed = max(1, round(c.close_still_time / c.time_step))
        still = 0
        for i in range(1, n_max + 1):
            self.step()
            if i % c.check_every:
                continue
            q, qd = hand.joints()
            for f in range(3):
                if prox_done[f]:
                    continue
                if hand.touching(PROXIMAL_LINKS[f], None, c.contact_distance):
                    prox_done[f] = True  # stopped by its own contact: its servo keeps pressing
                elif hand.touching(DISTAL_LINKS[f], None, c.contact_distance):
                    prox_done[f] = True  # the distal touched first: the proximal stops there
                    hand.servo(PROXIMAL_JOINTS[f], q[PROXIMAL_JOINTS[f]])
            still = still + c.check_every if np.all(np.abs(qd[flex]) < c.close_still_speed) else 0
            if i >= n_min and still >= still_needed:
                break
        links = hand.links_touching(self.target_body, c.contact_distance)
        parts = {BARRETT.links[l].chain for l in links}  # -1 the palm, 0..2 the fingers
        self.out["close_contacts"], self.out["close_parts"] = len(links), len(parts)
        if len(parts) < 2:
            self.out["failure"] = "missed"
            return False
        self.ref = invert_pose(hand.palm()) @ self.objects.pose(self.target)
        return True

    def held(self) -> bool:
        rel = invert_pose(self.hand.palm()) @ self.objects.pose(self.target)
        off = pose_change(self.ref[None], rel[None])[0]
        self.out["target_offset"] = [float(off[0]), float(off[1])]
        return bool(off[0] <= self.c.success_translation and off[1] <= self.c.success_rotation)

    def lift_and_hold(self) -> bool:
        c = self.c
        self.out["phase"] = "lift"
        z0 = float(self.objects.com(self.target)[2])
        start = self.H.copy()  # the approach's last commanded pose
        n = self.n_steps(c.lift_height / c.lift_speed) if c.lift_height > 0 else 0
        cmd = start.copy()
        ok = True
        for i in range(1, n + 1):
            cmd[2, 3] = start[2, 3] + (i / n) * c.lift_height
            self.hand.move_palm_to(cmd[:3, 3])
            self.step()
            if (i % c.check_every == 0 or i == n) and not self.held():
                ok = False
                break
        self.out["target_lift"] = float(self.objects.com(self.target)[2]) - z0
        if ok:
            self.out["phase"] = "hold"
            n = self.n_steps(c.hold_time) if c.hold_time > 0 else 0
            for i in range(1, n + 1):
                self.step()
                if (i % c.check_every == 0 or i == n) and not self.held():
                    ok = False
                    break
        if not ok:
            self.out["failure"] = "slipped"
        return ok

    def shake(self) -> bool:
        c = self.c
        if c.shake_acceleration <= 0 or c.shake_time <= 0:
            return True
        self.out["phase"] = "shake"
        magnitude = c.shake_acceleration * self.objects.masses[self.target]
        n = self.n_steps(c.shake_time)
        for d in _SHAKE_DIRECTIONS:
            force = magnitude * d
            for i in range(1, n + 1):
                self.step(force)
                if (i % c.check_every == 0 or i == n) and not self.held():
                    self.out["failure"] = "shaken_off"
                    return False
        return True

    def run(self) -> dict:
        _ = self.approach() and self.close() and self.lift_and_hold() and self.shake()
        hand, c = self.hand, self.c
        if self.out["phase"] in ("lift", "hold", "shake"):
            self.out["end_contacts"] = len(hand.links_touching(self.target_body, c.contact_distance))
        elif self.out["phase"] == "close":
            self.out["end_contacts"] = self.out["close_contacts"]
        q, _ = hand.joints()
        dofs = np.empty(4)
        dofs[0] = 0.5 * (q[SPREAD_JOINTS[0]] + q[SPREAD_JOINTS[1]])
        for f in range(3):
            dofs[1 + f] = max(q[PROXIMAL_JOINTS[f]], q[DISTAL_JOINTS[f]] / _DISTAL_RATIO)
        self.out.update(start_world_T_object=self.W_start, final_world_T_object=self.objects.poses(),
                        final_dofs=dofs, final_joints=q, steps=self.steps)
        return self.out


def run_trial(meshes, W, table_height, target, H, dofs, config, frictions) -> dict:
    """Run one trial; returns the raw outcome dict that :func:`.execution.execute_grasp` packs."""
    return _Trial(meshes, W, table_height, target, H, dofs, config, frictions).run()
