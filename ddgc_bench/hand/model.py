"""The Barrett BH8-280 hand as data: DOFs, joints (DH table), coupling, chain bases, links.

Follows GraspIt!'s ``models/robots/BarrettBH8_280/BarrettBH8_280.xml`` *as GraspIt! evaluates it*
(``docs/reference/barrett-bh8-280.md``): the proximal-joint offset written as ``d1-2.46`` is dropped by
GraspIt!'s parser, so the proximal offset used here is 0; the intended real-hand value −2.46° is
kept in :attr:`Joint.intended_offset` for reference only. Units are metres and radians.

Per joint: ``T = Rz(theta) · Tz(d) · Tx(a) · Rx(alpha)`` with ``theta = ratio·dof + offset``.
The joint *value* is ``ratio·dof`` (limits bound it, excluding the offset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ddgc_bench.errors import InputError

__all__ = [
    "Dof",
    "Joint",
    "Chain",
    "Link",
    "HandModel",
    "BARRETT",
    "load_hand",
    "dofs_to_joints",
    "clamp_dofs",
    "check_dofs",
    "check_joints",
    "NUM_DOFS",
    "NUM_JOINTS",
    "NUM_LINKS",
    "REAL_HAND_PROXIMAL_OFFSET",
]

_DEG = math.pi / 180.0
_MM = 1.0e-3
#: The proximal offset written in the XML (``d1-2.46``); GraspIt! drops it; recorded, unused.
REAL_HAND_PROXIMAL_OFFSET = -2.46 * _DEG
_DISTAL_RATIO = 0.333333333  # as written in the XML (not exactly 1/3)
_FLEX_MAX = 140.0 * _DEG  # 2.4435 rad


@dataclass(frozen=True)
class Dof:
    """A hand degree of freedom. Limits in rad; ``default_velocity`` per GraspIt! (autograsp direction)."""

    name: str
    lower: float
    upper: float
    default_velocity: float
    kind: str  # "rigid" (GraspIt! RigidDOF) or "breakaway" (BreakAwayDOF)


@dataclass(frozen=True)
class Joint:
    """A revolute joint with its DH parameters (m, rad); value = ratio × dof, theta = value + offset."""

    name: str
    chain: int
    dof: int
    ratio: float
    offset: float
    d: float
    a: float
    alpha: float
    lower: float  # joint-value limits (exclude offset)
    upper: float
    intended_offset: float  # the XML's intended value (differs only for proximal joints); unused


@dataclass(frozen=True)
class Chain:
    """A finger: base pose in the palm frame (row-major 4×4 tuple) and its joints (indices)."""

    name: str
    base: tuple[tuple[float, ...], ...]
    joints: tuple[int, ...]


@dataclass(frozen=True)
class Link:
    """A rigid link: mesh name (palm/knuckle/proximal/distal), the joint it follows (-1: palm)."""

    name: str
    mesh: str
    joint: int
    chain: int  # -1 for the palm
    mass: float  # kg
    cog: tuple[float, float, float]  # centre of gravity in the link frame, m


def _array_view(items: str, attr: str, doc: str, dtype=None) -> cached_property:
    """A :class:`HandModel` property computed once: ``np.array`` of ``attr`` of each of its
    ``items`` (``"dofs"``, ``"joints"``, ``"chains"``), with ``doc`` as its docstring."""

    def view(self) -> np.ndarray:
        return np.array([getattr(x, attr) for x in getattr(self, items)], dtype=dtype)

    view.__doc__ = doc
    return cached_property(view)


@dataclass(frozen=True)
class HandModel:
    """The whole hand. Joint order: [c0 spread, c0 prox, c0 dist, c1 spread, c1 prox, c1 dist,
    c2 prox, c2 dist]; link order: [palm, c0 knuckle, c0 proximal, c0 distal, c1 knuckle,
    c1 proximal, c1 distal, c2 proximal, c2 distal]."""

    name: str
    dofs: tuple[Dof, ...]
    joints: tuple[Joint, ...]
    chains: tuple[Chain, ...]
    links: tuple[Link, ...]
    approach_direction: tuple[float, float, float]  # in the palm frame
    palm_link: int = 0
    #: the name people know the hand by, for messages (``"BH8-280"``); ``name`` when empty
    label: str = ""

    # ---- array views (computed once) ----
    dof_lower = _array_view("dofs", "lower", "``(4,) float64`` DOF lower limits.")
    dof_upper = _array_view("dofs", "upper", "``(4,) float64`` DOF upper limits.")
    joint_lower = _array_view("joints", "lower", "``(8,) float64`` joint-value lower limits.")
    joint_upper = _array_view("joints", "upper", "``(8,) float64`` joint-value upper limits.")
    joint_dof = _array_view("joints", "dof", "``(8,) int64`` the DOF driving each joint.")
    joint_ratio = _array_view("joints", "ratio", "``(8,) float64`` coupling ratio of each joint.")
    chain_bases = _array_view("chains", "base", "``(3, 4, 4) float64`` palm_T_chainbase.", np.float64)

    @cached_property
    def dh(self) -> np.ndarray:
        """``(8, 4) float64`` columns (offset, d, a, alpha)."""
        return np.array([[j.offset, j.d, j.a, j.alpha] for j in self.joints])

    @cached_property
    def joint_parent(self) -> np.ndarray:
        """``(8,) int64`` previous joint in the same chain, -1 for the first joint of a chain."""
        parent = np.full(len(self.joints), -1)
        for c in self.chains:
            for prev, cur in zip(c.joints[:-1], c.joints[1:]):
                parent[cur] = prev
        return parent

    @cached_property
    def joint_link(self) -> np.ndarray:
        """``(8,) int64`` the link whose frame is the frame after each joint."""
        out = np.full(len(self.joints), -1)
        for i, link in enumerate(self.links):
            if link.joint >= 0:
                out[link.joint] = i
        return out

    @property
    def display_name(self) -> str:
        """The hand's name in messages: :attr:`label`, else :attr:`name`."""
        return self.label or self.name

    @property
    def n_dofs(self) -> int:
        """Number of DOFs (the width of every ``dofs`` array of this hand)."""
        return len(self.dofs)

    @property
    def dof_names(self) -> list[str]:
        """DOF names in order (for the BH8-280 ``spread, f1, f2, f3``)."""
        return [d.name for d in self.dofs]

    @property
    def link_names(self) -> list[str]:
        return [link.name for link in self.links]

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def approach(self) -> np.ndarray:
        """``(3,) float64`` approach direction in the palm frame (palm +z)."""
        return np.array(self.approach_direction, dtype=np.float64)


def _base(tx: float, ty: float, tz: float, rotations: list[tuple[str, float]]) -> tuple:
    """Translate, then post-multiply the listed axis rotations in order (GraspIt! getTransform)."""
    T = np.eye(4)
    T[:3, 3] = (tx * _MM, ty * _MM, tz * _MM)
    for axis, deg in rotations:
        c, s = math.cos(deg * _DEG), math.sin(deg * _DEG)
        R = {
            "x": [[1, 0, 0], [0, c, -s], [0, s, c]],
            "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]],
            "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]],
        }[axis]
        M = np.eye(4)
        M[:3, :3] = R
        T = T @ M
    T[np.abs(T) < 1e-15] = 0.0  # exact zeros for 90° multiples (tidy URDF, no -0.0 noise)
    return tuple(tuple(float(v) + 0.0 for v in row) for row in T)


def _build() -> HandModel:
    dofs = (
        Dof("spread", 0.0, math.pi, 0.0, "rigid"),
        Dof("f1", 0.0, _FLEX_MAX, 1.0, "breakaway"),
        Dof("f2", 0.0, _FLEX_MAX, 1.0, "breakaway"),
        Dof("f3", 0.0, _FLEX_MAX, 1.0, "breakaway"),
    )
    dist_off = 42.46 * _DEG
    J = Joint
    joints = (
        J("c0_spread", 0, 0, 1.0, 90 * _DEG, 0.0, 50 * _MM, -90 * _DEG, 0.0, math.pi, 90 * _DEG),
        J("c0_proximal", 0, 1, 1.0, 0.0, -0.8 * _MM, 70 * _MM, 0.0, 0.0, _FLEX_MAX, REAL_HAND_PROXIMAL_OFFSET),
        J("c0_distal", 0, 1, _DISTAL_RATIO, dist_off, 0.2 * _MM, 0.0, 0.0, 0.0, _FLEX_MAX, dist_off),
        J("c1_spread", 1, 0, 1.0, 90 * _DEG, 0.0, 50 * _MM, 90 * _DEG, 0.0, math.pi, 90 * _DEG),
        J("c1_proximal", 1, 2, 1.0, 0.0, -0.8 * _MM, 70 * _MM, 0.0, 0.0, _FLEX_MAX, REAL_HAND_PROXIMAL_OFFSET),
        J("c1_distal", 1, 2, _DISTAL_RATIO, dist_off, 0.2 * _MM, 0.0, 0.0, 0.0, _FLEX_MAX, dist_off),
        J("c2_proximal", 2, 3, 1.0, 0.0, 0.0, 70 * _MM, 0.0, 0.0, _FLEX_MAX, REAL_HAND_PROXIMAL_OFFSET),
        J("c2_distal", 2, 3, _DISTAL_RATIO, dist_off, 0.2 * _MM, 0.0, 0.0, 0.0, 144 * _DEG, dist_off),
    )
    chains = (
        Chain("c0", _base(25.0, 0.0, -3.32, [("y", 180.0)]), (0, 1, 2)),
        Chain("c1", _base(-25.0, 0.0, -3.32, []), (3, 4, 5)),
        Chain("c2", _base(0.8, -50.0, -3.05, [("y", -90.0), ("z", -90.0)]), (6, 7)),
    )
    # masses: GraspIt! grams -> kg; CoG mm -> m (link1's z CoG is ~0 in ``docs/reference/barrett-bh8-280.md``)
    palm_cog = (0.00336 * _MM, -3.736 * _MM, -47.83 * _MM)
    knuckle_cog = (-17.58 * _MM, -15.10 * _MM, 0.0)
    prox_cog = (-32.63 * _MM, -0.818 * _MM, 0.16 * _MM)
    dist_cog = (-35.44 * _MM, 1.823 * _MM, 0.514 * _MM)
    L = Link
    links = (
        L("palm", "palm", -1, -1, 1.0, palm_cog),
        L("c0_knuckle", "knuckle", 0, 0, 0.2, knuckle_cog),
        L("c0_proximal", "proximal", 1, 0, 0.1, prox_cog),
        L("c0_distal", "distal", 2, 0, 0.1, dist_cog),
        L("c1_knuckle", "knuckle", 3, 1, 0.2, knuckle_cog),
        L("c1_proximal", "proximal", 4, 1, 0.1, prox_cog),
        L("c1_distal", "distal", 5, 1, 0.1, dist_cog),
        L("c2_proximal", "proximal", 6, 2, 0.1, prox_cog),
        L("c2_distal", "distal", 7, 2, 0.1, dist_cog),
    )
    return HandModel("BarrettBH8_280", dofs, joints, chains, links, (0.0, 0.0, 1.0), label="BH8-280")


#: The BH8-280 as GraspIt! evaluates it (proximal offset dropped).
BARRETT: HandModel = _build()
NUM_DOFS = len(BARRETT.dofs)  # 4
NUM_JOINTS = len(BARRETT.joints)  # 8
NUM_LINKS = len(BARRETT.links)  # 9


def load_hand() -> HandModel:
    """Return the Barrett BH8-280 model (:data:`BARRETT`)."""
    return BARRETT


def _as_batch(x, name: str, width: int) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a numeric array of shape (B, {width})") from None
    if arr.ndim != 2 or arr.shape[1] != width:
        raise InputError(f"{name}: expected shape (B, {width}), got {arr.shape}")
    return arr


def check_dofs(dofs, name: str = "dofs", hand: HandModel = BARRETT, atol: float = 1e-6) -> np.ndarray:
    """Validate DOFs ``(B, 4)`` (spread, f1, f2, f3) rad; return them as float64 ``(B, 4)``.

    Raises :class:`InputError` naming ``name`` for a wrong shape, NaN/inf, or a value outside the
    DOF limits (by more than ``atol``).
    """
    arr = _as_batch(dofs, name, len(hand.dofs))
    return _check_range(arr, name, hand.dof_lower, hand.dof_upper, [d.name for d in hand.dofs], atol, "clamp_dofs")


def check_joints(joints, name: str = "joints", hand: HandModel = BARRETT, atol: float = 1e-6) -> np.ndarray:
    """Validate joint values ``(B, 8)`` rad against the joint-value limits; return float64 ``(B, 8)``."""
    arr = _as_batch(joints, name, len(hand.joints))
    return _check_range(arr, name, hand.joint_lower, hand.joint_upper, hand.joint_names, atol, None)


def _check_range(arr, name, lo, hi, labels, atol, fix) -> np.ndarray:
    finite = np.isfinite(arr)
    if not finite.all():
        b, k = np.argwhere(~finite)[0]
        raise InputError(f"{name}[{b}, {k}] ({labels[k]}) is {arr[b, k]}; pass finite values in radians")
    out = (arr < lo - atol) | (arr > hi + atol)
    if out.any():
        b, k = np.argwhere(out)[0]
        hint = f" (or clip with {fix})" if fix else ""
        raise InputError(
            f"{name}[{b}, {k}] ({labels[k]}) = {arr[b, k]:.6g} rad is outside "
            f"[{lo[k]:.6g}, {hi[k]:.6g}]; pass values within the limits{hint}"
        )
    return arr


def clamp_dofs(dofs, hand: HandModel = BARRETT) -> np.ndarray:
    """Clip DOFs ``(B, 4)`` to the DOF limits -> ``(B, 4) float64`` (NaN stays NaN)."""
    arr = np.asarray(dofs, dtype=np.float64)
    return np.clip(arr, hand.dof_lower, hand.dof_upper)


def dofs_to_joints(dofs, hand: HandModel = BARRETT, validate: bool = True) -> np.ndarray:
    """Apply the coupling: DOFs ``(B, 4)`` -> joint values ``(B, 8) float64``.

    proximal = dof, distal = 0.333333333·dof, both spread joints = spread DOF. Offsets are not
    included (they belong to the DH theta). ``validate`` runs :func:`check_dofs` first.
    """
    arr = check_dofs(dofs, "dofs", hand) if validate else np.asarray(dofs, dtype=np.float64)
    return arr[:, hand.joint_dof] * hand.joint_ratio
