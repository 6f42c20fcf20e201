"""The 16 GraspIt! virtual contacts of the BH8-280 (``virtual/all_16_contacts.xml``;
``docs/reference/barrett-bh8-280.md`` §9).

Each contact sits on one link: location and inward-facing normal in the link frame (metres), the
soft-finger torsion limit ``tau_max`` and the ellipsoid radius ``r`` of its 20-edge friction model,
``mu = 0.2``. ``tau_max`` and ``r`` are the file's values, unscaled. Order here (by our link
index): 4 palm, then 2 per finger link: c0 proximal, c0 distal, c1 proximal, c1 distal,
c2 proximal, c2 distal (each pair: nearer the joint first).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ddgc_bench.hand.kinematics import world_link_poses
from ddgc_bench.hand.model import BARRETT, HandModel

__all__ = ["VirtualContacts", "virtual_contacts", "pose_virtual_contacts", "NUM_VIRTUAL_CONTACTS"]

_MM = 1.0e-3
NUM_VIRTUAL_CONTACTS = 16
FRICTION_EDGES = 20
MU = 0.2

_PROX = dict(locs=((-15.86, 12.34, 0.0), (-43.14, 13.78, 0.0)), normal=(0.0459, 0.9989, 0.0), tau=1.6408, r=0.8539)
_DIST = dict(locs=((20.61, 10.73, -1.36), (45.74, 9.73, -1.36)), normal=(0.000087, 1.0, 0.0), tau=1.6886, r=0.8604)
_PALM = dict(
    locs=((20.0, -10.36, 0.0), (-20.0, -10.36, 0.0), (20.0, 9.64, 0.0), (-20.0, 9.64, 0.0)),
    normal=(0.0, 0.0, 1.0),
    tau=1.6398,
    r=0.8538,
)


@dataclass(frozen=True)
class VirtualContacts:
    """Struct of arrays for the K = 16 contacts.

    link: ``(K,) int64`` our link index; location: ``(K, 3) float64`` m, link frame;
    normal: ``(K, 3) float64`` unit, link frame; tau_max, r: ``(K,) float64``;
    finger, finger_link: ``(K,) int64`` GraspIt!'s (finger_number, link_number), palm = (-1, 0).
    """

    link: np.ndarray
    location: np.ndarray
    normal: np.ndarray
    tau_max: np.ndarray
    r: np.ndarray
    finger: np.ndarray
    finger_link: np.ndarray
    mu: float = MU
    friction_edges: int = FRICTION_EDGES


def virtual_contacts(hand: HandModel = BARRETT) -> VirtualContacts:
    """The 16 virtual contacts of the BH8-280 (see module docstring for the order)."""
    rows = []  # (link, finger, finger_link, loc, spec)
    for loc in _PALM["locs"]:
        rows.append((hand.palm_link, -1, 0, loc, _PALM))
    for li, link in enumerate(hand.links):
        if link.mesh not in ("proximal", "distal"):
            continue
        spec = _PROX if link.mesh == "proximal" else _DIST
        chain = hand.chains[link.chain]
        finger_link = chain.joints.index(link.joint)  # GraspIt! link_number within the chain
        for loc in spec["locs"]:
            rows.append((li, link.chain, finger_link, loc, spec))
    normals = np.array([s["normal"] for *_, s in rows], dtype=np.float64)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return VirtualContacts(
        link=np.array([r[0] for r in rows], dtype=np.int64),
        location=np.array([r[3] for r in rows], dtype=np.float64) * _MM,
        normal=normals,
        tau_max=np.array([s["tau"] for *_, s in rows], dtype=np.float64),
        r=np.array([s["r"] for *_, s in rows], dtype=np.float64),
        finger=np.array([r[1] for r in rows], dtype=np.int64),
        finger_link=np.array([r[2] for r in rows], dtype=np.int64),
    )


def pose_virtual_contacts(
    world_T_hand, dofs, hand: HandModel = BARRETT, contacts: VirtualContacts | None = None, validate: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Contacts in the world for a batch of hand poses.

    world_T_hand: ``(B, 4, 4)`` or ``(4, 4)``; dofs: ``(B, 4)``. Returns ``points (B, 16, 3)`` and
    unit ``normals (B, 16, 3)``, float64 (normals point out of the hand surface, toward an object).
    """
    vc = virtual_contacts(hand) if contacts is None else contacts
    T = world_link_poses(world_T_hand, dofs, hand, validate=validate)[:, vc.link]  # (B, K, 4, 4)
    pts = np.einsum("bkij,kj->bki", T[..., :3, :3], vc.location) + T[..., :3, 3]
    nrm = np.einsum("bkij,kj->bki", T[..., :3, :3], vc.normal)
    return pts, nrm
