"""GraspIt!-style static autograsp of the BH8-280, batched over many grasps (numpy).

From a hand pose and a spread, the three flexion DOFs close in steps of ``Tolerances.autograsp_step``
(0.01 rad, GraspIt!'s ``AUTO_GRASP_TIME_STEP``) with the spread fixed (its default velocity is 0),
following the ``docs/reference/barrett-bh8-280.md`` §10:

* per finger, the proximal joint follows the DOF (ratio 1) and the distal joint follows it at
  0.333333333; a step that makes a moving link penetrate the scene is refined by bisection of the
  step until the link is within ``(0, Tolerances.autograsp_bisect]`` (0.1 mm) of the surface;
* **breakaway**: a proximal link in contact (signed distance below ``Tolerances.contact_distance``,
  0.2 mm) stops the proximal joint, while the DOF keeps increasing and the distal joint keeps
  closing at 1/3; a distal link in contact stops the whole finger;
* a finger stops at its DOF limit (140°, about 245 steps) and the loop after
  ``Tolerances.autograsp_max_cycles`` (500) cycles;
* the table (:class:`~ddgc_bench.geometry.fields.PlaneField`) and other scene objects given as
  ``obstacles`` stop a link exactly like the target does; only target contacts are reported.

Differences from GraspIt!, on purpose: each finger bisects its own step (GraspIt! interpolates
all moving joints with one parameter; the end configuration is the same to within the bisection
tolerance); collisions between the fingers and with the palm are not checked (they matter only
for empty closures, which have no contacts). A grasp whose hand penetrates the scene at the start
pose (any link, signed distance < 0) is flagged ``start_collision`` and not closed.

Speed: each finger advances by as many whole steps as are provably free of contact (conservative
advancement): the moving points are at least ``d`` from the scene, every point moves at most
``v·Δθ`` for a bound ``v`` on its distance from the joint axes, and the field changes at most
``L`` per metre, so ``k = floor(d / (L·v·step))`` steps cannot create a contact. The result is the
same as stepping one step at a time (it can only differ where single steps would tunnel through a
feature thinner than one step's motion). Points far from the scene are culled by the sphere trees
of :mod:`ddgc_bench.sim.hand_points`. Where numba is there and the scene is the target's
:class:`~ddgc_bench.geometry.fields.RefinedGridField` alone (the canonical grasps) or a union of
planes and grids (a scene with obstacles and the table), the cycle loop and the start distances
run compiled (:mod:`ddgc_bench.sim.closing`), and on the target alone also the GraspIt!
contacts: the same decisions in the same order, the same numbers (link poses are composed in
another order, so distances differ by rounding, ~1e-15 m).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ddgc_bench.config import DEFAULT_TOLERANCES, Tolerances
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.fields import DistanceField, RefinedGridField, UnionField
from ddgc_bench.geometry.se3 import check_rigid
from ddgc_bench.hand.kinematics import forward_kinematics_joints
from ddgc_bench.hand.model import BARRETT, HandModel
from ddgc_bench.jit import AVAILABLE as JIT
from ddgc_bench.sim.contacts import Contacts, make_contacts, select_contacts
from ddgc_bench.sim.hand_points import HandPoints, hand_points

__all__ = ["AutograspResult", "autograsp", "check_spread", "hand_contacts", "link_min_distance",
           "PROXIMAL_LINKS", "DISTAL_LINKS"]

log = logging.getLogger(__name__)

PROXIMAL_JOINTS = np.array([1, 4, 6])
DISTAL_JOINTS = np.array([2, 5, 7])
PROXIMAL_LINKS = np.array([2, 5, 7])
DISTAL_LINKS = np.array([3, 6, 8])
_BISECT_ITERS = 40


@dataclass(frozen=True)
class AutograspResult:
    """Outcome of :func:`autograsp` for B grasps.

    dofs ``(B, 4)``: final DOFs (spread, f1, f2, f3); with breakaway the flexion DOF is ahead of
    the proximal joint, so the 8 joint values are **not** the coupling of these DOFs;
    joints ``(B, 8)``: the final joint values (authoritative);
    link_contact ``(B, 9) bool``: links with a contact on the target at the end;
    proximal_stopped ``(B, 3) bool``: the finger's proximal joint was stopped (breakaway);
    finger_stopped ``(B, 3) bool``: the finger stopped on contact (distal link, or the whole
    finger at the start), as opposed to reaching its joint limit;
    start_collision ``(B,) bool``: the hand penetrated the scene at the start pose;
    min_distance ``(B, 9)``: each link's smallest signed distance to the scene (target and
    obstacles) at the end, exact below 0.5 mm (see :mod:`~ddgc_bench.sim.hand_points`), a
    lower bound above;
    cycles ``(B,) int64``: autograsp cycles evaluated (at most ``autograsp_max_cycles``);
    contacts: target contacts of the final configuration (:class:`Contacts`, grasp = batch index).
    """

    dofs: np.ndarray
    joints: np.ndarray
    link_contact: np.ndarray
    proximal_stopped: np.ndarray
    finger_stopped: np.ndarray
    start_collision: np.ndarray
    min_distance: np.ndarray
    cycles: np.ndarray
    contacts: Contacts


def check_spread(spread, n: int, hand: HandModel = BARRETT) -> np.ndarray:
    """Validate the spread DOF: scalar or ``(n,)`` rad within its limits -> ``(n,) float64``."""
    try:
        s = np.asarray(spread, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("spread: expected a number or an array of shape (B,) in radians") from None
    if s.ndim == 0:
        s = np.full(n, float(s))
    if s.shape != (n,):
        raise InputError(f"spread: expected shape ({n},) to match world_T_hand, got {s.shape}")
    if not np.isfinite(s).all():
        raise InputError("spread: contains NaN or inf; pass finite spreads in radians")
    lo, hi = hand.dof_lower[0], hand.dof_upper[0]
    if ((s < lo - 1e-9) | (s > hi + 1e-9)).any():
        raise InputError(f"spread: values must lie in [{lo:g}, {hi:.6g}] rad")
    return np.clip(s, lo, hi)


def _start_flexion(start, n: int, upper: np.ndarray) -> np.ndarray:
    """Validate ``start_flexion`` (None, or ``(n, 3)`` rad within the DOF limits) -> ``(n, 3)``."""
    if start is None:
        return np.zeros((n, 3))
    f = np.asarray(start, dtype=np.float64)
    if f.shape != (n, 3):
        raise InputError(f"start_flexion: expected shape ({n}, 3) to match world_T_hand, got {f.shape}")
    if not np.isfinite(f).all():
        raise InputError("start_flexion: contains NaN or inf; pass finite flexions in radians")
    if ((f < -1e-9) | (f > upper + 1e-9)).any():
        raise InputError(f"start_flexion: values must lie in [0, {upper[0]:.6g}] rad")
    return np.clip(f, 0.0, upper)


def _joints(spread: np.ndarray, qp: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``(n,)`` spread, ``(n, 3)`` proximal and distal joint values -> ``(n, 8)`` joints."""
    j = np.empty((len(spread), 8))
    j[:, 0] = j[:, 3] = spread
    j[:, PROXIMAL_JOINTS] = qp
    j[:, DISTAL_JOINTS] = qd
    return j


def link_min_distance(world_T_link: np.ndarray, field: DistanceField, points: HandPoints,
                      band: float = 1e-3, links: Sequence[int] | None = None) -> np.ndarray:
    """Smallest signed distance of each link's points: ``world_T_link (B, L, 4, 4)`` ->
    ``(B, len(links))`` (exact below ``band``, a lower bound above)."""
    links = range(world_T_link.shape[1]) if links is None else links
    if _compiled(field):
        from ddgc_bench.sim import closing

        grid, bvh, union = _scene_arrays(field)
        out = []
        for l in links:
            tree = closing.tree_arrays(points.tree(l))
            T = world_T_link[:, l]
            rot, tr = np.ascontiguousarray(T[:, :3, :3]), np.ascontiguousarray(T[:, :3, 3])
            L = float(field.lipschitz)
            if type(field) is RefinedGridField:
                out.append(closing.tree_min_batch(rot, tr, tree, L, float(band), grid, bvh,
                                                  closing.Scratch(tree).arrays))
            else:
                out.append(closing.union_min_batch(rot, tr, tree, L, float(band), union,
                                                   closing.UnionScratch(tree, len(union[0][0])).arrays))
        return np.stack(out, axis=1) if out else np.zeros((len(world_T_link), 0))
    return np.stack([points.tree(l).query(world_T_link[:, l], field, band)[0] for l in links], axis=1)


def _compiled(field) -> bool:
    """Whether the compiled closing and queries of :mod:`ddgc_bench.sim.closing` apply: numba is
    there and the scene is one object's refined field (the canonical grasps' case) or a union
    the packed kernels evaluate (a scene: the target, the other objects posed in its frame and
    the table)."""
    return JIT and (type(field) is RefinedGridField
                    or (type(field) is UnionField and field._pack is not None))


def _scene_arrays(field) -> tuple:
    """:func:`ddgc_bench.sim.closing.scene_arrays` of a field that :func:`_compiled` accepts."""
    from ddgc_bench.sim import closing

    if type(field) is RefinedGridField:
        return closing.scene_arrays(refined=field)
    return closing.scene_arrays(pack=field._pack)


def hand_contacts(world_T_link: np.ndarray, field: DistanceField, points: HandPoints,
                  threshold: float = DEFAULT_TOLERANCES.contact_distance,
                  merge_cell: float = DEFAULT_TOLERANCES.contact_merge_distance,
                  max_per_link: int = DEFAULT_TOLERANCES.max_contacts_per_link,
                  model: str = DEFAULT_TOLERANCES.contact_model) -> Contacts:
    """Contacts of posed hands with ``field``: ``world_T_link (B, L, 4, 4)`` -> :class:`Contacts`
    (every lattice point with signed distance ``< threshold``, chosen per link by the contact
    ``model``, see :func:`~ddgc_bench.sim.contacts.select_contacts`)."""
    if model == "graspit" and type(field) is RefinedGridField and _compiled(field):
        # compiled on the target alone, where only each link's nearest point is refined
        return _graspit_contacts_compiled(world_T_link, field, points, threshold)
    parts = []
    for l in range(world_T_link.shape[1]):
        _, (ri, pts, d) = points.tree(l).query(world_T_link[:, l], field, threshold, collect_below=threshold)
        if len(ri):
            parts.append(make_contacts(ri, np.full(len(ri), l), pts, d, field))
    c = Contacts.concat(parts) if parts else Contacts.empty()
    if len(c):
        order = np.lexsort((c.link, c.grasp))
        c = c.select(order)
    return select_contacts(c, model, merge_cell, max_per_link)


def _graspit_contacts_compiled(world_T_link: np.ndarray, field, points: HandPoints,
                               threshold: float) -> Contacts:
    """:func:`hand_contacts` with the ``"graspit"`` model on a refined field, compiled: per
    (grasp, link) the point with the smallest signed distance below ``threshold`` (ties: the
    first in tree order), the one :func:`~ddgc_bench.sim.contacts.graspit_contacts` keeps of
    all the points in contact; the same contacts, in (grasp, link) order."""
    from ddgc_bench.sim import closing

    grid, bvh = closing.field_arrays(field)
    B = len(world_T_link)
    parts = []
    for l in range(world_T_link.shape[1]):
        tree = closing.tree_arrays(points.tree(l))
        T = world_T_link[:, l]
        point, dist = np.empty((B, 3)), np.empty(B)
        found = closing.tree_contacts(np.ascontiguousarray(T[:, :3, :3]), np.ascontiguousarray(T[:, :3, 3]),
                                      tree, float(field.lipschitz), float(threshold), float(threshold),
                                      grid, bvh, closing.Scratch(tree).arrays, point, dist)
        ri = np.flatnonzero(found)
        if len(ri):
            parts.append(make_contacts(ri, np.full(len(ri), l), point[ri], dist[ri], field))
    c = Contacts.concat(parts) if parts else Contacts.empty()
    return c.select(np.lexsort((c.link, c.grasp))) if len(c) else c


def _close_compiled(W, s, joints0, theta, qp, qd, prox_stop, done, stopped, dmin_p, dmin_d,
                    scene, pts: HandPoints, hand: HandModel, params: tuple) -> np.ndarray:
    """The cycle loop of :func:`autograsp` compiled (:func:`ddgc_bench.sim.closing.close_fingers`),
    in place on the ``(B, 3)`` state arrays; returns the cycles per grasp ``(B,) int64``."""
    from ddgc_bench.sim import closing

    B = len(W)
    links = forward_kinematics_joints(joints0, hand, validate=False)
    knuckles = np.empty((B, 3, 4, 4))
    for f, (jp, jd) in enumerate(zip(PROXIMAL_JOINTS, DISTAL_JOINTS)):
        if hand.joint_parent[jd] != jp:
            raise ValueError("autograsp: the compiled closing needs each distal joint to follow its proximal one")
        parent = hand.joint_parent[jp]
        base = hand.chain_bases[hand.joints[jp].chain] if parent < 0 else links[:, hand.joint_link[parent]]
        knuckles[:, f] = W @ base  # world_T_(frame the proximal joint turns in)
    grid, bvh, union = _scene_arrays(scene)
    prox = closing.tree_arrays(pts.trees[hand.links[PROXIMAL_LINKS[0]].mesh])
    dist = closing.tree_arrays(pts.trees[hand.links[DISTAL_LINKS[0]].mesh])
    iters = np.zeros((B, 3), np.int64)
    fingers = np.argwhere(~done).astype(np.int64)
    closing.close_fingers(knuckles, fingers, theta, qp, qd, prox_stop, done, stopped, dmin_p, dmin_d,
                          iters, PROXIMAL_JOINTS.astype(np.int64), DISTAL_JOINTS.astype(np.int64),
                          np.ascontiguousarray(hand.dh, dtype=np.float64),
                          np.ascontiguousarray(hand.dof_upper[1:4], dtype=np.float64), prox, dist,
                          grid, bvh, union, closing.scratch_arrays(prox, union),
                          closing.scratch_arrays(dist, union), params)
    return iters.max(axis=1)


class _Closer:
    """Evaluates moving finger links for (grasp, finger) requests."""

    def __init__(self, W, spread, field, pts: HandPoints, band, hand):
        self.W, self.spread, self.field, self.pts, self.band, self.hand = W, spread, field, pts, band, hand
        self.prox_tree = pts.trees[hand.links[PROXIMAL_LINKS[0]].mesh]
        self.dist_tree = pts.trees[hand.links[DISTAL_LINKS[0]].mesh]

    def evaluate(self, b, f, qp_all, qd_all, th, ps):
        """Min signed distances (proximal, distal) ``(n,)`` with finger f of grasp b at DOF ``th``
        (proximal joint held where ``ps``). qp_all/qd_all ``(n, 3)`` hold the other fingers."""
        n = len(b)
        qp = qp_all.copy()
        qd = qd_all.copy()
        rows = np.arange(n)
        qp[rows, f] = np.where(ps, qp_all[rows, f], th)
        qd[rows, f] = th * self.hand.joint_ratio[DISTAL_JOINTS[0]]
        links = forward_kinematics_joints(_joints(self.spread[b], qp, qd), self.hand, validate=False)
        Wb = self.W[b]
        Pd = Wb @ links[rows, DISTAL_LINKS[f]]
        md = self.dist_tree.query(Pd, self.field, self.band)[0]
        mp = np.full(n, np.inf)
        mv = ~ps
        if mv.any():
            Pp = Wb[mv] @ links[rows[mv], PROXIMAL_LINKS[f[mv]]]
            mp[mv] = self.prox_tree.query(Pp, self.field, self.band)[0]
        return mp, md


def autograsp(
    world_T_hand,
    spread,
    target: DistanceField,
    obstacles: Sequence[DistanceField] = (),
    *,
    points: HandPoints | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    merge_cell: float | None = None,
    hand: HandModel = BARRETT,
    start_flexion=None,
) -> AutograspResult:
    """Close the BH8-280 on ``target`` from many start poses at once (see the module notes).

    world_T_hand: ``(B, 4, 4)`` or ``(4, 4)`` poses of the palm frame in the frame of the fields;
    spread: scalar or ``(B,)`` rad (held fixed); target: the object's distance field (contacts are
    reported on it); obstacles: other fields that stop fingers (the table as ``PlaneField``, other
    objects as posed grids); points: hand point lattice (default :func:`hand_points` at
    ``tolerances.hand_point_spacing``); merge_cell: contact merging (default
    ``tolerances.contact_merge_distance``); start_flexion: ``(B, 3)`` flexion DOFs to start
    closing from (default 0, fully open; GraspIt! closes from the current posture), distal joints
    coupled at 1/3. Returns :class:`AutograspResult`.
    Raises :class:`InputError` for NaN or non-rigid poses, bad spreads or start flexions.
    """
    W = check_rigid(world_T_hand, "world_T_hand")
    if W.ndim == 2:
        W = W[None]
    B = W.shape[0]
    s = check_spread(spread, B, hand)
    pts = points if points is not None else hand_points(tolerances.hand_point_spacing, hand)
    scene = target if not obstacles else UnionField([target, *obstacles])
    thr, bis, step = tolerances.contact_distance, tolerances.autograsp_bisect, tolerances.autograsp_step
    band = max(5.0 * thr, 1e-3)
    L = float(scene.lipschitz)
    ratio = float(hand.joint_ratio[DISTAL_JOINTS[0]])
    upper = hand.dof_upper[1:4]

    theta = _start_flexion(start_flexion, B, upper)
    qp = theta.copy()
    qd = theta * ratio
    prox_stop = np.zeros((B, 3), bool)
    done = np.zeros((B, 3), bool)
    stopped = np.zeros((B, 3), bool)
    cycles = np.zeros(B, np.int64)

    start = W[:, None] @ forward_kinematics_joints(_joints(s, qp, qd), hand, validate=False)
    m0 = link_min_distance(start, scene, pts, band)
    start_collision = (m0 < 0).any(axis=1)
    dmin_p = m0[:, PROXIMAL_LINKS].copy()
    dmin_d = m0[:, DISTAL_LINKS].copy()
    done[start_collision] = True
    stopped[start_collision] = True
    prox_stop |= dmin_p < thr
    first = dmin_d < thr
    done |= first
    stopped |= first

    closer = _Closer(W, s, scene, pts, band, hand)
    v_prox = pts.speed_proximal
    v_full = pts.proximal_length + pts.speed_distal * (1.0 + ratio)
    v_break = pts.speed_distal * ratio
    if _compiled(scene):
        params = (L, float(band), float(thr), float(bis), float(step), ratio, float(v_prox),
                  float(v_full), float(v_break), int(tolerances.autograsp_max_cycles), _BISECT_ITERS)
        cycles = _close_compiled(W, s, _joints(s, qp, qd), theta, qp, qd, prox_stop, done, stopped,
                                 dmin_p, dmin_d, scene, pts, hand, params)
    for _ in range(0 if _compiled(scene) else int(tolerances.autograsp_max_cycles)):
        b, f = np.nonzero(~done)
        if len(b) == 0:
            break
        cycles += np.bincount(b, minlength=B) > 0
        th, ps = theta[b, f], prox_stop[b, f]
        safe = dmin_d[b, f] / (L * np.where(ps, v_break, v_full))
        safe = np.where(ps, safe, np.minimum(safe, dmin_p[b, f] / (L * v_prox)))
        k = np.maximum(np.floor(safe / step), 1.0)
        th1 = np.minimum(th + k * step, upper[f])
        mp, md = closer.evaluate(b, f, qp[b], qd[b], th1, ps)
        coll_p, coll_d = ~ps & (mp < 0), md < 0
        coll = coll_p | coll_d
        touch_p = np.zeros(len(b), bool)
        touch_d = np.zeros(len(b), bool)
        if coll.any():
            i = np.flatnonzero(coll)
            th_lo, mp_lo, md_lo, tp, td = self_bisect(
                closer, b[i], f[i], qp[b[i]], qd[b[i]], th[i], th1[i], ps[i],
                dmin_p[b[i], f[i]], dmin_d[b[i], f[i]], coll_p[i], coll_d[i], bis)
            th1[i], mp[i], md[i] = th_lo, mp_lo, md_lo
            touch_p[i], touch_d[i] = tp, td
        theta[b, f] = th1
        qp[b, f] = np.where(ps, qp[b, f], th1)
        qd[b, f] = th1 * ratio
        dmin_p[b, f] = np.where(ps, dmin_p[b, f], mp)
        dmin_d[b, f] = md
        contact_p = ~ps & ((mp < thr) | touch_p)
        contact_d = (md < thr) | touch_d
        prox_stop[b, f] |= contact_p
        stopped[b, f] |= contact_d
        done[b, f] |= contact_d | (th1 >= upper[f] - 1e-12)
    if (~done).any():
        log.debug("autograsp: %d fingers still moving after %d cycles", int((~done).sum()),
                  tolerances.autograsp_max_cycles)

    joints = _joints(s, qp, qd)
    final = W[:, None] @ forward_kinematics_joints(joints, hand, validate=False)
    mind = m0.copy()  # palm and knuckles do not move
    mind[:, PROXIMAL_LINKS] = dmin_p
    mind[:, DISTAL_LINKS] = dmin_d
    merge = tolerances.contact_merge_distance if merge_cell is None else merge_cell
    contacts = hand_contacts(final, target, pts, thr, merge, tolerances.max_contacts_per_link,
                             tolerances.contact_model)
    dofs = np.column_stack([s, theta])
    return AutograspResult(dofs, joints, contacts.link_flags(B, len(hand.links)), prox_stop,
                           stopped, start_collision, mind, cycles, contacts)


def self_bisect(closer, b, f, qp, qd, th0, th1, ps, mp0, md0, cp1, cd1, tol):
    """Bisect the last step of colliding fingers: the largest collision-free DOF between ``th0``
    (free) and ``th1`` (colliding) whose moving links are within ``(0, tol]`` of the scene.

    Returns DOF ``(n,)``, proximal/distal min distances there, and flags telling which link
    collided at the end of the final bracket when the bracket shrank to nothing before a link
    came within ``tol`` (a grazing contact: that link is treated as in contact).
    """
    n = len(b)
    lo, hi = np.zeros(n), np.ones(n)
    mp_lo, md_lo = mp0.copy(), md0.copy()
    hp, hd = cp1.copy(), cd1.copy()
    active = np.ones(n, bool)
    width = th1 - th0
    for _ in range(_BISECT_ITERS):
        i = np.flatnonzero(active)
        if len(i) == 0:
            break
        mid = 0.5 * (lo[i] + hi[i])
        mp, md = closer.evaluate(b[i], f[i], qp[i], qd[i], th0[i] + mid * width[i], ps[i])
        cp, cd = ~ps[i] & (mp < 0), md < 0
        c = cp | cd
        hi[i[c]] = mid[c]
        hp[i[c]], hd[i[c]] = cp[c], cd[c]
        free = ~c
        lo[i[free]] = mid[free]
        mp_lo[i[free]], md_lo[i[free]] = mp[free], md[free]
        near = free & (np.minimum(np.where(ps[i], np.inf, mp), md) <= tol)
        tiny = (hi[i] - lo[i]) * width[i] < 1e-9
        active[i[near | tiny]] = False
    close = np.minimum(np.where(ps, np.inf, mp_lo), md_lo) <= tol
    return th0 + lo * width, mp_lo, md_lo, hp & ~close, hd & ~close
