"""The "ε" of the DDGC / Multi-FinGAN public evaluation code, as a compatibility column.

The paper's public evaluation code (its single-object test script ``test.py``; the clutter
evaluation was never released) computes an "ε" that is **not** GraspIt!'s
(``docs/reference/ddgc-and-multifingan.md`` §6, §1.5, §7 item 15). What this module implements:

1. **Fingers stopped 4 mm from the object, no autograsp** (:func:`sweep_flexions`): from the
   hand pose and spread, the three flexions sweep together through ``sweep_steps`` (41) evenly
   spaced values from open to the 140° limit (3.5° apart, the paper's grid); each finger takes the
   first value at which one of its candidate vertices (proximal and distal link) is within
   ``refine_distance`` (4 mm, ``test.py``'s override) of one of the ``n_samples`` (800) surface
   samples of the target; a finger that reaches none stays open. The distal joints stay at their
   open value (the paper's generator outputs distal 0, its mesh rest shape, and the sweep moves
   only the proximal joints), so the hand is **not** on the BH8-280's 1/3 coupling. Only the
   target stops a finger (the paper ignores other objects and the table).
2. **Touching parts** (:func:`part_touches`): a part (palm, 3 proximal, 3 distal links; knuckles
   excluded) touches when one of its candidate vertices lies within ``touch_distance`` (9 mm) of
   a target sample; its contact normal is that of its vertex closest to the samples (the paper:
   the normalised mean of the normals of the hand faces incident to that vertex; see below).
3. **The value** (:func:`paper_code_quality`): with at least ``min_parts`` (3) touching parts,
   the norm of the minimum-norm point of the convex hull of their normals (the paper's 6×N grasp
   matrix has all-zero torque rows and no friction, so this is the 3-D hull of the normals;
   0 when the origin is inside). Fewer parts give 0. The paper ranks grasps by it **descending**,
   although a frictionless Ferrari–Canny-style measure would call 0 the best case; we keep the
   paper's direction for ranking and say so wherever the column is shown.

Where this may differ from the paper's code: the paper's candidates are 14 palm, 48 proximal and
62 distal vertices of Barrett's own meshes (selected by index), its normal the mean of the face
normals at the vertex; ours are as many points, a farthest-point subsample of the grasping-side
surface samples of our generated link meshes (:func:`~ddgc_bench.hand.surface.contact_candidates`,
by geometry: our meshes have too few vertices there, 4 on a proximal face), each with the normal
of the face it lies on (the same as the paper's on the flat pads, smoother at their edges).
The FK is GraspIt!'s model, not the
paper's layer (``docs/reference/ddgc-and-multifingan.md`` §2 leaves their full equivalence
unverified). A finger already within 4 mm when open stays open (the paper's code treats such a vertex as "no solution" and takes the
next vertex's first touch, §7 item 6). The min-norm point is found exactly by enumerating the
simplices of the normals (:func:`min_norm_hull`) instead of the paper's cvxopt QP with a 1e-10
regulariser. The target samples are drawn with a fixed seed (``sample_seed``) instead of anew.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ddgc_bench.config import DEFAULT_PAPER_CODE, PaperCodeConfig
from ddgc_bench.hand.kinematics import forward_kinematics_joints
from ddgc_bench.hand.model import BARRETT, HandModel

__all__ = ["PaperCodeHand", "PaperCodeResult", "min_norm_hull", "paper_code_hand", "part_touches",
           "paper_code_quality", "sweep_flexions", "paper_code_scores", "target_samples"]

#: coordinate of the padding points of :class:`PaperCodeHand` (link frame, m): never near anything
_FAR = 1.0e3


def min_norm_hull(points: np.ndarray, valid: np.ndarray | None = None,
                  tol: float = DEFAULT_PAPER_CODE.hull_tol) -> np.ndarray:
    """Norm of the minimum-norm point of the convex hull of each set: ``points (B, P, d)``,
    ``valid (B, P) bool`` (the points of each set; default all) -> ``(B,)`` (NaN for an empty set).

    Exact for small P: the nearest point lies in the relative interior of a simplex of at most
    d + 1 affinely independent points of the set, and it is the projection of the origin onto that
    simplex's affine hull; so the answer is the smallest norm over the projections, of every such
    subset, whose barycentric coordinates are all >= ``-tol`` (subsets of d + 1 points give 0 when
    they contain the origin; a norm at or below ``tol`` is 0). ``sum_k C(P, k)`` subsets for k <= d + 1: 98 for 7 normals in 3-D.
    """
    X = np.asarray(points, dtype=np.float64)
    B, P, d = X.shape
    ok = np.ones((B, P), bool) if valid is None else np.asarray(valid, bool)
    best = np.full(B, np.inf)
    scale = max(float(np.abs(X[ok]).max()) if ok.any() else 1.0, 1e-300) ** 2
    for k in range(1, min(P, d + 1) + 1):
        sub = np.array(list(combinations(range(P), k)), dtype=np.int64)      # (S, k)
        Y = X[:, sub]                                                          # (B, S, k, d)
        member = ok[:, sub].all(axis=-1)                                       # (B, S)
        if k > 1:  # affinely independent: the edge vectors' Gram matrix is non-singular
            E = Y[:, :, 1:] - Y[:, :, :1]
            indep = np.linalg.eigvalsh(E @ np.swapaxes(E, -1, -2))[..., 0] > 1e-10 * scale
        else:
            indep = np.ones(member.shape, bool)
        use = member & indep
        # KKT of min |sum l_i y_i|^2 s.t. sum l_i = 1: [[G, 1], [1^T, 0]] [l; m] = [0; 1]
        M = np.zeros((B, len(sub), k + 1, k + 1))
        M[..., :k, :k] = Y @ np.swapaxes(Y, -1, -2)
        M[..., :k, k] = M[..., k, :k] = 1.0
        M[~use] = np.eye(k + 1)
        rhs = np.zeros(k + 1)
        rhs[k] = 1.0
        lam = np.linalg.solve(M, np.broadcast_to(rhs, M.shape[:-1])[..., None])[..., :k, 0]
        feasible = use & (lam >= -tol).all(axis=-1)
        norm = np.linalg.norm(np.einsum("bsk,bskd->bsd", lam, Y), axis=-1)
        best = np.minimum(best, np.where(feasible, norm, np.inf).min(axis=1))
    best[best <= tol] = 0.0  # the origin on or inside the hull, to rounding
    best[~ok.any(axis=1)] = np.nan
    return best


@dataclass(frozen=True)
class PaperCodeHand:
    """The hand parts of the paper code's metric and their candidate points (link frames).

    links ``(Q,)``: link index of each part (palm, 3 proximal, 3 distal; Q = 7);
    vertices ``(Q, V, 3)``, normals ``(Q, V, 3)`` (unit outward normals), valid ``(Q, V) bool``
    (parts have different numbers of points; padding rows lie far away); fingers ``(3, 2)``:
    the part rows (proximal, distal) of each finger, in the order of the flexion DOFs.
    """

    links: np.ndarray
    vertices: np.ndarray
    normals: np.ndarray
    valid: np.ndarray
    fingers: np.ndarray


def _farthest(points: np.ndarray, k: int) -> np.ndarray:
    """Indices of a farthest-point subsample of ``points (P, 3)``, at most ``k``, from row 0."""
    if len(points) <= k:
        return np.arange(len(points))
    chosen = [0]
    d = np.linalg.norm(points - points[0], axis=1)
    for _ in range(k - 1):
        chosen.append(int(d.argmax()))
        d = np.minimum(d, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return np.sort(np.array(chosen))


@lru_cache(maxsize=4)
def paper_code_hand(config: PaperCodeConfig = DEFAULT_PAPER_CODE, hand: HandModel = BARRETT) -> PaperCodeHand:
    """The candidate points of :class:`PaperCodeHand`: farthest-point subsamples, as many as
    ``config.candidates``, of the grasping-side surface samples of each link mesh
    (:func:`~ddgc_bench.hand.surface.contact_candidates`, selected by geometry), with the
    normals of the faces they lie on."""
    from ddgc_bench.hand.surface import contact_candidates

    cands = contact_candidates(n_per_link=4000, seed=0)
    kinds = ("palm", "proximal", "distal")
    links = np.array([i for kind in kinds for i, l in enumerate(hand.links) if l.mesh == kind])
    sets = []
    for li in links:
        name = hand.links[li].mesh
        p, n, _ = cands[name]
        keep = _farthest(p, int(config.candidates[kinds.index(name)]))
        sets.append((p[keep], n[keep] / np.linalg.norm(n[keep], axis=1, keepdims=True)))
    V = max(len(v) for v, _ in sets)
    verts = np.full((len(links), V, 3), _FAR)
    norms = np.zeros((len(links), V, 3))
    valid = np.zeros((len(links), V), bool)
    for q, (v, n) in enumerate(sets):
        verts[q, :len(v)], norms[q, :len(v)], valid[q, :len(v)] = v, n, True
    row = {int(li): q for q, li in enumerate(links)}
    fingers = []
    for c in range(len(hand.chains)):
        mine = [row[int(li)] for li in links if hand.links[li].chain == c and hand.links[li].mesh != "palm"]
        fingers.append(sorted(mine, key=lambda q: hand.links[links[q]].mesh != "proximal"))
    return PaperCodeHand(links, verts, norms, valid, np.array(fingers))


def target_samples(mesh: trimesh.Trimesh, config: PaperCodeConfig = DEFAULT_PAPER_CODE) -> np.ndarray:
    """``(n_samples, 3)`` area-uniform surface samples of ``mesh`` (its frame), seeded."""
    pts, _ = trimesh.sample.sample_surface(mesh, int(config.n_samples), seed=int(config.sample_seed))
    return np.asarray(pts, np.float64)


def _pose(link_T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """``link_T (..., Q, 4, 4)``, ``pts (Q, V, 3)`` link frame -> ``(..., Q, V, 3)``."""
    return pts @ np.swapaxes(link_T[..., :3, :3], -1, -2) + link_T[..., None, :3, 3]


def _near_parts(link_T: np.ndarray, pts: np.ndarray, valid: np.ndarray, tree: cKDTree,
                bound: float, mask: np.ndarray | None = None) -> np.ndarray:
    """Distance of each candidate point of posed parts to the nearest sample, ``inf`` at or
    beyond ``bound`` (or for padding): ``link_T (N, Q, 4, 4)``, ``pts (Q, V, 3)``, ``valid (Q, V)``
    -> ``(N, Q, V)``; only the parts where ``mask (N, Q)`` (default all; the others ``inf``).
    Parts whose bounding sphere is farther than ``bound`` from every sample are not posed (exact
    culling, by the triangle inequality)."""
    N, Q, V = len(link_T), pts.shape[0], pts.shape[1]
    centre = np.array([p[v].mean(axis=0) for p, v in zip(pts, valid)])          # (Q, 3)
    radius = np.array([np.linalg.norm(p[v] - c, axis=1).max() for p, v, c in zip(pts, valid, centre)])
    c_world = (link_T[..., :3, :3] @ centre[..., None])[..., 0] + link_T[..., :3, 3]  # (N, Q, 3)
    dc, _ = tree.query(c_world.reshape(-1, 3), distance_upper_bound=float(radius.max() + bound))
    near = (dc.reshape(N, Q) < radius[None] + bound)
    if mask is not None:
        near &= mask
    out = np.full((N, Q, V), np.inf)
    n, q = np.nonzero(near)
    if len(n):
        R, t = link_T[n, q, :3, :3], link_T[n, q, :3, 3]
        posed = pts[q] @ np.swapaxes(R, -1, -2) + t[:, None]                    # (M, V, 3)
        d = _near(posed, tree, bound)
        out[n, q] = np.where(valid[q], d, np.inf)
    return out


def _near(points: np.ndarray, tree: cKDTree, bound: float) -> np.ndarray:
    """Distance of ``points (..., 3)`` to the nearest sample, ``inf`` at or beyond ``bound``."""
    d, _ = tree.query(points.reshape(-1, 3), distance_upper_bound=bound)
    return d.reshape(points.shape[:-1])


def part_touches(part_points: np.ndarray, part_normals: np.ndarray, samples: np.ndarray,
                 valid: np.ndarray | None = None, touch_distance: float = DEFAULT_PAPER_CODE.touch_distance,
                 tree: cKDTree | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The touching rule: posed candidate vertices ``part_points (B, Q, V, 3)`` with unit
    normals ``part_normals (B, Q, V, 3)`` (``valid (Q, V)`` marks real vertices), target samples
    ``samples (S, 3)`` -> ``touching (B, Q) bool`` (a vertex within ``touch_distance`` of a
    sample), ``normals (B, Q, 3)`` (the normal of the part's vertex nearest the samples; 0 where
    the part does not touch)."""
    tree = cKDTree(samples) if tree is None else tree
    d = _near(part_points, tree, touch_distance)
    if valid is not None:
        d = np.where(np.asarray(valid, bool), d, np.inf)
    touching = np.isfinite(d).any(axis=-1) & (d.min(axis=-1) < touch_distance)
    closest = d.argmin(axis=-1)                                                 # (B, Q)
    normals = np.take_along_axis(part_normals, closest[..., None, None], axis=-2)[..., 0, :]
    return touching, np.where(touching[..., None], normals, 0.0)


def paper_code_quality(part_points: np.ndarray, part_normals: np.ndarray, samples: np.ndarray,
                       valid: np.ndarray | None = None, config: PaperCodeConfig = DEFAULT_PAPER_CODE,
                       tree: cKDTree | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The paper code's value of posed hands (see the module notes): ``part_points (B, Q, V, 3)``,
    ``part_normals (B, Q, V, 3)``, ``samples (S, 3)``, ``valid (Q, V)`` -> ``value (B,)`` (the
    min-norm point's norm of the touching parts' normals, 0 with fewer than ``min_parts``) and
    ``n_parts (B,) int`` (touching parts)."""
    touching, normals = part_touches(part_points, part_normals, samples, valid, config.touch_distance, tree)
    n_parts = touching.sum(axis=1)
    value = np.zeros(len(n_parts))
    enough = n_parts >= config.min_parts
    if enough.any():
        value[enough] = min_norm_hull(normals[enough], touching[enough], config.hull_tol)
    return value, n_parts.astype(np.int64)


def sweep_flexions(obj_T_hand: np.ndarray, spread: np.ndarray, samples: np.ndarray,
                   config: PaperCodeConfig = DEFAULT_PAPER_CODE, hand: HandModel = BARRETT,
                   tree: cKDTree | None = None) -> np.ndarray:
    """Fingers stopped ``refine_distance`` from the target (module notes, step 1): hands
    ``obj_T_hand (B, 4, 4)`` (target frame) with ``spread (B,)`` -> joints ``(B, 8)`` (spread,
    swept proximal joints, distal joints 0)."""
    from ddgc_bench.hand.model import dofs_to_joints

    W = np.asarray(obj_T_hand, np.float64)
    B, K = len(W), int(config.sweep_steps)
    ph = paper_code_hand(config, hand)
    tree = cKDTree(samples) if tree is None else tree
    grid = np.linspace(0.0, 1.0, K)[:, None] * hand.dof_upper[1:4][None]       # (K, 3)
    dofs = np.zeros((B, K, 4))
    dofs[..., 0] = np.asarray(spread, np.float64)[:, None]
    dofs[..., 1:] = grid[None]
    joints = dofs_to_joints(dofs.reshape(-1, 4), hand, validate=False)
    distal = hand.joint_ratio < 1.0 - 1e-9                                     # (8,) the coupled joints
    joints[:, distal] = 0.0
    joints = joints.reshape(B, K, -1)
    rows = ph.fingers.reshape(-1)                                               # (3 * 2,)
    first = np.zeros((B, 3), np.int64)
    sweeping = np.ones((B, 3), bool)          # no touch yet: the finger keeps sweeping
    chunk = 8                              # steps per pass; fingers that touched stop sweeping
    for k0 in range(0, K, chunk):
        b = np.flatnonzero(sweeping.any(axis=1))
        if len(b) == 0:
            break
        ks = np.arange(k0, min(k0 + chunk, K))
        j = joints[b][:, ks].reshape(-1, joints.shape[-1])
        links = W[b, None, None] @ forward_kinematics_joints(j, hand, validate=False).reshape(len(b), len(ks), -1, 4, 4)
        mask = np.repeat(sweeping[b], 2, axis=1)[:, None].repeat(len(ks), axis=1)  # (nb, nk, 6)
        d = _near_parts(links[:, :, ph.links[rows]].reshape(-1, len(rows), 4, 4), ph.vertices[rows],
                        ph.valid[rows], tree, config.refine_distance, mask.reshape(-1, len(rows)))
        touch = (d < config.refine_distance).any(axis=-1).reshape(len(b), len(ks), 3, 2).any(axis=-1)
        hit = touch.any(axis=1) & sweeping[b]                                      # (nb, 3)
        first[b] = np.where(hit, ks[touch.argmax(axis=1)], first[b])
        sweeping[b] &= ~hit
    chosen = grid[first, np.arange(3)[None]]                                    # (B, 3)
    out = dofs_to_joints(np.column_stack([np.asarray(spread, np.float64), chosen]), hand, validate=False)
    out[:, distal] = 0.0
    return out


@dataclass(frozen=True)
class PaperCodeResult:
    """:func:`paper_code_scores` of B hands: ``value (B,)``, ``n_parts (B,) int``, the swept
    ``joints (B, 8)``."""

    value: np.ndarray
    n_parts: np.ndarray
    joints: np.ndarray


def paper_code_scores(obj_T_hand: np.ndarray, spread: np.ndarray, samples: np.ndarray,
                      config: PaperCodeConfig = DEFAULT_PAPER_CODE, hand: HandModel = BARRETT) -> PaperCodeResult:
    """The paper code's value of hands ``obj_T_hand (B, 4, 4)`` (target frame) with ``spread
    (B,)`` on a target with surface samples ``samples (S, 3)``: sweep the fingers, then score
    (module notes, steps 1–3)."""
    W = np.asarray(obj_T_hand, np.float64).reshape(-1, 4, 4)
    if len(W) == 0:
        return PaperCodeResult(np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 8)))
    tree = cKDTree(np.asarray(samples, np.float64))
    joints = sweep_flexions(W, spread, samples, config, hand, tree)
    ph = paper_code_hand(config, hand)
    links = (W[:, None] @ forward_kinematics_joints(joints, hand, validate=False))[:, ph.links]
    pts = _pose(links, ph.vertices)
    nrm = ph.normals @ np.swapaxes(links[..., :3, :3], -1, -2)
    value, n_parts = paper_code_quality(pts, nrm, samples, ph.valid, config, tree)
    return PaperCodeResult(value, n_parts, joints)
