"""Where a GraspIt! planner chain spends its time: the compiled evaluation of one search state.

A 4-object egad-val scene (``generate_scene(get_object_set("egad-val"), 4, seed)``, target 0);
a plan (2 chains, 75,000 steps, one thread; its tries and illegal tries are printed) gives its
best states, and ``--states`` neighbours of them are drawn at the neighbour temperatures
``--temperatures`` (the chain's late phase). Each set is evaluated by the
chain's own kernel (``kernel_chain.evaluate_batch``, one thread) with the contact energy
(collision test and the 16 virtual contacts) and with the planner's default
``guided_potential_quality`` (adds the ε force hull); then the legal and the illegal states
apart (collision test only for the illegal ones, which stop there). Last, one trilinear lookup
of the target's SDF grid (``kernel_eval.grid_value``, the unit of the collision test) timed over
200,000 points drawn around the target's centre (standard deviation 1 mm, then 1 cm).

    python benchmarks/bench_graspit_eval.py [--seed 0] [--states 20000] [--temperatures 1e-3,1e-2]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _per_state(fn, X) -> float:
    fn(X[:10])  # compiled (or loaded) outside the timing
    t0 = time.perf_counter()
    fn(X)
    return (time.perf_counter() - t0) / max(len(X), 1) * 1e6


def main(argv=None) -> int:
    from ddgc_baselines.graspit import kernel_chain as KC
    from ddgc_baselines.graspit import kernel_eval as KE
    from ddgc_baselines.graspit.energy import Evaluator, SceneGeometry, hand_collider
    from ddgc_baselines.graspit.method import scene_fields, upright_reference
    from ddgc_baselines.graspit.planner import PlannerConfig, plan
    from ddgc_baselines.graspit.schedule import neighbours
    from ddgc_baselines.graspit.state import AXIS_ANGLE
    from ddgc_bench.hand.virtual_contacts import MU
    from ddgc_bench.objects import get_object_set
    from ddgc_bench.scenes import generate_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--states", type=int, default=20000)
    ap.add_argument("--temperatures", default="1e-3,1e-2")
    a = ap.parse_args(argv)
    objs = get_object_set("egad-val")
    scene = generate_scene(objs, 4, a.seed)
    W = scene.world_T_object
    target, obstacle, radius = scene_fields([objs.get(i) for i in scene.object_ids], W, 0, 0.0, 64)
    ref = upright_reference(W[0])
    res = plan(target, obstacle, W[0], config=PlannerConfig(steps=75000, chains=2, threads=1),
               max_radius=radius, world_T_reference=ref, rng=np.random.default_rng(a.seed))
    print(f"plan (2 chains, 75,000 steps): {res.stats['tries']} tries, {res.stats['illegal']} illegal "
          f"({res.stats['illegal'] / res.stats['tries']:.0%}), {res.stats['seconds']:.2f} s")
    geo = SceneGeometry(target, obstacle, W[0], ref)
    ev = Evaluator(geo, "guided_potential_quality", hand_collider())
    packed = KE.pack(geo, ev.collider, ev.vc_link, ev.vc_loc, ev.vc_normal, MU)
    rng = np.random.default_rng(a.seed)
    base = res.states[rng.integers(0, len(res.states), a.states)]
    codes = {name: KE.ENERGY_CODES[name] for name in ("contact", "guided_potential_quality")}
    for Ty in (float(t) for t in a.temperatures.split(",")):
        X = np.ascontiguousarray(neighbours(base[:, None, :], np.full((len(base), 1), Ty), rng, AXIS_ANGLE)[:, 0])
        legal = KC.evaluate_batch(X, 0, *packed, KE.workspace())[0]
        row = {name: _per_state(lambda Y, c=code: KC.evaluate_batch(Y, c, *packed, KE.workspace()), X)
               for name, code in codes.items()}
        for name, sel in (("legal", legal), ("illegal", ~legal)):
            Y = np.ascontiguousarray(X[sel])
            row[f"contact, {name} only"] = _per_state(lambda Z: KC.evaluate_batch(Z, 0, *packed, KE.workspace()), Y)
        print(f"T_y = {Ty:g}: {len(X)} states, {legal.mean():.0%} legal; µs per state: "
              + ", ".join(f"{k} {v:.1f}" for k, v in row.items()))
    for sd in (0.001, 0.01):
        pts = np.random.default_rng(a.seed).normal(0.0, sd, (200000, 3))
        _grid_lookups(packed[2], pts[:10])
        t0 = time.perf_counter()
        total = _grid_lookups(packed[2], pts)
        dt = time.perf_counter() - t0
        print(f"grid lookup, points within {sd * 1e3:g} mm (sd): {dt / len(pts) * 1e9:.0f} ns per point "
              f"({len(pts)} points, checksum {total:.4f})")
    return 0


def _grid_lookups(geo, pts) -> float:
    from ddgc_baselines.graspit import kernel_eval as KE
    from ddgc_bench.jit import jit

    global _LOOKUPS
    if _LOOKUPS is None:
        grid_value = KE.grid_value

        @jit
        def lookups(values, rows, pts):
            s = 0.0
            for i in range(len(pts)):
                s += grid_value(values, rows, 0, pts[i, 0], pts[i, 1], pts[i, 2])
            return s

        _LOOKUPS = lookups
    return _LOOKUPS(geo[0], geo[1], pts)


_LOOKUPS = None


if __name__ == "__main__":
    sys.exit(main())
