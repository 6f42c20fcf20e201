"""Contacts between the posed hand and an object, through a signed-distance field of the object.

The distance fields themselves live in :mod:`ddgc_bench.geometry.fields`.

The contact threshold
---------------------
A hand surface point is **in contact** when its signed distance is below
``Tolerances.contact_distance`` = 0.2 mm (GraspIt!'s ``Contact::THRESHOLD``); points inside the
object (negative distance) count as well. The hand surfaces are stood in for by a lattice of points
(:mod:`ddgc_bench.sim.hand_points`) with spacing at most ``Tolerances.hand_point_spacing``
(1.5 mm) that contains every link-mesh vertex and samples every mesh edge. Because the link meshes
are polyhedral, the point of a link nearest to a flat part of an object is a mesh vertex (or lies
on a face or edge through one), so against flat or convex object regions the nearest lattice point
is the nearest surface point up to the sag between lattice points, ``(s/2)² / (2R)`` for an
object radius of curvature ``R`` (≤ 0.03 mm for ``R`` ≥ 10 mm): well inside the 0.1 mm band the
autograsp stops links in. The threshold is therefore kept at GraspIt!'s 0.2 mm; no larger effective
threshold is needed. What point sampling cannot see is a sharp object edge or corner pressed into
the middle of a link face between lattice points (at most about ``s/2`` deep); such contacts are
found when the corner reaches a lattice point.

Contact points and merging
--------------------------
For every hand point in contact, the contact is the point projected onto the object surface,
``p − d·n``, with the field's outward normal ``n``. Points of one link that fall in the same cubic
cell of size ``Tolerances.contact_merge_distance`` are merged into the one nearest the surface,
and at most ``Tolerances.max_contacts_per_link`` are kept per link by farthest-point selection
(:func:`merge_contacts`), so a flat pad pressed onto a face gives a few contacts at the extremes
of the patch rather than hundreds of nearly equal ones. This bounds the wrench count, and so the
cost of the 6-D hull of the epsilon quality. This is ``Tolerances.contact_model = "merged"``.

The GraspIt! contact model (default)
------------------------------------
GraspIt! takes its contacts from the collision engine's closest points: each link within the
contact threshold of the object gives **one** contact (on its 800 autograsp results on four
objects, never two on one link). ``Tolerances.contact_model = "graspit"`` does the same: of
the points of one link in contact, the one nearest the surface (smallest signed distance) is
the link's contact (:func:`graspit_contacts`). Against GraspIt!'s own results at GraspIt!'s
final hand poses it agrees better on which links touch and how many contacts there are
(``benchmarks/fidelity_contacts.py``).

Soft-contact torsion
--------------------
``Contacts.torsion (N,)`` is each contact's torsional semi-axis (m) of the soft 20-edge friction
ellipsoid, from the local curvature of object and hand (:mod:`ddgc_bench.sim.torsion`,
filled by :func:`contact_torsion`); NaN where not computed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ddgc_bench.config import DEFAULT_TOLERANCES
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.fields import DistanceField

__all__ = ["Contacts", "find_contacts", "merge_contacts", "make_contacts", "graspit_contacts",
           "select_contacts", "contact_torsion", "CONTACT_MODELS"]

#: the contact models of :attr:`ddgc_bench.config.Tolerances.contact_model`
CONTACT_MODELS = ("graspit", "merged")


@dataclass(frozen=True)
class Contacts:
    """Contacts of a batch of grasps, as a struct of arrays (N contacts in all).

    grasp ``(N,) int64``: grasp index in the batch; link ``(N,) int64``: hand link index
    (order of :data:`ddgc_bench.hand.BARRETT`); point ``(N, 3)``: contact on the object surface;
    normal ``(N, 3)``: the object's outward unit normal there (the force on the object is along
    ``−normal``); distance ``(N,)``: signed distance of the hand point; hand_point ``(N, 3)``;
    torsion ``(N,)``: soft-contact torsional semi-axis (m), NaN until :func:`contact_torsion`
    fills it. All in the frame of the points given (world, or object for canonical grasps).
    """

    grasp: np.ndarray
    link: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    distance: np.ndarray
    hand_point: np.ndarray
    torsion: np.ndarray | None = None

    def __post_init__(self):
        if self.torsion is None:
            object.__setattr__(self, "torsion", np.full(len(self.grasp), np.nan))

    _FIELDS = ("grasp", "link", "point", "normal", "distance", "hand_point", "torsion")

    def __len__(self) -> int:
        return len(self.grasp)

    @classmethod
    def empty(cls) -> "Contacts":
        z = np.zeros((0, 3))
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), z, z.copy(), np.zeros(0), z.copy())

    def select(self, mask) -> "Contacts":
        """The contacts where ``mask (N,) bool`` (or an index array) holds."""
        return Contacts(*(getattr(self, k)[mask] for k in self._FIELDS))

    def with_torsion(self, torsion) -> "Contacts":
        """The same contacts with ``torsion (N,)`` (m)."""
        t = np.asarray(torsion, dtype=np.float64).reshape(-1)
        if len(t) != len(self):
            raise InputError(f"torsion: expected {len(self)} values (one per contact), got {len(t)}")
        return Contacts(*(getattr(self, k) for k in self._FIELDS[:-1]), t)

    def counts(self, n_grasps: int) -> np.ndarray:
        """Contacts per grasp ``(n_grasps,) int64``."""
        return np.bincount(self.grasp, minlength=n_grasps)[:n_grasps]

    def link_flags(self, n_grasps: int, n_links: int = 9) -> np.ndarray:
        """``(n_grasps, n_links) bool``: which links have a contact."""
        out = np.zeros((n_grasps, n_links), bool)
        out[self.grasp, self.link] = True
        return out

    def padded(self, n_grasps: int, torsion: bool = False) -> tuple[np.ndarray, ...]:
        """Per-grasp padded arrays for :func:`ddgc_bench.metrics.quality.epsilon_batch`.

        Returns points ``(n_grasps, n_max, 3)``, **inward** normals ``(n_grasps, n_max, 3)``
        (``−normal``: the direction of the force on the object, epsilon's convention) and
        ``mask (n_grasps, n_max) bool``; with ``torsion`` also the torsion limits
        ``(n_grasps, n_max)`` (m; 1.0 in the padding).
        """
        counts = self.counts(n_grasps)
        n_max = max(int(counts.max(initial=0)), 1)
        order = np.argsort(self.grasp, kind="stable")
        g = self.grasp[order]
        starts = np.cumsum(counts) - counts
        slot = np.arange(len(g)) - starts[g]
        pts = np.zeros((n_grasps, n_max, 3))
        nrm = np.zeros((n_grasps, n_max, 3))
        nrm[..., 2] = 1.0
        mask = np.zeros((n_grasps, n_max), bool)
        pts[g, slot] = self.point[order]
        nrm[g, slot] = -self.normal[order]
        mask[g, slot] = True
        if not torsion:
            return pts, nrm, mask
        tau = np.ones((n_grasps, n_max))
        tau[g, slot] = self.torsion[order]
        return pts, nrm, mask, tau

    def to_dict(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in self._FIELDS}

    @staticmethod
    def concat(parts: Sequence["Contacts"], offsets: Sequence[int] | None = None) -> "Contacts":
        """Concatenate; ``offsets`` are added to each part's grasp indices."""
        if not parts:
            return Contacts.empty()
        offsets = [0] * len(parts) if offsets is None else list(offsets)
        return Contacts(
            np.concatenate([p.grasp + o for p, o in zip(parts, offsets)]),
            *(np.concatenate([getattr(p, k) for p in parts]) for k in Contacts._FIELDS[1:]))


def make_contacts(grasp, link, hand_points, distance, field: DistanceField) -> Contacts:
    """Contacts from hand points ``(N, 3)`` with their signed distances ``(N,)``: project onto the
    field's zero level along its normal."""
    hand_points = np.asarray(hand_points, dtype=np.float64).reshape(-1, 3)
    if len(hand_points) == 0:
        return Contacts.empty()
    n = field.normals(hand_points)
    pts = hand_points - np.asarray(distance)[:, None] * n
    return Contacts(np.asarray(grasp, np.int64), np.asarray(link, np.int64), pts, n,
                    np.asarray(distance, np.float64), hand_points)


def _group_argmax(groups: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Index of the largest ``score`` within each run of equal (sorted) ``groups``."""
    order = np.lexsort((-score, groups))
    g = groups[order]
    first = np.ones(len(g), bool)
    first[1:] = g[1:] != g[:-1]
    return order[first]


def merge_contacts(contacts: Contacts, cell: float = DEFAULT_TOLERANCES.contact_merge_distance,
                   max_per_link: int = DEFAULT_TOLERANCES.max_contacts_per_link) -> Contacts:
    """Thin out contacts per (grasp, link).

    First, of the contacts in one cubic cell of size ``cell`` (m; cells of a grid through the
    origin, contact points snapped to 1 nm before binning) the one nearest the surface
    (smallest |distance|) is kept; then at most ``max_per_link`` are kept per link by farthest
    point selection, starting from the one nearest the surface (so a patch keeps its extremes).
    ``cell <= 0`` skips the first stage, ``max_per_link <= 0`` the second.
    """
    if len(contacts) == 0:
        return contacts
    c = contacts
    if cell > 0:
        # integer nanometres: a contact exactly on a cell boundary (a box face at a round
        # coordinate) is binned the same way whatever its last-bit rounding
        key = np.floor_divide(np.round(c.point * 1e9).astype(np.int64), max(int(round(cell * 1e9)), 1))
        order = np.lexsort((np.abs(c.distance), key[:, 2], key[:, 1], key[:, 0], c.link, c.grasp))
        k = np.column_stack([c.grasp, c.link, key])[order]
        first = np.ones(len(order), bool)
        first[1:] = np.any(k[1:] != k[:-1], axis=1)
        c = c.select(np.sort(order[first]))
    if max_per_link > 0:
        gid = c.grasp * 64 + c.link
        order = np.argsort(gid, kind="stable")
        c = c.select(order)
        gid = gid[order]
        sizes = np.bincount(np.unique(gid, return_inverse=True)[1])
        if sizes.max(initial=0) > max_per_link:
            chosen = np.zeros(len(c), bool)
            chosen[_group_argmax(gid, -np.abs(c.distance))] = True
            dmin = np.full(len(c), np.inf)
            for _ in range(max_per_link - 1):
                last = np.flatnonzero(chosen)
                # distance of every contact to the chosen ones of its group (groups are small)
                g_of_last = gid[last]
                pos = np.searchsorted(g_of_last, gid)  # chosen sets are sorted by gid
                for off in range(max_per_link):
                    j = np.clip(pos + off, 0, len(last) - 1)
                    same = g_of_last[j] == gid
                    d = np.linalg.norm(c.point - c.point[last[j]], axis=1)
                    dmin = np.where(same, np.minimum(dmin, d), dmin)
                score = np.where(chosen, -1.0, dmin)
                pick = _group_argmax(gid, score)
                pick = pick[score[pick] > 0]
                chosen[pick] = True
            c = c.select(chosen)
    return c


def graspit_contacts(contacts: Contacts) -> Contacts:
    """GraspIt!'s contact set: per (grasp, link), the one contact nearest the surface (smallest
    signed distance; ties: the first). Returns :class:`Contacts` sorted by (grasp, link)."""
    if len(contacts) == 0:
        return contacts
    gid = contacts.grasp * 64 + contacts.link
    return contacts.select(np.sort(_group_argmax(gid, -contacts.distance)))


def select_contacts(contacts: Contacts, model: str = DEFAULT_TOLERANCES.contact_model,
                    merge_cell: float = DEFAULT_TOLERANCES.contact_merge_distance,
                    max_per_link: int = DEFAULT_TOLERANCES.max_contacts_per_link) -> Contacts:
    """The contacts of a contact model (``Tolerances.contact_model``) from all points in
    contact: ``"graspit"`` (:func:`graspit_contacts`) or ``"merged"`` (:func:`merge_contacts`
    with ``merge_cell`` and ``max_per_link``)."""
    if model == "graspit":
        return graspit_contacts(contacts)
    if model == "merged":
        return merge_contacts(contacts, merge_cell, max_per_link)
    from ddgc_bench.errors import unknown_name_error

    raise unknown_name_error("contact model", str(model), CONTACT_MODELS)


def contact_torsion(contacts: Contacts, object_mesh, frame_T_link, link_meshes,
                    tolerances=DEFAULT_TOLERANCES) -> Contacts:
    """Fill ``torsion`` of contacts from the local curvature of object and hand
    (:mod:`ddgc_bench.sim.torsion`).

    contacts: :class:`Contacts` in the frame of ``object_mesh`` (a ``trimesh.Trimesh``);
    frame_T_link: ``(B, L, 4, 4)`` the poses of the B grasps' links in that frame (the ones the
    contacts were found with); link_meshes: L link meshes (link frame), in link order.
    Returns the contacts with ``torsion (N,)`` (m).
    """
    from ddgc_bench.sim.torsion import contact_torsion_from_vertices

    if len(contacts) == 0:
        return contacts
    T = np.asarray(frame_T_link, dtype=np.float64)
    hv, hn = [], []
    for g, l in zip(contacts.grasp, contacts.link):
        m = link_meshes[int(l)]
        R, t = T[g, l, :3, :3], T[g, l, :3, 3]
        hv.append(np.asarray(m.vertices) @ R.T + t)
        hn.append(np.asarray(m.vertex_normals) @ R.T)
    tau = contact_torsion_from_vertices(contacts.point, contacts.normal, object_mesh.vertices,
                                        object_mesh.vertex_normals, contacts.hand_point, hv, hn,
                                        tolerances)
    return contacts.with_torsion(tau)


def find_contacts(
    link_points_world,
    link_index,
    field: DistanceField,
    threshold: float = DEFAULT_TOLERANCES.contact_distance,
    merge_cell: float = 0.0,
    max_per_link: int = 0,
) -> Contacts:
    """Hand points in contact with an object, vectorised over grasps.

    link_points_world: ``(B, P, 3)`` hand surface points per grasp (same frame as ``field``);
    link_index: ``(P,) int`` the link of each point; field: the object's :class:`DistanceField`;
    threshold: contact distance (m; default 0.2 mm, GraspIt!'s, see the module notes); points with
    signed distance ``< threshold`` (inside included) are contacts. ``merge_cell`` and
    ``max_per_link`` thin them out per link with :func:`merge_contacts` (default: all kept).
    Returns :class:`Contacts`.
    """
    pts = np.asarray(link_points_world, dtype=np.float64)
    if pts.ndim == 2:
        pts = pts[None]
    if pts.ndim != 3 or pts.shape[-1] != 3:
        raise InputError(f"link_points_world: expected shape (B, P, 3), got {pts.shape}")
    if not np.isfinite(pts).all():
        raise InputError("link_points_world: contains NaN or inf; pass finite points in metres")
    idx = np.asarray(link_index, dtype=np.int64).reshape(-1)
    if len(idx) != pts.shape[1]:
        raise InputError(f"link_index: expected {pts.shape[1]} entries (one per point), got {len(idx)}")
    if not (np.isfinite(threshold) and threshold >= 0):
        raise InputError(f"threshold: contact distance must be finite and >= 0 m, got {threshold}")
    B, P, _ = pts.shape
    flat = pts.reshape(-1, 3)
    sd = field.signed_distance(flat)
    hit = np.flatnonzero(sd < threshold)
    c = make_contacts(hit // P, idx[hit % P], flat[hit], sd[hit], field)
    return merge_contacts(c, merge_cell, max_per_link)
