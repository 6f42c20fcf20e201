"""State legality (collisions as hard rejections) and the search energies, batched over states.

Everything is computed in the **target object's frame**: the hand pose there is the state's own
transform, so the obstacles (other objects, the table) are posed into that frame once per plan.

Geometry (:class:`SceneGeometry`): the target's SDF grid and every obstacle grid are stacked into
one trilinear evaluator that takes a grid index per query point; the table is a plane. Fields
that are not grids (or a ``TransformedField`` / ``UnionField`` of grids and ``PlaneField``) are
evaluated through the generic ``DistanceField`` protocol, which is correct but slower.
The search uses the plain trilinear grid values (a
:class:`~ddgc_bench.geometry.fields.RefinedGridField` is used without its exact near-surface
refinement): rounding of convex edges by up to about a third of a grid cell is accepted in the
search; the harness scores the final grasps with the exact fields.

Legality (:class:`HandCollider`): a state is illegal when any hand surface lattice point
(:func:`~ddgc_bench.sim.hand_points.hand_points`, default 3 mm spacing) has a negative signed
distance to the target, another object or the table. The points are culled hierarchically with
the sphere trees (link bounding spheres → tree levels → leaf points), with a bounding-sphere broad
phase per obstacle. Finger–finger and finger–palm collisions are not checked (GraspIt! checks
them; with the eigengrasp coupling they only occur for large spreads with closed fingers).

Energies (``docs/reference/graspit-planner.md`` §9; distances in **mm**, GraspIt!'s units, which
the schedule is tuned for):

* ``contact``: ``E = mean_i [dist_i + 50 (1 − c_i · n̂_i)]`` over the 16 virtual contacts, dist_i the
  distance to the target, n̂_i the unit vector to its closest point, c_i the contact normal;
* ``potential_quality``: every VC's 20-edge force set (μ = 0.2) scaled by
  ``sf = cos(3.14·dist/50) + 1`` (0 when ``c·n̂ < 0.7`` or dist > 50 mm); with ≥ 3 VCs at
  ``sf > 0.25``, ``E = −ε`` of the L1 hull of the **3-D forces** (origin strictly inside, else
  ε = −1, so E = 1); fewer than 3 active: E = 1;
* ``guided_potential_quality``: the potential-quality energy where it is ≤ 0, else the contact
  energy.

Force set reduction (exact): of a VC's 20 edges only the 8 at latitude 0° (unit tangential
directions) can be hull vertices in force space — the ±90° edges are the pure normal (the
octagon's centre) and the ±45° edges lie at tangential radius r ≤ 0.8604 < cos(22.5°), inside the
octagon — so the hull is built from 8 points per VC. A cheap necessary test (the support of the
force set is positive along 26 fixed directions) avoids qhull for most states that cannot be in
force closure.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial import ConvexHull

from ddgc_bench.errors import InputError
from ddgc_bench.geometry.fields import (GridDistanceField,
    PlaneField,
    TransformedField,
    UnionField,
    trilinear_blend)
from ddgc_bench.hand.kinematics import forward_kinematics
from ddgc_bench.hand.model import BARRETT
from ddgc_bench.hand.virtual_contacts import MU as VC_MU
from ddgc_bench.hand.virtual_contacts import virtual_contacts
from ddgc_bench.sim.hand_points import PointTree, hand_points

from .state import state_to_dofs, state_to_transform

__all__ = ["ENERGIES", "SceneGeometry", "HandCollider", "hand_collider", "Evaluator",
           "contact_energy", "potential_quality", "force_points"]

log = logging.getLogger(__name__)

ENERGIES = ("contact", "potential_quality", "guided_potential_quality")
_TO_MM = 1.0e3
_POTENTIAL_RANGE_MM = 50.0
_POTENTIAL_COS = 0.7
_ACTIVE_SF = 0.25
_OCTAGON = np.stack([np.cos(np.arange(8) * math.pi / 4), np.sin(np.arange(8) * math.pi / 4)], axis=1)


def _invert(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _grid_radius(g: GridDistanceField) -> tuple[np.ndarray, float]:
    """Bounding sphere (centre, radius) of a grid's zero level set, in the grid frame (conservative)."""
    axes = [g.origin[a] + g.spacing[a] * np.arange(g.shape[a]) for a in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    diag = float(np.linalg.norm(g.spacing))
    inside = g.values <= diag
    pts = np.column_stack([X[inside], Y[inside], Z[inside]])
    if len(pts) == 0:
        pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    return c, float(np.linalg.norm(pts - c, axis=1).max()) + diag


class SceneGeometry:
    """Target and obstacles in the target's frame (see the module notes).

    target_field: the target's field in its own frame; obstacle_field: a world-frame field (or
    ``None``); world_T_object ``(4, 4)``: the target's pose; world_T_reference ``(4, 4)``: the frame
    the search state is relative to (GraspIt!: the object's pose, the default). All queries take
    points in the reference frame.
    """

    def __init__(self, target_field, obstacle_field, world_T_object, world_T_reference=None):
        T = np.asarray(world_T_object, dtype=np.float64)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise InputError("world_T_object: expected one finite (4, 4) pose of the target")
        ref = T if world_T_reference is None else np.asarray(world_T_reference, dtype=np.float64)
        if ref.shape != (4, 4) or not np.isfinite(ref).all():
            raise InputError("world_T_reference: expected one finite (4, 4) pose")
        self.world_T_object = ref  # the frame of every query (name kept for the planner)
        self.object_T_world = _invert(ref)
        grids, poses, planes, generic = [], [], [], []
        if not isinstance(target_field, GridDistanceField):
            raise InputError("target_field: the planner needs the target's SDF grid "
                             "(a GridDistanceField / RefinedGridField, e.g. metrics.scene.object_field)")
        grids.append(target_field)
        poses.append(self.object_T_world @ T)
        for f, world_T_f in self._flatten(obstacle_field, np.eye(4)):
            if isinstance(f, GridDistanceField):
                grids.append(f)
                poses.append(self.object_T_world @ world_T_f)
            elif isinstance(f, PlaneField):
                # plane z = h in frame f -> n·p >= d in the object frame
                P = self.object_T_world @ world_T_f
                n = P[:3, 2]
                planes.append((n, float(n @ P[:3, 3] + f.height)))
            else:
                generic.append((f, self.object_T_world @ world_T_f))
        self.planes = planes
        self.generic = generic
        self._stack(grids, poses)

    @staticmethod
    def _flatten(field, pose):
        if field is None:
            return []
        if isinstance(field, UnionField):
            return [x for m in field.fields for x in SceneGeometry._flatten(m, pose)]
        if isinstance(field, TransformedField):
            return SceneGeometry._flatten(field.field, pose @ field.world_T_field)
        return [(field, pose)]

    def _stack(self, grids, poses) -> None:
        self.n_grids = len(grids)
        sizes = [g.values.size for g in grids]
        self._offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        self._values = np.concatenate([g.values.ravel() for g in grids])
        self._origin = np.stack([g.origin for g in grids])
        self._spacing = np.stack([g.spacing for g in grids])
        self._shape = np.stack([g.shape for g in grids]).astype(np.int64)
        self._hi = self._origin + self._spacing * (self._shape - 1)
        self._strides = np.stack([[s[1] * s[2], s[2], 1] for s in self._shape]).astype(np.int64)
        P = np.stack(poses)
        self._grid_T_obj = np.stack([_invert(p) for p in P])
        spheres = [_grid_radius(g) for g in grids]
        self.sphere_centre = np.stack([p[:3, :3] @ c + p[:3, 3] for p, (c, _) in zip(P, spheres)])
        self.sphere_radius = np.array([r for _, r in spheres])
        self._identity = np.array([np.allclose(p, np.eye(4)) for p in P])

    def grid_value(self, points: np.ndarray, gid: np.ndarray, gradient: bool = False):
        """Trilinear values of grid ``gid (n,)`` at object-frame ``points (n, 3)`` -> ``(n,)``
        (and the object-frame gradient ``(n, 3)`` when ``gradient``)."""
        if self._identity.all():
            p = points
        else:
            A = self._grid_T_obj[gid]
            p = np.einsum("nij,nj->ni", A[:, :3, :3], points) + A[:, :3, 3]
        o, sp, hi = self._origin[gid], self._spacing[gid], self._hi[gid]
        q = np.minimum(np.maximum(p, o), hi)
        f = (q - o) / sp
        i0 = np.minimum(f.astype(np.int64), self._shape[gid] - 2)
        t = f - i0
        st = self._strides[gid]
        base = np.einsum("ij,ij->i", i0, st) + self._offset[gid]
        sx, sy, sz = st[:, 0], st[:, 1], st[:, 2]
        v = self._values
        c000, c001, c010, c011 = v[base], v[base + sz], v[base + sy], v[base + sy + sz]
        b1 = base + sx
        c100, c101, c110, c111 = v[b1], v[b1 + sz], v[b1 + sy], v[b1 + sy + sz]
        tx, ty = t[:, 0], t[:, 1]
        inner, (c00, c01, c10, c11, c0, c1) = trilinear_blend(
            (c000, c001, c010, c011, c100, c101, c110, c111), t)
        d = p - q
        out_d = np.sqrt(np.einsum("ij,ij->i", d, d))
        val = inner + out_d
        if not gradient:
            return val
        g = np.empty_like(p)
        g[:, 0] = c1 - c0
        g[:, 1] = (c01 - c00) * (1 - tx) + (c11 - c10) * tx
        e0 = (c001 - c000) * (1 - ty) + (c011 - c010) * ty
        e1 = (c101 - c100) * (1 - ty) + (c111 - c110) * ty
        g[:, 2] = e0 * (1 - tx) + e1 * tx
        g /= sp
        outside = out_d > 0
        if outside.any():
            u = d[outside] / out_d[outside, None]
            g[outside] = np.where(d[outside] != 0, 0.0, g[outside]) + u
        if not self._identity.all():
            g = np.einsum("nji,nj->ni", A[:, :3, :3], g)  # back to the object frame
        return val, g

    def target(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Target signed distance ``(n,)`` m and outward unit normals ``(n, 3)`` at ``points (n, 3)``."""
        v, g = self.grid_value(points, np.zeros(len(points), np.int64), gradient=True)
        n = np.linalg.norm(g, axis=1, keepdims=True)
        return v, g / np.where(n > 1e-12, n, 1.0)

    def classify(self, centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Spheres (object frame) ``centres (n, 3)``, ``radii (n,)`` -> ``free (n,) bool`` (certainly
        clear of every obstacle and the target) and ``inside (n,) bool`` (centre deeper than the
        radius in a grid or below a plane: every point of the sphere penetrates)."""
        free = np.ones(len(centres), bool)
        inside = np.zeros(len(centres), bool)
        d = np.linalg.norm(centres[:, None, :] - self.sphere_centre[None], axis=-1)
        near = d - radii[:, None] < self.sphere_radius[None]
        e, g = np.nonzero(near)
        if len(e):
            val = self.grid_value(centres[e], g)
            free[e[val < radii[e]]] = False
            inside[e[val < -radii[e]]] = True
        for n, off in self.planes:
            h = centres @ n - off
            free &= h >= radii
            inside |= h < -radii
        for f, T in self.generic:
            w = centres @ _invert(T)[:3, :3].T + _invert(T)[:3, 3]
            free &= f.signed_distance(w) >= radii * float(f.lipschitz)
        return free, inside

    def penetrating(self, points: np.ndarray) -> np.ndarray:
        """``points (n, m, 3)`` (object frame) -> ``(n,) bool``: any point inside the scene."""
        n, m, _ = points.shape
        flat = points.reshape(-1, 3)
        hit = np.zeros(n * m, bool)
        c = points.mean(axis=1)
        r = np.linalg.norm(points - c[:, None], axis=-1).max(axis=1)
        d = np.linalg.norm(c[:, None, :] - self.sphere_centre[None], axis=-1)
        e, g = np.nonzero(d - r[:, None] < self.sphere_radius[None])
        if len(e):
            idx = (e[:, None] * m + np.arange(m)).ravel()
            val = self.grid_value(flat[idx], np.repeat(g, m))
            hit[idx[val < 0]] = True
        for nrm, off in self.planes:
            hit |= flat @ nrm - off < 0
        for f, T in self.generic:
            inv = _invert(T)
            hit |= f.signed_distance(flat @ inv[:3, :3].T + inv[:3, 3]) < 0
        return hit.reshape(n, m).any(axis=1)


@dataclass(frozen=True)
class HandCollider:
    """Flattened sphere-tree stages of the 9 links (see the module notes).

    stage_centre[s] ``(N_s, 3)`` / stage_radius[s] ``(N_s,)``: link-frame nodes of stage s;
    stage_link[s] ``(N_s,)`` their link; child_start[s], child_count[s] ``(N_s,)`` into stage s+1
    (the last stage's children are the rows of ``points (N_leaf, m, 3)``, leaf blocks padded
    by repeating points, of link ``leaf_link (N_leaf,)``; ``leaf_count (N_leaf,)`` real points
    per block, the first ones; ``leaf_centre (N_leaf, 3)`` / ``leaf_radius (N_leaf,)`` the
    blocks' bounding spheres, classified like the tree nodes before their points are tested).
    """

    stage_centre: tuple
    stage_radius: tuple
    stage_link: tuple
    child_start: tuple
    child_count: tuple
    points: np.ndarray
    leaf_link: np.ndarray
    leaf_count: np.ndarray
    leaf_centre: np.ndarray
    leaf_radius: np.ndarray

    def collides(self, object_T_link: np.ndarray, scene: SceneGeometry) -> np.ndarray:
        """``object_T_link (B, L, 4, 4)`` -> ``(B,) bool``: some hand point penetrates the scene."""
        B = object_T_link.shape[0]
        R = object_T_link[..., :3, :3]
        t = object_T_link[..., :3, 3]
        hand = np.repeat(np.arange(B), len(self.stage_link[0]))
        node = np.tile(np.arange(len(self.stage_link[0])), B)
        out = np.zeros(B, bool)
        for s in range(len(self.stage_centre)):
            if len(hand) == 0:
                return out
            link = self.stage_link[s][node]
            c = np.einsum("nij,nj->ni", R[hand, link], self.stage_centre[s][node]) + t[hand, link]
            free, inside = scene.classify(c, self.stage_radius[s][node])
            if inside.any():
                out[hand[inside]] = True
            keep = ~free & ~out[hand]
            hand, node = hand[keep], node[keep]
            cnt = self.child_count[s][node]
            start = np.repeat(self.child_start[s][node], cnt)
            hand = np.repeat(hand, cnt)
            node = start + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        if len(hand) == 0:
            return out
        link = self.leaf_link[node]
        c = np.einsum("nij,nj->ni", R[hand, link], self.leaf_centre[node]) + t[hand, link]
        free, inside = scene.classify(c, self.leaf_radius[node])
        out[hand[inside]] = True
        keep = ~free & ~inside
        hand, node, link = hand[keep], node[keep], link[keep]
        if len(hand) == 0:
            return out
        pts = np.matmul(self.points[node], np.swapaxes(R[hand, link], 1, 2)) + t[hand, link][:, None, :]
        hit = scene.penetrating(pts)
        out[hand[hit]] = True
        return out


@lru_cache(maxsize=4)
def hand_collider(spacing: float = 3.0e-3, leaf: int = 4, stage_step: int = 2) -> HandCollider:
    """The :class:`HandCollider` of the BH8-280 lattice at ``spacing`` (cached): per link a sphere
    tree with ``leaf`` points per leaf, tested every ``stage_step`` levels from the root."""
    hp = hand_points(spacing)
    L = len(hp.link_mesh)
    trees = {name: PointTree.build(t.points[t.real], leaf=leaf, level_step=1) for name, t in hp.trees.items()}
    depth = max(t.depth for t in trees.values())
    stage_levels = list(range(0, depth, stage_step))
    n_stages = len(stage_levels)
    # per mesh, the tree level used at each stage (capped at the mesh's deepest tested level)
    per_mesh = {n: [min(lv, max(x for x in t.levels if x < t.depth) if t.depth > 0 else 0)
                    for lv in stage_levels] for n, t in trees.items()}
    m_max = max(t.leaf for t in trees.values())
    centres, radii, links, cstart, ccount = [], [], [], [], []
    offsets = [[0] * L for _ in range(n_stages + 1)]
    for s in range(n_stages):
        c_s, r_s, l_s = [], [], []
        for l in range(L):
            tree = trees[hp.link_mesh[l]]
            i = tree.levels.index(per_mesh[hp.link_mesh[l]][s])
            offsets[s][l] = sum(len(x) for x in c_s)
            c_s.append(tree.centres[i])
            r_s.append(tree.radii[i])
            l_s.append(np.full(len(tree.radii[i]), l))
        centres.append(np.concatenate(c_s))
        radii.append(np.concatenate(r_s))
        links.append(np.concatenate(l_s))
    leaf_pts, leaf_link, leaf_n = [], [], []
    for l in range(L):  # leaf blocks, padded to m_max by repeating points
        tree = trees[hp.link_mesh[l]]
        offsets[n_stages][l] = sum(len(x) for x in leaf_pts)
        blocks = tree.points.reshape(-1, tree.leaf, 3)
        leaf_pts.append(blocks[:, np.arange(m_max) % tree.leaf])
        leaf_link.append(np.full(len(blocks), l))
        leaf_n.append(np.full(len(blocks), tree.leaf))
    for s in range(n_stages):
        st, ct = [], []
        for l in range(L):
            tree = trees[hp.link_mesh[l]]
            lv = per_mesh[hp.link_mesh[l]][s]
            nxt = per_mesh[hp.link_mesh[l]][s + 1] if s + 1 < n_stages else tree.depth
            f = 2 ** (nxt - lv)
            st.append(offsets[s + 1][l] + np.arange(2 ** lv) * f)
            ct.append(np.full(2 ** lv, f))
        cstart.append(np.concatenate(st))
        ccount.append(np.concatenate(ct))
    pts = np.concatenate(leaf_pts)
    lc = pts.mean(axis=1)
    lr = np.linalg.norm(pts - lc[:, None], axis=-1).max(axis=1)
    return HandCollider(tuple(centres), tuple(radii), tuple(links), tuple(cstart), tuple(ccount),
                        pts, np.concatenate(leaf_link), np.concatenate(leaf_n), lc, lr)


def force_points(normals: np.ndarray, sf: np.ndarray, mu: float = VC_MU) -> np.ndarray:
    """The hull-relevant 3-D forces of the VCs: ``normals (B, K, 3)`` (force directions, object
    frame), scales ``sf (B, K)`` -> ``(B, K·8, 3)``: ``sf·(n + μ·o)`` for the 8 unit tangential
    edges o, tangents ``t_x = normalise((0, 1, 0) × n)``, ``t_y = n × t_x``."""
    tx = np.cross(np.array([0.0, 1.0, 0.0]), normals)
    nt = np.linalg.norm(tx, axis=-1, keepdims=True)
    alt = np.cross(np.array([1.0, 0.0, 0.0]), normals)  # n along y: any perpendicular will do
    tx = np.where(nt > 1e-9, tx / np.where(nt > 1e-9, nt, 1.0), alt / np.linalg.norm(alt, axis=-1, keepdims=True))
    ty = np.cross(normals, tx)
    f = normals[:, :, None, :] + mu * (_OCTAGON[None, None, :, 0, None] * tx[:, :, None, :]
                                       + _OCTAGON[None, None, :, 1, None] * ty[:, :, None, :])
    return (sf[:, :, None, None] * f).reshape(len(normals), -1, 3)


def _directions26() -> np.ndarray:
    d = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)], float)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


_DIRS = _directions26()


def hull_epsilon(points: np.ndarray) -> float:
    """L1 epsilon of the hull of ``points (n, 3)`` (origin strictly inside), else −1."""
    try:
        h = ConvexHull(points, qhull_options="QJ Pp")
    except Exception:  # noqa: BLE001 - qhull failure: no hull, GraspIt!'s −1
        return -1.0
    off = -h.equations[:, 3]
    m = float(off.min())
    return m if m > 1e-9 else -1.0


def potential_quality(dist_mm: np.ndarray, cos_theta: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """GraspIt!'s potential quality ``gq (B,)``: ε of the 3-D force hull or −1 (see module notes).

    dist_mm ``(B, K)``, cos_theta ``(B, K)`` (VC normal · unit vector to the closest point),
    normals ``(B, K, 3)`` (VC normals, object frame)."""
    ok = (cos_theta >= _POTENTIAL_COS) & (dist_mm <= _POTENTIAL_RANGE_MM)
    sf = np.where(ok, np.cos(3.14 * dist_mm / _POTENTIAL_RANGE_MM) + 1.0, 0.0)
    gq = np.full(len(sf), -1.0)
    cand = np.flatnonzero((sf > _ACTIVE_SF).sum(axis=1) >= 3)
    if len(cand) == 0:
        return gq
    F = force_points(normals[cand], sf[cand])
    support = (F @ _DIRS.T).max(axis=1)  # (n, 26): a non-positive support excludes closure
    cand_ok = support.min(axis=1) > 1e-9
    for i, row in zip(cand[cand_ok], F[cand_ok]):
        s = sf[i]
        pts = row.reshape(len(s), 8, 3)[s > 0].reshape(-1, 3)
        gq[i] = hull_epsilon(pts)
    return gq


def contact_energy(dist_mm: np.ndarray, cos_theta: np.ndarray) -> np.ndarray:
    """``(B, K)`` distances (mm) and alignments -> ``(B,)`` ``mean(dist + 50 (1 − cos))``."""
    return (dist_mm + 50.0 * (1.0 - cos_theta)).mean(axis=1)


class Evaluator:
    """Legality and energy of batches of states for one target in one scene.

    ``evaluate(states (n, 8)) -> (legal (n,) bool, energy (n,) float64, gq (n,) float64)``;
    energies of illegal states are NaN; ``gq`` is the potential quality (−1 where not computed
    or not in potential force closure).
    """

    def __init__(self, scene: SceneGeometry, energy: str = "guided_potential_quality",
                 collider: HandCollider | None = None):
        if energy not in ENERGIES:
            from ddgc_bench.errors import unknown_name_error

            raise unknown_name_error("energy", energy, ENERGIES)
        self.scene = scene
        self.energy = energy
        self.collider = collider if collider is not None else hand_collider()
        vc = virtual_contacts(BARRETT)
        self.vc_link, self.vc_loc, self.vc_normal = vc.link, vc.location, vc.normal
        self.n_evaluated = 0

    def link_poses(self, states: np.ndarray) -> np.ndarray:
        """``(n, 8)`` -> object_T_link ``(n, 9, 4, 4)``."""
        T = state_to_transform(states)
        return T[:, None] @ forward_kinematics(state_to_dofs(states), validate=False)

    def evaluate(self, states: np.ndarray):
        n = len(states)
        links = self.link_poses(states)
        legal = ~self.collider.collides(links, self.scene)
        energy = np.full(n, np.nan)
        gq = np.full(n, -1.0)
        i = np.flatnonzero(legal)
        self.n_evaluated += len(i)
        if len(i) == 0:
            return legal, energy, gq
        T = links[i][:, self.vc_link]  # (m, 16, 4, 4)
        p = np.einsum("bkij,kj->bki", T[..., :3, :3], self.vc_loc) + T[..., :3, 3]
        c = np.einsum("bkij,kj->bki", T[..., :3, :3], self.vc_normal)
        sd, nrm = self.scene.target(p.reshape(-1, 3))
        sd = sd.reshape(p.shape[:2])
        # unit vector from the VC to its closest object point: −normal outside, +normal inside
        nhat = -np.sign(sd)[..., None] * nrm.reshape(p.shape)
        dist = np.abs(sd) * _TO_MM
        cos = np.einsum("bki,bki->bk", c, nhat)
        if self.energy == "contact":
            energy[i] = contact_energy(dist, cos)
            return legal, energy, gq
        q = potential_quality(dist, cos, c)
        gq[i] = q
        pot = -q
        if self.energy == "potential_quality":
            energy[i] = pot
        else:
            energy[i] = np.where(pot > 0, contact_energy(dist, cos), pot)
        return legal, energy, gq
