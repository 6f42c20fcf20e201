"""Collision-check throughput: a 9-link hand against a 3-object scene plus table.

Run: python benchmarks/bench_collision.py [--grasps 2000] [--repeats 5]
Prints the median over repeats of hand poses checked per second (one core) for
``any_collision`` (yes/no against the whole scene) and ``collision_flags`` (per object + table).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ddgc_bench.geometry.collision import (  # noqa: E402
    CollisionScene,
    any_collision,
    bvh_from_trimesh,
    collision_flags,
)


def hand_links():
    """9 BH8-280-sized stand-ins: palm, 2 knuckles, 3 proximal, 3 distal (~2.3k triangles)."""
    palm = trimesh.creation.cylinder(radius=0.045, height=0.08, sections=48)
    knuckle = trimesh.creation.capsule(height=0.03, radius=0.012, count=[16, 16])
    prox = trimesh.creation.capsule(height=0.05, radius=0.012, count=[16, 16])
    dist = trimesh.creation.capsule(height=0.045, radius=0.01, count=[16, 16])
    return [palm, knuckle, knuckle.copy(), prox, prox.copy(), prox.copy(), dist, dist.copy(),
            dist.copy()]


def scene_objects():
    a = trimesh.creation.icosphere(subdivisions=4, radius=0.04)  # 5120 triangles
    a.apply_translation((0.0, 0.0, 0.04))
    b = trimesh.creation.box(extents=(0.06, 0.1, 0.12))
    b.apply_translation((0.12, 0.0, 0.06))
    c = trimesh.creation.annulus(r_min=0.02, r_max=0.035, height=0.1, sections=64)
    c.apply_translation((-0.1, 0.08, 0.05))
    return {"ball": a, "box": b, "mug": c}


def random_poses(rng, B):
    """Hand 9-link poses scattered over the scene (offsets fixed per link, random hand pose)."""
    offs = np.array([[0, 0, 0], [0.025, 0.03, 0.05], [-0.025, 0.03, 0.05], [0.025, 0.03, 0.09],
                     [-0.025, 0.03, 0.09], [0, -0.03, 0.09], [0.025, 0.03, 0.14],
                     [-0.025, 0.03, 0.14], [0, -0.03, 0.14]])
    P = np.tile(np.eye(4), (B, 9, 1, 1))
    for b in range(B):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        t = rng.uniform([-0.25, -0.25, 0.0], [0.25, 0.25, 0.3])
        P[b, :, :3, :3] = R
        P[b, :, :3, 3] = t + offs @ R.T
    return P


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grasps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    geoms = [bvh_from_trimesh(m) for m in hand_links()]
    scene = CollisionScene(scene_objects(), table_height=0.0)
    P = random_poses(rng, args.grasps)
    for name, fn in (("any_collision", lambda: any_collision(geoms, P, scene)),
                     ("collision_flags", lambda: np.c_[collision_flags(geoms, P, scene)])):
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t)
        frac = float(np.asarray(out).reshape(len(P), -1).any(axis=1).mean())
        print(f"{name:16s} {args.grasps / np.median(times):9.0f} hand poses/s "
              f"(9 links vs 3 objects + table; {100 * frac:.0f}% colliding)")


if __name__ == "__main__":
    main()
