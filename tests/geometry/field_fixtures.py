"""Meshes and query points for the distance-field property tests (and
``benchmarks/bench_field_accuracy.py``): thin walls, sharp edges, concave edges."""

from __future__ import annotations

import os

import numpy as np
import trimesh


def fixtures(graspit_dir=None) -> dict:
    """Watertight test meshes by name: a 1 mm tube wall, a 15° wedge, a concave L, and the
    GraspIt! flask when ``graspit_dir`` (holding flask.obj) is given."""
    tube = trimesh.creation.annulus(r_min=0.029, r_max=0.030, height=0.08, sections=48)
    edge = np.array([[0.0, 0.0, -0.03], [0.0, 0.0, 0.03]])
    back = np.array([[0.06, y, z] for y in (-0.008, 0.008) for z in (-0.03, 0.03)])
    wedge = trimesh.convex.convex_hull(np.vstack([edge, back]))
    arm = trimesh.creation.box((0.02, 0.06, 0.02),
                               transform=trimesh.transformations.translation_matrix((0.02, 0.02, 0.0)))
    ell = trimesh.boolean.union([trimesh.creation.box((0.06, 0.02, 0.02)), arm], engine="manifold")
    out = {"thin tube (1 mm wall)": tube, "wedge (15 deg edge)": wedge, "concave L": ell}
    if graspit_dir is not None and os.path.isfile(os.path.join(graspit_dir, "flask.obj")):
        out["graspit flask"] = trimesh.load(os.path.join(graspit_dir, "flask.obj"), force="mesh")
    return out


def sample_points(mesh: trimesh.Trimesh, n: int, seed: int) -> np.ndarray:
    """``(n, 3)`` points: two thirds within 12 mm of the surface (random direction and offset),
    one third uniform over the bounding box padded by 15 % of its largest extent."""
    rng = np.random.default_rng(seed)
    m = 2 * n // 3
    s, _ = trimesh.sample.sample_surface(mesh, m, seed=seed)
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    near = s + d * rng.uniform(0.0, 0.012, (m, 1))
    lo, hi = mesh.bounds
    pad = 0.15 * float(np.ptp(mesh.bounds, axis=0).max())
    far = rng.uniform(lo - pad, hi + pad, (n - m, 3))
    return np.concatenate([near, far])
