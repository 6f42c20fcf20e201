"""Point lattices standing in for the hand link surfaces, with a sphere tree for fast queries.

Each packaged link mesh (:mod:`ddgc_bench.hand.meshgen`) is covered by a lattice: every triangle is
subdivided into ``k = ceil(longest edge / spacing)`` segments per edge and its barycentric lattice
points are kept (vertices and edge points included, duplicates removed), so no surface point is
farther than ``spacing`` from a lattice point and every mesh vertex is one. Deterministic, no RNG.

The points of a link are ordered by recursive median splits into a balanced binary tree with
equal-size leaves; every node stores a bounding sphere (centre, radius). :meth:`PointTree.query`
walks the tree for many link poses at once against a :class:`~ddgc_bench.geometry.fields.DistanceField`:
a node whose lower bound ``lb(centre) − L·radius`` is at least ``band`` is not opened, so only the
points near the object are evaluated; ``lb`` is
:func:`~ddgc_bench.geometry.fields.field_lower_bound` (for a refined grid: its certified
Lipschitz bound), so a node is never culled on an over-estimate. The result is each pose's
minimum signed distance, exact where it is below ``band`` and a valid lower bound otherwise.
With a field that offers certified ``bounds`` and an exact ``refine``
(:class:`~ddgc_bench.geometry.fields.RefinedGridField`) only the points that can be a pose's
minimum below ``band``, or that must be reported, are refined.
For packed fields (:func:`~ddgc_bench.geometry.fields.pack_of`) the node levels run in one
compiled call, :func:`~ddgc_bench.geometry.packed_fields.walk_nodes`, with the same culling.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import NamedTuple

import numpy as np
import trimesh

from ddgc_bench.config import DEFAULT_TOLERANCES
from ddgc_bench.errors import InputError
from ddgc_bench.geometry.fields import field_lower_bound, pack_of
from ddgc_bench.geometry.packed_fields import walk_nodes
from ddgc_bench.hand.meshgen import LINK_NAMES, MESH_DIR, load_link_mesh
from ddgc_bench.hand.model import BARRETT, HandModel
from ddgc_bench.jit import AVAILABLE as JIT, jit

__all__ = ["lattice_points", "PointTree", "HandPoints", "hand_points", "hand_asset_hash"]

_LEAF = 16


def lattice_points(mesh: trimesh.Trimesh, spacing: float) -> np.ndarray:
    """Points covering ``mesh``'s surface at ``spacing`` -> unique points ``(P, 3) float64``.

    Every vertex; points along every edge at most ``spacing`` apart; per triangle, the nodes of a
    square grid of ``spacing`` in its plane (aligned with its longest edge) that fall inside it.
    """
    if not spacing > 0:
        raise InputError(f"spacing: lattice spacing must be > 0 m, got {spacing}")
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    parts = [np.asarray(mesh.vertices, dtype=np.float64)]
    for a, b in ((0, 1), (1, 2), (2, 0)):
        e = tri[:, b] - tri[:, a]
        k = np.maximum(np.ceil(np.linalg.norm(e, axis=1) / spacing).astype(int), 1)
        for kk in np.unique(k):
            sel = k == kk
            t = np.arange(1, kk) / kk
            parts.append((tri[sel, a][:, None] + t[None, :, None] * e[sel][:, None]).reshape(-1, 3))
    for p0, p1, p2 in tri:
        edges = [(p0, p1, p2), (p1, p2, p0), (p2, p0, p1)]
        a, b, c = max(edges, key=lambda x: float(np.linalg.norm(x[1] - x[0])))
        u = b - a
        lu = float(np.linalg.norm(u))
        if lu < 1e-12:
            continue
        u = u / lu
        w = c - a
        v = w - (w @ u) * u
        lv = float(np.linalg.norm(v))
        if lv < 1e-12:
            continue
        v = v / lv
        cu = float(w @ u)
        gu = np.arange(spacing, lu, spacing)
        gv = np.arange(spacing, lv, spacing)
        if len(gu) == 0 or len(gv) == 0:
            continue
        U, V = np.meshgrid(gu, gv, indexing="ij")
        U, V = U.ravel(), V.ravel()
        # inside the triangle (0,0), (lu,0), (cu,lv): left of both slanted edges
        inside = (V * cu - U * lv < 0) & ((U - lu) * lv - V * (cu - lu) < 0)
        if inside.any():
            parts.append(a + U[inside, None] * u + V[inside, None] * v)
    pts = np.concatenate(parts)
    _, first = np.unique(np.round(pts / 1e-9).astype(np.int64), axis=0, return_index=True)
    return pts[np.sort(first)]


def _rotate(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R (n, 3, 3) @ v (n, 3)`` summed as ``(x·v0 + z·v2) + y·v1``, the order of numpy's einsum
    here and of the compiled walk (:func:`~ddgc_bench.geometry.packed_fields.walk_nodes`), so both
    paths round alike."""
    return (R[:, :, 0] * v[:, None, 0] + R[:, :, 2] * v[:, None, 2]) + R[:, :, 1] * v[:, None, 1]


def leaf_points(points: np.ndarray, leaf: int, nodes: np.ndarray, r_idx: np.ndarray,
                rot: np.ndarray, tr: np.ndarray) -> np.ndarray:
    """The points of leaf blocks ``nodes (N,)`` posed by ``rot[r_idx] (N, 3, 3)``, ``tr[r_idx]``:
    ``(N, leaf, 3)``, summed in :func:`_rotate`'s order (compiled when numba is there; the
    numpy path gives the same bits). points ``(P, 3)``, blocks of ``leaf`` consecutive rows."""
    if JIT:
        return _leaf_points_kernel(points, leaf, nodes, r_idx, rot, tr)
    b = points.reshape(-1, leaf, 3)[nodes]
    R = rot[r_idx][:, None]  # (N, 1, 3, 3)
    return ((R[..., 0] * b[..., 0, None] + R[..., 2] * b[..., 2, None]) + R[..., 1] * b[..., 1, None]
            + tr[r_idx, None, :])


@jit
def _leaf_points_kernel(points, leaf, nodes, r_idx, rot, tr):
    w = np.empty((len(nodes), leaf, 3))
    for a in range(len(nodes)):
        r = r_idx[a]
        base = nodes[a] * leaf
        for p in range(leaf):
            x, y, z = points[base + p, 0], points[base + p, 1], points[base + p, 2]
            for i in range(3):
                w[a, p, i] = ((rot[r, i, 0] * x + rot[r, i, 2] * z) + rot[r, i, 1] * y) + tr[r, i]
    return w


class NodeLevels(NamedTuple):
    """A tree's node levels, flat: centres ``(K, 3)`` and radii ``(K,)`` of every node above the
    leaves, level by level; per level its offset into them ``(n_levels,) int64`` and its fan-out
    ``(n_levels,) int64``; the smallest radius."""

    centres: np.ndarray
    radii: np.ndarray
    offsets: np.ndarray
    fan: np.ndarray
    min_radius: float


@dataclass(frozen=True)
class PointTree:
    """Balanced sphere tree over the points of one link (link frame).

    points: ``(2**depth * leaf, 3)`` in tree order (padded by repeating points); real:
    ``(2**depth * leaf,) bool``, False for the padding copies; levels: the depths at which nodes are tested (0 first, ``depth`` = leaves);
    centres[i] ``(2**levels[i], 3)`` and radii[i] ``(2**levels[i],)`` per tested level.
    """

    points: np.ndarray
    real: np.ndarray
    depth: int
    leaf: int
    levels: tuple[int, ...]
    centres: tuple[np.ndarray, ...]
    radii: tuple[np.ndarray, ...]

    @classmethod
    def build(cls, points: np.ndarray, leaf: int = _LEAF, level_step: int = 2) -> "PointTree":
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = len(pts)
        depth = max(0, int(math.floor(math.log2(max(n, 1) / leaf))))
        leaf = math.ceil(n / 2**depth)  # in [leaf, 2 * leaf): little padding
        total = leaf * 2**depth
        pts = np.concatenate([pts, pts[np.arange(total - n) % n]]) if total > n else pts
        segs = [np.arange(total)]
        for _ in range(depth):
            nxt = []
            for s in segs:
                p = pts[s]
                ax = int(np.argmax(np.ptp(p, axis=0)))
                half = len(s) // 2
                part = np.argpartition(p[:, ax], half)
                nxt += [s[part[:half]], s[part[half:]]]
            segs = nxt
        perm = np.concatenate(segs)
        pts, real = pts[perm], perm < n
        levels = tuple(sorted(set(range(0, depth, level_step)) | {depth}))
        centres, radii = [], []
        for lv in levels:
            blocks = pts.reshape(2**lv, -1, 3)
            c = 0.5 * (blocks.min(axis=1) + blocks.max(axis=1))
            centres.append(c)
            radii.append(np.linalg.norm(blocks - c[:, None], axis=-1).max(axis=1))
        return cls(pts, real, depth, leaf, levels, tuple(centres), tuple(radii))

    @cached_property
    def node_levels(self) -> "NodeLevels":
        """The node levels (those above the leaves) as flat arrays for the compiled walk."""
        node_levels = [i for i, lv in enumerate(self.levels) if lv < self.depth]
        sizes = [len(self.radii[i]) for i in node_levels]
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if sizes else np.zeros(0, np.int64)
        fan = np.array([2 ** (self.levels[i + 1] - self.levels[i]) for i in node_levels], np.int64)
        cat = lambda xs, shape: np.ascontiguousarray(np.concatenate(xs)) if xs else np.zeros(shape)  # noqa: E731
        centres = cat([self.centres[i] for i in node_levels], (0, 3))
        radii = cat([self.radii[i] for i in node_levels], (0,))
        return NodeLevels(centres, radii, offsets, fan, float(radii.min()) if len(radii) else np.inf)

    def query(self, poses: np.ndarray, field, band: float, collect_below: float | None = None):
        """Minimum signed distance of the posed points per pose.

        poses: ``(R, 4, 4)`` frame_T_link (frame of ``field``); band: nodes whose lower bound is
        ``>= band`` are not opened. Returns ``minimum (R,)`` (exact where ``< band``, else a lower
        bound) and, when ``collect_below`` is given (must be ``<= band``), a tuple ``(pose index
        (N,), point (N, 3) frame coordinates, signed distance (N,))`` of every point below it.
        """
        R = len(poses)
        lower = np.full(R, np.inf)
        rot = poses[:, :3, :3]
        tr = poses[:, :3, 3]
        L = float(field.lipschitz)
        r_idx = np.arange(R)
        nodes = np.zeros(R, dtype=np.int64)
        pack = pack_of(field) if JIT else None
        walked = pack is not None
        if walked:  # the node levels in one compiled call, the same culling as the loop below
            lower, r_idx, nodes = walk_nodes(pack, rot, tr, self, L, band)
        for li, lv in enumerate(() if walked else self.levels):
            if lv == self.depth:
                break
            if len(r_idx) == 0:
                break
            c = _rotate(rot[r_idx], self.centres[li][nodes]) + tr[r_idx]
            # a guaranteed lower bound (field_lower_bound): culling on an approximate value
            # could drop the point that touches the surface
            lb = field_lower_bound(field, c) - L * self.radii[li][nodes]
            far = lb >= band
            if far.any():
                np.minimum.at(lower, r_idx[far], lb[far])
                keep = ~far
                r_idx, nodes = r_idx[keep], nodes[keep]
            f = 2 ** (self.levels[li + 1] - lv)
            nodes = (nodes[:, None] * f + np.arange(f)).reshape(-1)
            r_idx = np.repeat(r_idx, f)
        empty = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0))
        if len(r_idx) == 0:
            return lower, (empty if collect_below is not None else None)
        w = leaf_points(self.points, self.leaf, nodes, r_idx, rot, tr)  # (N, leaf, 3)
        flat = w.reshape(-1, 3)
        bounds = getattr(field, "bounds", None)
        if bounds is None:
            sd = field.signed_distance(flat).reshape(len(r_idx), self.leaf)
        else:
            # a field with certified bounds and a refinement to its signed distance
            # (RefinedGridField): refine only the points that can hold a pose's minimum below
            # ``band`` (lower bound below band and not above the pose's smallest upper bound) or
            # must be reported; the others keep their lower bounds, so the minimum is the
            # field's value below band and a lower bound above it
            coarse, lo, up = bounds(flat)
            lo, up = lo.reshape(len(r_idx), self.leaf), up.reshape(len(r_idx), self.leaf)
            upper = np.full(R, np.inf)
            np.minimum.at(upper, r_idx, up.min(axis=1))
            todo = (lo < band) & (lo <= upper[r_idx][:, None])
            if collect_below is not None:
                todo |= lo < collect_below
            sd = lo
            need = np.flatnonzero(todo)
            if len(need):
                sd.flat[need] = field.refine(flat[need], coarse[need], lo.flat[need], up.flat[need])
        np.minimum.at(lower, r_idx, sd.min(axis=1))
        if collect_below is None:
            return lower, None
        rows, cols = np.nonzero(sd < collect_below)
        real = self.real[nodes[rows] * self.leaf + cols]  # drop the padding copies
        rows, cols = rows[real], cols[real]
        return lower, (r_idx[rows], w[rows, cols], sd[rows, cols])


@dataclass(frozen=True)
class HandPoints:
    """Point trees of the four link meshes and the per-link speed bounds used by the autograsp.

    trees: ``{mesh name: PointTree}``; link_mesh: mesh name per hand link (L = 9);
    spacing: lattice spacing, m.
    speed_proximal: max distance of a proximal-link point from the proximal joint axis (m/rad);
    speed_distal: max distance of a distal-link point from the distal joint axis (m/rad);
    proximal_length: distance between the proximal and distal joint axes (m).
    """

    trees: dict
    link_mesh: tuple[str, ...]
    spacing: float
    speed_proximal: float
    speed_distal: float
    proximal_length: float

    def tree(self, link: int) -> PointTree:
        return self.trees[self.link_mesh[link]]

    def link_points(self) -> list[np.ndarray]:
        """Per hand link, its lattice points ``(P_l, 3)`` in the link frame (no padding)."""
        out = []
        for name in self.link_mesh:
            t = self.trees[name]
            out.append(t.points[t.real])
        return out


def hand_points(spacing: float = DEFAULT_TOLERANCES.hand_point_spacing, hand: HandModel = BARRETT) -> HandPoints:
    """The :class:`HandPoints` of the packaged link meshes at ``spacing`` (built once per spacing
    and hand, cached: ``hand_points()`` and ``hand_points(0.001, BARRETT)`` share one entry)."""
    return _hand_points(float(spacing), hand)


@lru_cache(maxsize=4)
def _hand_points(spacing: float, hand: HandModel) -> HandPoints:
    trees = {name: PointTree.build(lattice_points(load_link_mesh(name), spacing)) for name in LINK_NAMES}
    prox_joint = hand.joints[hand.links[2].joint]
    a = abs(prox_joint.a)
    pp = trees["proximal"].points
    dp = trees["distal"].points
    # proximal link frame sits on the distal axis; the proximal axis is the parallel line through (-a, 0)
    sp = float(np.hypot(pp[:, 0] + a, pp[:, 1]).max())
    sd = float(np.hypot(dp[:, 0], dp[:, 1]).max())
    return HandPoints(trees, tuple(link.mesh for link in hand.links), float(spacing), sp, sd, a)


def hand_asset_hash() -> str:
    """sha256 of the packaged link OBJ files (part of every cache key that depends on the hand)."""
    h = hashlib.sha256()
    for name in LINK_NAMES:
        h.update(name.encode())
        h.update((MESH_DIR / f"{name}.obj").read_bytes())
    return h.hexdigest()
