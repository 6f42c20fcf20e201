"""An EGAD-style procedural object generator, seeded and byte-deterministic.

EGAD (Morrison et al. 2020) evolves compositional pattern-producing networks (CPPNs) with NEAT and
queries them on a 25³ voxel grid. Here the networks are drawn at random instead of evolved (there
is no MAP-Elites search): a small feed-forward DAG over the inputs ``x, y, z`` (in [−1, 1]), the
radii ``rxy, rxz, ryz, rxyz`` and a bias, with sin / sigmoid / gauss / identity / tanh / abs
activations and one output ``w``; a voxel is solid where ``w > 0.5``. The voxels are opened, the
largest connected component kept, the surface extracted by marching cubes, Humphrey-smoothed
(β = 0.25), checked watertight and outward-oriented, centred at its centre of mass and scaled so
that its largest bounding-box extent is 0.10 m, as EGAD's meshes are.

Everything flows from ``numpy.random.default_rng(seed)`` and uses only elementwise numpy,
``scipy.ndimage`` and ``skimage`` operations (no BLAS reductions, no threads), so the same seed
gives bytewise-identical vertex and face arrays, in any process. A network whose solid is
degenerate (too little or too much, several pieces, a non-watertight surface, too many vertices) is
rejected and the next network is drawn from the same stream, so the redraw is deterministic too.

:func:`shape_complexity` is EGAD's complexity axis (entropy of the vertex angular-deficit histogram,
after Auerbach & Bongard). :func:`egad_eval_grid` picks 49 seeds stratified like EGAD's A0..G6
evaluation set; :func:`egad_train_seeds` gives training seeds from a disjoint seed space.

No mesh decimation is applied: trimesh's ``simplify_quadric_decimation`` needs the optional
``fast_simplification`` package, which is not a dependency; the grid resolution keeps vertex counts
moderate instead (a few thousand at 25³) and meshes over ``MAX_VERTICES`` are redrawn.
"""

from __future__ import annotations

import functools
import logging

import numpy as np
import trimesh
from scipy import ndimage
from scipy.optimize import linear_sum_assignment

from ddgc_bench.errors import InputError, MeshError

log = logging.getLogger(__name__)

DEFAULT_RESOLUTION = 25
DEFAULT_MAX_EXTENT = 0.10
MAX_VERTICES = 5000
MAX_ATTEMPTS = 64
GRIPPER_MIN_EXTENT_RATIO = 0.8

# Solid fraction of the grid that a network must produce (before opening), and the fraction the
# kept component must still fill; outside these a network is redrawn.
_FILL_RANGE = (0.04, 0.70)
_MIN_COMPONENT_FRACTION = 0.03

# Complexity histogram: fixed bins so that the measure is comparable between meshes. The angular
# deficit 2π − Σθ is < 2π at every vertex; values under −π (strong saddles) are clipped into the
# first bin. A bin is 9.4/512 ≈ 0.018 rad wide, so a smooth, evenly tessellated surface (deficits
# all ≈ 4π/n_vertices) falls into one or two bins (H ≈ 0) and bumps spread it out.
COMPLEXITY_BINS = 512
COMPLEXITY_RANGE = (-np.pi, 2.0 * np.pi)

# Seed spaces: eval-grid candidates are even, training seeds odd, so they never meet.
_SEED_SPACE = 2**30
_EVAL_STREAM = 0xE7A1
_TRAIN_STREAM = 0x7A1E
_POOL_PER_CELL = 8

_INPUT_NAMES = ("x", "y", "z", "rxy", "rxz", "ryz", "rxyz", "bias")

# A CPPN node: (activation name, source indices, weights).
Node = tuple[str, list[int], list[float]]


# --------------------------------------------------------------------------- CPPN


def _act_sigmoid(v: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(2.5 * v))  # = 1 / (1 + exp(−5v)), without overflow


def _act_gauss(v: np.ndarray) -> np.ndarray:
    return np.exp(-2.5 * np.minimum(v * v, 100.0))


_ACTIVATIONS = {
    "sin": lambda v: np.sin(2.0 * v),
    "sigmoid": _act_sigmoid,
    "gauss": _act_gauss,
    "identity": lambda v: v,
    "tanh": np.tanh,
    "abs": np.abs,
}
# A tuple, not the dict's keys, fixes the order in which activations are indexed by the rng.
_ACTIVATION_NAMES = ("sin", "sigmoid", "gauss", "identity", "tanh", "abs")


def cppn_inputs(resolution: int) -> np.ndarray:
    """The CPPN's inputs on a cubic grid.

    Returns ``(8, r, r, r) float64``: x, y, z in [−1, 1] (``ij`` indexing), the radii rxy, rxz,
    ryz, rxyz and a bias plane of ones.
    """
    t = np.linspace(-1.0, 1.0, resolution)
    x, y, z = np.meshgrid(t, t, t, indexing="ij")
    return np.stack([
        x, y, z,
        np.sqrt(x * x + y * y), np.sqrt(x * x + z * z), np.sqrt(y * y + z * z),
        np.sqrt(x * x + y * y + z * z), np.ones_like(x),
    ])


def random_cppn(rng: np.random.Generator) -> list[Node]:
    """Draw a random feed-forward CPPN.

    Returns the node list in evaluation order; node ``k`` is ``(activation, sources, weights)`` and
    its sources index the 8 inputs (0..7) followed by the earlier nodes (8, 9, ...). The last node
    is the output, passed through a sigmoid so that ``w`` lies in (0, 1).
    """
    n_in = len(_INPUT_NAMES)
    n_hidden = int(rng.integers(2, 9))
    # A per-network weight scale spreads the set from smooth blobs (small weights) to intricate,
    # high-frequency shapes (large weights), as EGAD's map spans simple to complex.
    sigma = float(rng.uniform(0.6, 3.5))
    nodes = []
    for j in range(n_hidden):
        available = n_in + j
        fan_in = int(rng.integers(1, min(4, available) + 1))
        # Favour recent nodes so that the DAG is deep, not a row of independent units.
        p = np.arange(1, available + 1, dtype=float)
        p /= p.sum()
        sources = sorted(int(s) for s in rng.choice(available, size=fan_in, replace=False, p=p))
        weights = [float(w) for w in rng.normal(0.0, sigma, size=fan_in)]
        act = _ACTIVATION_NAMES[int(rng.integers(len(_ACTIVATION_NAMES)))]
        nodes.append((act, sources, weights))
    # The output reads the last hidden node, a random subset of the others, and the bias.
    last = n_in + n_hidden - 1
    others = [k for k in range(n_in, last) if rng.random() < 0.4]
    out_sources = others + [last, n_in - 1]
    out_weights = [float(w) for w in rng.normal(0.0, sigma, size=len(out_sources))]
    # A radial term on rxyz in most networks keeps shapes compact (evolved EGAD shapes mostly are);
    # without it many random networks fill the grid out to its faces.
    if rng.random() < 0.5:
        out_sources.append(6)
        out_weights.append(-abs(float(rng.normal(2.0, 0.75))))
    nodes.append(("sigmoid", out_sources, out_weights))
    return nodes


def evaluate_cppn(nodes: list[Node], inputs: np.ndarray) -> np.ndarray:
    """Evaluate a CPPN on a grid of inputs ``(8, r, r, r)``; returns ``w`` as ``(r, r, r) float64``.

    Weighted sums are accumulated in a fixed order with elementwise operations (never a BLAS
    reduction) so that the result is bitwise reproducible.
    """
    values = list(inputs)
    for act, sources, weights in nodes:
        acc = np.zeros_like(values[0])
        for s, w in zip(sources, weights):
            acc += w * values[s]
        values.append(_ACTIVATIONS[act](acc))
    return values[-1]


def _draw_solid(rng: np.random.Generator, inputs: np.ndarray) -> np.ndarray | None:
    """One network's solid voxels ``(r, r, r) bool``, or None when the network is degenerate.

    The output is shifted before its final sigmoid so that ``w > 0.5`` fills a target fraction of
    the grid drawn uniformly from [0.10, 0.45]; the threshold itself stays at 0.5.
    """
    nodes = random_cppn(rng)
    target = float(rng.uniform(0.10, 0.45))
    act, sources, weights = nodes[-1]
    pre = evaluate_cppn(nodes[:-1] + [("identity", sources, weights)], inputs)
    shift = float(np.quantile(pre, 1.0 - target))
    w = _ACTIVATIONS[act](pre - shift)
    solid = w > 0.5
    fill = float(solid.mean())
    if not _FILL_RANGE[0] <= fill <= _FILL_RANGE[1]:
        return None
    solid = ndimage.binary_opening(solid)
    labels, n = ndimage.label(solid)
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())[1:]
    keep = int(np.argmax(sizes)) + 1  # argmax takes the first of equal sizes: deterministic
    if sizes[keep - 1] < _MIN_COMPONENT_FRACTION * solid.size:
        return None
    return labels == keep


# --------------------------------------------------------------------------- mesh


def _voxels_to_mesh(solid: np.ndarray) -> trimesh.Trimesh | None:
    """Marching cubes + Humphrey smoothing of a solid ``(r, r, r) bool``, in voxel units.

    Returns None when the surface is not a single watertight, consistently wound piece or has more
    than ``MAX_VERTICES`` vertices.
    """
    from skimage.measure import marching_cubes

    padded = np.pad(solid.astype(np.float64), 2)
    verts, faces, _, _ = marching_cubes(padded, level=0.5, method="lewiner")
    mesh = trimesh.Trimesh(verts, faces, process=True)
    if len(mesh.vertices) > MAX_VERTICES:
        return None
    parts = mesh.split(only_watertight=False)
    if len(parts) != 1:
        # The voxels form one 6-connected piece, but marching cubes may cut edge-only contacts.
        areas = np.array([p.area for p in parts])
        mesh = parts[int(np.argmax(areas))]
    trimesh.smoothing.filter_humphrey(mesh, alpha=0.1, beta=0.25, iterations=10)
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        return None
    if mesh.volume < 0:
        mesh.invert()
    if mesh.volume <= 0:
        return None
    return mesh


def _scale_and_centre(mesh: trimesh.Trimesh, max_extent: float) -> trimesh.Trimesh:
    """Centre at the centre of mass, scale so that the largest axis-aligned extent is max_extent."""
    vertices = mesh.vertices - mesh.center_mass
    vertices = vertices * (max_extent / float(np.max(np.ptp(vertices, axis=0))))
    return trimesh.Trimesh(vertices, mesh.faces, process=False)


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive number of metres, got {value!r}")
    return value


def generate_mesh(seed: int, resolution: int = DEFAULT_RESOLUTION,
                  max_extent: float = DEFAULT_MAX_EXTENT,
                  gripper_width: float | None = None) -> trimesh.Trimesh:
    """Generate the EGAD-style object for ``seed``.

    seed: a non-negative integer; the same seed (and arguments) gives bytewise-identical
        ``vertices (n, 3) float64`` and ``faces (m, 3) int64``.
    resolution: voxels per grid side (EGAD: 25); 12..64.
    max_extent: the largest axis-aligned bounding-box extent of the result, metres (EGAD: 0.10).
    gripper_width: when given, :func:`fit_to_gripper` is applied afterwards.

    The mesh is watertight, outward-oriented and centred at its centre of mass (the origin).
    Raises :class:`MeshError` if no valid network turns up in ``MAX_ATTEMPTS`` draws (not seen in
    practice) and :class:`InputError` for bad arguments.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) \
            or not 12 <= resolution <= 64:
        raise InputError(f"resolution must be an integer in 12..64, got {resolution!r}")
    max_extent = _check_positive("max_extent", max_extent)
    mesh = _generate_voxel_mesh(int(seed), int(resolution))
    mesh = _scale_and_centre(mesh, max_extent)
    if gripper_width is not None:
        mesh = fit_to_gripper(mesh, gripper_width)
    return mesh


@functools.lru_cache(maxsize=4)
def _inputs_cached(resolution: int) -> np.ndarray:
    inputs = cppn_inputs(resolution)
    inputs.flags.writeable = False
    return inputs


def _generate_voxel_mesh(seed: int, resolution: int) -> trimesh.Trimesh:
    rng = np.random.default_rng(seed)
    inputs = _inputs_cached(resolution)
    for attempt in range(MAX_ATTEMPTS):
        solid = _draw_solid(rng, inputs)
        mesh = None if solid is None else _voxels_to_mesh(solid)
        if mesh is not None:
            if attempt:
                log.debug("seed %d: accepted network %d", seed, attempt)
            return mesh
    raise MeshError(f"EGAD generator: no valid shape for seed {seed} in {MAX_ATTEMPTS} networks; "
                    "try another seed or resolution")


def obj_text(mesh: trimesh.Trimesh) -> str:
    """The mesh as Wavefront OBJ text (vertices and faces only), independent of cached state.

    ``mesh.export("obj")`` adds vertex normals when they happen to be cached, so two equal meshes
    can export differently; this writes positions (8 decimals) and faces only.
    """
    return trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_color=False,
                                           include_texture=False)


def fit_to_gripper(mesh: trimesh.Trimesh, width: float, max_extent: float | None = None,
                   oriented: bool = False) -> trimesh.Trimesh:
    """EGAD's gripper-width rule: shrink a mesh whose smallest extent exceeds 0.8 × width.

    width: the gripper's maximum opening, metres.
    max_extent: when given, first scale so that the largest extent equals it (EGAD's
        ``prepare_meshes.py`` does this with ``max_extent = width``).
    oriented: measure extents on the oriented bounding box instead of the axis-aligned one.

    If the smallest extent then exceeds 0.8 × width, the mesh is scaled uniformly (about the
    origin) so that it equals 0.8 × width; otherwise it is returned unchanged in size. Returns a
    new mesh; the input is not modified.
    """
    width = _check_positive("width", width)

    def extents(m: trimesh.Trimesh) -> np.ndarray:
        return m.bounding_box_oriented.primitive.extents if oriented else m.extents

    out = mesh.copy()
    if max_extent is not None:
        out.apply_scale(_check_positive("max_extent", max_extent) / float(np.max(extents(out))))
    limit = GRIPPER_MIN_EXTENT_RATIO * width
    smallest = float(np.min(extents(out)))
    if smallest > limit:
        out.apply_scale(limit / smallest)
    return out


# --------------------------------------------------------------------------- descriptors


def shape_complexity(mesh: trimesh.Trimesh) -> float:
    """EGAD's shape complexity: entropy (nats) of the per-vertex angular-deficit histogram.

    The deficit at a vertex is 2π minus the sum of its incident face angles (zero on flat and
    evenly curved-out patches, large at sharp tips, negative at saddles). The histogram has
    ``COMPLEXITY_BINS`` = 512 fixed bins over ``COMPLEXITY_RANGE`` = [−π, 2π] (values outside are
    clipped into the end bins), so values are comparable between meshes of a similar tessellation.
    EGAD maps H to its complexity axis as ``clip(H − 1, 0, 4) / 4`` (see
    :func:`egad_complexity_axis`).
    """
    defects = np.clip(np.asarray(mesh.vertex_defects, dtype=np.float64), *COMPLEXITY_RANGE)
    if defects.size == 0:
        raise MeshError("shape_complexity: the mesh has no vertices")
    counts, _ = np.histogram(defects, bins=COMPLEXITY_BINS, range=COMPLEXITY_RANGE)
    p = counts[counts > 0] / defects.size
    return float(-np.sum(p * np.log(p)))


def egad_complexity_axis(h: float | np.ndarray) -> float | np.ndarray:
    """EGAD's mapping of complexity entropy to [0, 1]: ``clip(H − 1, 0, 4) / 4``."""
    return np.clip(np.asarray(h, dtype=np.float64) - 1.0, 0.0, 4.0) / 4.0


def difficulty_proxy(mesh: trimesh.Trimesh) -> float:
    """A geometric stand-in for EGAD's Dex-Net grasp difficulty: ``1 − volume / hull volume``.

    EGAD's second axis is the 75th-percentile Ferrari–Canny quality of sampled antipodal grasps;
    without a grasp planner at this layer, non-convexity (1 − solidity) is used: convex blobs are
    easy to enclose, deep concavities and thin branches are not. In [0, 1).
    """
    return float(1.0 - mesh.volume / mesh.convex_hull.volume)


# --------------------------------------------------------------------------- seed sets


def _seed_stream(stream: int, seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(stream,)))


def _distinct_seeds(rng: np.random.Generator, n: int, parity: int) -> list[int]:
    """n distinct seeds of the given parity (0: eval pool, 1: training), in draw order."""
    out: list[int] = []
    seen: set[int] = set()
    while len(out) < n:
        for k in rng.integers(0, _SEED_SPACE, size=n - len(out)):
            s = 2 * int(k) + parity
            if s not in seen:
                seen.add(s)
                out.append(s)
    return out


def _check_count(name: str, n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"{name} must be a non-negative integer, got {n!r}")
    return int(n)


def egad_train_seeds(n: int, seed: int = 1) -> list[int]:
    """``n`` distinct training seeds for :func:`generate_mesh`.

    Training seeds are odd and every seed :func:`egad_eval_grid` can pick is even, so the two never
    overlap, whatever ``seed`` either is called with. Deterministic in ``(n, seed)``; a longer list
    extends a shorter one with the same ``seed``.
    """
    n = _check_count("n", n)
    return _distinct_seeds(_seed_stream(_TRAIN_STREAM, _check_count("seed", seed)), n, parity=1)


def _quantile_rank(values: np.ndarray) -> np.ndarray:
    """Empirical quantiles in [0, 1] of ``values (n,)``; ties broken by position (stable)."""
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values), dtype=np.float64)
    ranks[order] = np.arange(len(values), dtype=np.float64)
    return ranks / max(len(values) - 1, 1)


@functools.lru_cache(maxsize=8)
def _eval_grid_cached(seed: int, size: int, resolution: int) -> tuple[tuple[str, int], ...]:
    n_cells = size * size
    pool = _distinct_seeds(_seed_stream(_EVAL_STREAM, seed), _POOL_PER_CELL * n_cells, parity=0)
    complexity = np.empty(len(pool))
    difficulty = np.empty(len(pool))
    for i, s in enumerate(pool):
        # Descriptors are scale-free, so the unscaled voxel-unit mesh will do.
        mesh = _generate_voxel_mesh(s, resolution)
        complexity[i] = shape_complexity(mesh)
        difficulty[i] = difficulty_proxy(mesh)
    points = np.stack([_quantile_rank(complexity), _quantile_rank(difficulty)], axis=1)
    centres = (np.arange(size) + 0.5) / size
    cells = np.stack(np.meshgrid(centres, centres, indexing="ij"), axis=-1).reshape(-1, 2)
    cost = ((cells[:, None, :] - points[None, :, :]) ** 2).sum(axis=-1)
    rows, cols = linear_sum_assignment(cost)
    names = [f"{chr(ord('A') + i)}{j}" for i in range(size) for j in range(size)]
    return tuple((names[r], pool[c]) for r, c in zip(rows, cols))


def egad_eval_grid(seed: int = 0, size: int = 7,
                   resolution: int = DEFAULT_RESOLUTION) -> dict[str, int]:
    """Seeds for an evaluation set stratified like EGAD's 7×7 grid, named ``A0`` .. ``G6``.

    The letter is the complexity bin (A simplest .. G most complex, by :func:`shape_complexity`)
    and the digit the difficulty bin (0 easiest), by the geometric proxy :func:`difficulty_proxy`
    (1 − solidity) in place of EGAD's Dex-Net grasp quality. A pool of ``8 × size²`` candidate
    seeds is drawn deterministically from ``seed``; both descriptors are normalised to their
    empirical quantiles in the pool; each cell gets a distinct candidate, chosen by an optimal
    assignment (minimum total squared distance to the cell centres), so every cell is filled.

    Returns ``{name: seed}`` with ``size²`` entries in name order; pass the seed to
    :func:`generate_mesh` with the same ``resolution``.
    """
    seed = _check_count("seed", seed)
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or not 1 <= size <= 10:
        raise InputError(f"size must be an integer in 1..10, got {size!r}")
    return dict(_eval_grid_cached(seed, int(size), int(resolution)))
