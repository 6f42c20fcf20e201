"""Accuracy of the object distance field against exact mesh distances (issue #15).

For thin-shell, sharp-edge and concave fixtures (and GraspIt!'s flask where its meshes are
present), random points near the surface and across the grid box are compared with the exact
signed distance (trimesh closest point, winding-number sign):

* max |signed_distance − exact| where |exact| < 10 mm;
* lower-bound violations: points where ``field_lower_bound`` (what the point-tree culling uses)
  exceeds the exact distance, and by how much at most.

    python benchmarks/bench_field_accuracy.py [--points 4000] [--resolution 64]

Uses only the fields' public API, so the same script measures older commits too.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

import numpy as np
import trimesh

# measure this checkout, not whichever ddgc_bench an editable install points at
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from tests.geometry.field_fixtures import fixtures, sample_points  # noqa: E402  (the tests' meshes)

log = logging.getLogger("bench_field_accuracy")


def measure(field, mesh: trimesh.Trimesh, points: np.ndarray, exact: np.ndarray | None = None,
            within: float = 0.01) -> dict:
    """Figures of ``field`` at ``points (n, 3)`` against the exact signed distance ``(n,)``."""
    from ddgc_bench.geometry.winding import exact_signed_distance
    from ddgc_bench.geometry.fields import field_lower_bound

    ex = exact_signed_distance(mesh, points) if exact is None else exact
    sd = field.signed_distance(points)
    lb = field_lower_bound(field, points)
    near = np.abs(ex) < within
    err = np.abs(sd - ex)[near]
    over = lb - ex
    return {"points": len(points), "near": int(near.sum()), "max_err_near": float(err.max(initial=0.0)),
            "p99_err_near": float(np.quantile(err, 0.99)) if len(err) else 0.0,
            "wrong_sign_near": int(((sd < 0) != (ex < 0))[near & (np.abs(ex) > 1e-6)].sum()),
            "lb_violations": int((over > 1e-12).sum()), "lb_max_excess": float(max(over.max(), 0.0))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=4000)
    ap.add_argument("--resolution", type=int, default=64, help="SDF grid nodes per axis (canonical: 64)")
    ap.add_argument("--graspit", default=os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(
        __file__))), "..", "shared", "reference-data", "graspit-meshes"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from ddgc_bench.geometry.fields import RefinedGridField
    from ddgc_bench.geometry.sdf import compute_sdf_grid

    for i, (name, mesh) in enumerate(fixtures(args.graspit).items()):
        field = RefinedGridField.from_grid_and_mesh(compute_sdf_grid(mesh, resolution=args.resolution), mesh)
        r = measure(field, mesh, sample_points(mesh, args.points, seed=i))
        log.info("%-22s %d points (%d within 10 mm): max error %.3g mm (p99 %.3g), wrong sign %d; "
                 "lower bound above exact at %d points, by up to %.3g mm", name, r["points"], r["near"],
                 r["max_err_near"] * 1e3, r["p99_err_near"] * 1e3, r["wrong_sign_near"],
                 r["lb_violations"], r["lb_max_excess"] * 1e3)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
