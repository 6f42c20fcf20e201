"""Typed, frozen configuration: the one place where tolerances and metric conventions live."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """Geometric tolerances, in metres unless stated.

    contact_distance: a hand surface point within this distance of an object surface is in
        contact (GraspIt!'s threshold is 0.2 mm on its meshes).
    autograsp_step: flexion DOF increment per autograsp cycle, radians (GraspIt!: 0.01 rad).
    rigid_atol: tolerance when checking that a 4×4 pose is a rigid transform.
    autograsp_bisect: a link that collides during an autograsp step is moved back by bisection
        until it is within ``(0, autograsp_bisect]`` of the surface (GraspIt!: 0.1 mm, half the
        contact threshold).
    autograsp_max_cycles: failsafe on autograsp cycles (GraspIt!: 500).
    hand_point_spacing: largest spacing of the lattice of points that stands in for the hand
        link surfaces in contacts and autograsp (every mesh vertex and edge is on the lattice;
        see :mod:`ddgc_bench.metrics.contacts` for how it relates to ``contact_distance``).
    contact_merge_distance: contact points of one link closer than this (same cubic cell) are
        merged into one contact, the nearest to the surface (bounds the number of wrenches).
    max_contacts_per_link: at most this many contacts are kept per link and grasp (farthest-point
        selection over the merged contacts); 0 keeps all.
    field_exact_within: an object's distance field
        (:class:`~ddgc_bench.metrics.fields.RefinedGridField`) is exact (nearest-face distance)
        wherever its certified bound does not rule out a distance below this; farther away its
        value is the grid's, kept within the certified bounds.
    """

    contact_distance: float = 2.0e-4
    autograsp_step: float = 0.01
    rigid_atol: float = 1.0e-6
    autograsp_bisect: float = 1.0e-4
    autograsp_max_cycles: int = 500
    hand_point_spacing: float = 1.5e-3
    contact_merge_distance: float = 5.0e-3
    max_contacts_per_link: int = 2
    field_exact_within: float = 1.0e-2


DEFAULT_TOLERANCES = Tolerances()

#: Radians: a method's DOF at most this far outside the BH8-280 limits is clamped onto the limit
#: where its output enters the harness (a float32 network or refinement lands a few 1e-7 rad past
#: a limit); further outside is the method's error. Not a :class:`Tolerances` field, because
#: those key the canonical-grasp cache and this does not change any canonical grasp.
DOF_LIMIT_SLACK = 1.0e-5


@dataclass(frozen=True)
class QualityConfig:
    """Conventions of the epsilon / volume grasp qualities (see :mod:`ddgc_bench.metrics.quality`).

    mu: static friction coefficient; GraspIt!'s rubber (BH8-280 links) on its default wood = 1.0.
    cone: ``"point8"`` (point contact with friction, 8 edges) or ``"soft20"`` (soft contact,
        20 edges, needs per-contact torsion limits).
    qhull_options: options passed to qhull for the 6-D hull (the volume, and epsilon where the
        compiled wrench hull cannot certify a set). ``QJ`` (joggled input) as on the reference
        sheet; ``Pp`` silences precision warnings. scipy always adds ``Qt``.
    closure_tol: epsilon at or below this counts as "origin not strictly inside" (→ −1).
    rank_rtol: wrench sets whose smallest/largest singular value (after centring) is below this
        do not span 6-D and give −1 "degenerate" without calling qhull.
    precheck_iterations: Gilbert (Frank–Wolfe) iterations used to certify cheaply that the
        origin lies outside the hull; certified sets skip qhull. 0 disables the pre-check. Used
        where the volume is computed (or numba is missing); epsilon alone does not need it.
    volume_when_outside: GraspIt! reports the hull volume even for non-force-closure grasps;
        set True to reproduce that (costs one qhull per grasp). False: volume 0.0 for grasps
        certified outside by the pre-check.
    hull: ``"exact"`` (default): epsilon of the exact hull. ``"graspit"``: GraspIt!'s own
        computation, qhull with :attr:`graspit_qhull_options` on every set; where that qhull
        stops with an error (it does on many soft-contact sets, whose exact hull is often force
        closure) epsilon is −1 and the volume 0, as GraspIt! reports them.
    graspit_qhull_options: GraspIt!'s ``gws.cpp`` options (its ``n`` only asks for normals).
    """

    mu: float = 1.0
    cone: str = "point8"
    qhull_options: str = "QJ Pp"
    closure_tol: float = 1.0e-9
    rank_rtol: float = 1.0e-9
    precheck_iterations: int = 200
    volume_when_outside: bool = False
    hull: str = "exact"
    graspit_qhull_options: str = "Pp Qx QJ C-0.0001"


DEFAULT_QUALITY = QualityConfig()


@dataclass(frozen=True)
class ImportConfig:
    """Limits of sanitising large meshes (``ddgc-bench objects import``, user mesh sets).

    large_mesh_faces: a mesh with more faces than this gets a warning before it is sanitised
        (about 5 s and 0.2 GB per 100,000 faces on one core, see ``objects import --help``) and
        a status line per sanitising stage; ``max_faces`` / ``--max-faces`` decimates it first.
    """

    large_mesh_faces: int = 200_000


DEFAULT_IMPORT = ImportConfig()
