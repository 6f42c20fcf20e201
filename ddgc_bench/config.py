"""Typed, frozen configuration: the one place where tolerances and metric conventions live."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class Closing(str, Enum):
    """How the fingers are brought onto the object: by the evaluator
    (:func:`ddgc_bench.metrics.evaluate_grasps`) and, as ``MethodOutput.closing``, by the harness
    for a method's grasps."""

    OPEN = "open"            # autograsp from fully open fingers (with the given spread)
    FROM_DOFS = "from_dofs"  # autograsp from the given flexions (GraspIt! from a planned posture)
    NONE = "none"            # the given DOFs are final: contacts only

    def __str__(self) -> str:
        return self.value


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
        see :mod:`ddgc_bench.sim.contacts` for how it relates to ``contact_distance``).
    contact_merge_distance: contact points of one link closer than this (same cubic cell) are
        merged into one contact, the nearest to the surface (bounds the number of wrenches).
    max_contacts_per_link: at most this many contacts are kept per link and grasp (farthest-point
        selection over the merged contacts); 0 keeps all. Used by ``contact_model="merged"``.
    contact_model: ``"graspit"``: one contact per link in contact, its point nearest the object
        (GraspIt!'s closest-point contacts: it reports one per touching link);
        ``"merged"``: the earlier model, contacts merged in ``contact_merge_distance`` cells,
        at most ``max_contacts_per_link`` per link (see :mod:`ddgc_bench.sim.contacts`).
    torsion_fit_radius: mesh vertices within this distance of a contact enter the paraboloid
        fits of the local curvature (:mod:`ddgc_bench.sim.torsion`).
    torsion_default_radius: relative radius of curvature used where the fits give none that is
        positive and finite (GraspIt!: 20 mm).
    torsion_youngs, torsion_thickness, torsion_force: the mattress model of soft contacts:
        Young's modulus (the larger of the two bodies; BH8-280 links 1500, SI as GraspIt! uses
        it), layer thickness (m) and nominal normal force (N) (GraspIt!: 1500, 3 mm, 5 N).
    field_exact_within: an object's distance field
        (:class:`~ddgc_bench.geometry.fields.RefinedGridField`) is exact (nearest-face distance)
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
    contact_model: str = "graspit"
    torsion_fit_radius: float = 3.0e-3
    torsion_default_radius: float = 2.0e-2
    torsion_youngs: float = 1500.0
    torsion_thickness: float = 3.0e-3
    torsion_force: float = 5.0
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

    mu: static friction coefficient of the hand–object contacts; GraspIt!'s rubber (BH8-280
        links) on its default wood = 1.0. This default is the harness's μ: the ``--friction``
        default of ``run``, ``score``, ``clear`` and ``gen`` (:func:`quality_config`), and the
        hand–object friction of the physics (``ExecutionConfig.mu_hand``).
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

#: the grasp qualities a run can rank by (``ddgc-bench run --quality``): ``"exact"`` and
#: ``"graspit"`` are GraspIt!'s ε with :attr:`QualityConfig.hull` of that name; ``"paper-code"``
#: ranks by the DDGC / Multi-FinGAN evaluation code's value (:mod:`ddgc_bench.metrics.paper_code`),
#: its ε computed with the exact hull. Every run stores its ε and the paper-code value per grasp.
QUALITIES = ("exact", "graspit", "paper-code")


def check_friction(mu: float) -> float:
    """``mu`` as a float: a friction coefficient (``--friction``) must be finite and at least 0
    (0: frictionless contacts, each a single normal force); InputError otherwise."""
    import math

    from ddgc_bench.errors import InputError

    try:
        value = float(mu)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"--friction {mu}: give a finite friction coefficient >= 0 (the harness's "
                         f"default: {DEFAULT_QUALITY.mu})")
    return value


def quality_config(name: str, base: QualityConfig = DEFAULT_QUALITY,
                   friction: float | None = None) -> QualityConfig:
    """The :class:`QualityConfig` of the ε a run of quality ``name`` (one of :data:`QUALITIES`)
    computes; an unknown name is an :class:`~ddgc_bench.errors.InputError` with a did-you-mean.

    ``exact`` and ``paper-code``: ``base`` (8-edge point contacts, the exact hull; paper-code
    only ranks differently). ``graspit``: what the real GraspIt! computes for the BH8-280: soft
    contacts (20 edges, each contact's torsion from the local curvature) and GraspIt!'s own qhull
    call, its failures included. ``friction``: the contacts' μ (``--friction``; None: the base's,
    :attr:`QualityConfig.mu`), checked by :func:`check_friction`."""
    from dataclasses import replace

    from ddgc_bench.errors import unknown_name_error

    if name not in QUALITIES:
        raise unknown_name_error("quality", name, QUALITIES)
    if friction is not None:
        base = replace(base, mu=check_friction(friction))
    if name == "graspit":
        return replace(base, cone="soft20", hull="graspit")
    return replace(base, hull="exact")


@dataclass(frozen=True)
class PaperCodeConfig:
    """Constants of the DDGC / Multi-FinGAN public evaluation code (``test.py``;
    ``docs/reference/ddgc-and-multifingan.md`` §6, §1.5), see :mod:`ddgc_bench.metrics.paper_code`.

    touch_distance: a hand part touches when one of its candidate vertices is within this of a
        target surface sample (``--threshold_contact`` 0.009 m).
    refine_distance: the finger sweep stops a finger at the first flexion where one of its
        candidate vertices is within this of a target sample (``test.py``'s 0.004 m).
    n_samples: surface samples of the target (800).
    sample_seed: seed of those samples (the same target gets the same samples in every run).
    sweep_steps: flexions of the sweep, evenly from open to the limit (41: 0–140° in 3.5°).
    min_parts: fewest touching parts for the value to be computed (3); fewer give 0.
    hull_tol: barycentric slack of the min-norm hull enumeration.
    candidates: candidate points per part kind ``(palm, proximal, distal)``, as many as the
        paper's candidate vertices of Barrett's meshes (14, 48, 62).
    """

    touch_distance: float = 9.0e-3
    refine_distance: float = 4.0e-3
    n_samples: int = 800
    sample_seed: int = 0
    sweep_steps: int = 41
    min_parts: int = 3
    hull_tol: float = 1.0e-12
    candidates: tuple[int, int, int] = (14, 48, 62)


DEFAULT_PAPER_CODE = PaperCodeConfig()


@dataclass(frozen=True)
class ImportConfig:
    """Limits of sanitising large meshes (``ddgc-bench objects import``, user mesh sets).

    large_mesh_faces: a mesh with more faces than this gets a warning before it is sanitised
        (its time and memory grow with the face count; ``objects import --help`` gives figures) and
        a status line per sanitising stage; ``max_faces`` / ``--max-faces`` decimates it first.
    """

    large_mesh_faces: int = 200_000


DEFAULT_IMPORT = ImportConfig()
