"""Cold canonical grasps per object on one core, with a phase breakdown (issue #19).

    python benchmarks/bench_canonical.py [--egad 3] [--kit 3] [--objects ID,ID,...]
                                         [--save labels.npz] [--compare labels.npz] [--profile]

For each object, :func:`ddgc_bench.grasps.canonical.load_or_generate` with the default
:class:`~ddgc_bench.grasps.canonical.CanonicalParams` (64 directions × 8 rolls × 2 standoffs ×
3 spreads = 3072 grasps) from an empty cache (``DDGC_BENCH_CACHE`` is a fresh temporary folder,
and the in-process field cache is cleared before each object), so every per-object structure
is built inside the timing: the SDF grid, the refined field's BVH, the approach rays, then the
evaluation (autograsp, contacts, ε and the GWS volume). The object's mesh is built (from its
source, in the same cold cache) before the timing and reported apart: it is the object itself,
which ``gen`` makes for the scenes anyway. The per-process hand point lattice and numba's
compiled kernels (cached on disk, in ``NUMBA_CACHE_DIR``, across processes) are made once
before timing, on a warm-up object, and are not counted.

Runs single-threaded (BLAS threads pinned to 1 before numpy is imported). Times are CPU time of
the process (``time.process_time``: on a busy shared machine wall time also counts whatever else
runs on the core; ``--wall`` for wall time), the wall time of each object beside them. Prints one
line per object (total and phases) and the median per phase over the objects.

``--save`` writes every object's labels (ε, volume, start collision, force closure, DOFs) to an
npz; ``--compare`` checks them against such a file (max |Δε|, max relative |Δvolume|, changed
flags), so a change to the code can be shown not to change the labels.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import functools  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402

import numpy as np  # noqa: E402

# time this checkout, not whichever ddgc_bench an editable install points at
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

#: default objects: the first egad-val stand-ins and kit stand-ins spread over the set
DEFAULT_EGAD = ["egad-gen:val:A0", "egad-gen:val:C3", "egad-gen:val:G6"]
DEFAULT_KIT = ["pyb-random:100", "pyb-random:101", "pyb-random:104"]

_TIMES: dict[str, float] = defaultdict(float)
#: the clock of the phases: CPU time of this process (a busy shared machine stretches wall time
#: by whatever else runs on the core; ``--wall`` for wall time)
_CLOCK = [time.process_time]


def _timed(phase: str, fn):
    """``fn`` adding its time to ``_TIMES[phase]`` (outer calls only, no double count)."""
    depth = [0]

    @functools.wraps(fn)
    def wrapper(*a, **kw):
        if depth[0]:
            return fn(*a, **kw)
        depth[0] += 1
        t0 = _CLOCK[0]()
        try:
            return fn(*a, **kw)
        finally:
            _TIMES[phase] += _CLOCK[0]() - t0
            depth[0] -= 1
    return wrapper


def _instrument() -> None:
    """Wrap the phases' entry points with timers (the code path itself is unchanged)."""
    import ddgc_bench.geometry.fields as fields
    import ddgc_bench.grasps.canonical as canonical
    import ddgc_bench.metrics.evaluator as evaluator
    import ddgc_bench.metrics.quality as quality
    import ddgc_bench.objects.cache as obj_cache
    import ddgc_bench.sim.autograsp as ag
    from ddgc_bench.metrics import wrench_hull

    obj_cache.sdf_grid = _timed("sdf grid", obj_cache.sdf_grid)
    fields.RefinedGridField.__init__ = _timed("field (bvh)", fields.RefinedGridField.__init__)
    canonical._surface_hits = _timed("approach rays", canonical._surface_hits)
    evaluator.autograsp = _timed("autograsp", evaluator.autograsp)
    ag.hand_contacts = _timed("contacts", ag.hand_contacts)
    evaluator.contact_quality = _timed("quality", evaluator.contact_quality)
    wrench_hull.hull_epsilon = _timed("epsilon", wrench_hull.hull_epsilon)
    if hasattr(wrench_hull, "hull_volume"):  # the compiled GWS volume (before it, qhull did it)
        wrench_hull.hull_volume = _timed("volume", wrench_hull.hull_volume)
    quality.ConvexHull = _timed("qhull", quality.ConvexHull)


def _records(ids):
    from ddgc_bench.objects.sources import record_for_id

    return [record_for_id(i) for i in ids]


def _labels(gs) -> dict[str, np.ndarray]:
    return {"epsilon": gs.epsilon, "volume": gs.volume, "start": gs.extra["start_collision"],
            "free": gs.collision_free, "dofs": gs.dofs, "joints": gs.joints,
            "n_contacts": gs.extra["n_contacts"], "poses": gs.poses}


def _compare(ref: dict, labels: dict[str, dict]) -> None:
    worst_eps, worst_vol, worst_dof, flags, fc, n = 0.0, 0.0, 0.0, 0, 0, 0
    for oid, lab in labels.items():
        k = oid + "/"
        if k + "epsilon" not in ref:
            print(f"compare: {oid} not in the reference file")
            continue
        e0, e1 = ref[k + "epsilon"], lab["epsilon"]
        v0, v1 = ref[k + "volume"], lab["volume"]
        de = float(np.abs(e1 - e0).max())
        dv = float((np.abs(v1 - v0) / np.maximum(np.abs(v0), 1e-300)).max(initial=0.0))
        dd = float(np.abs(lab["joints"] - ref[k + "joints"]).max())
        nf = int((ref[k + "start"] != lab["start"]).sum() + (ref[k + "free"] != lab["free"]).sum())
        nfc = int(((e0 > 0) != (e1 > 0)).sum())
        nc = int((ref[k + "n_contacts"] != lab["n_contacts"]).sum())
        print(f"compare {oid}: max |Δε| {de:.3g}, max rel |Δvolume| {dv:.3g}, max |Δjoint| "
              f"{dd:.3g} rad, changed collision flags {nf}, changed force-closure flags {nfc}, "
              f"changed contact counts {nc} of {len(e0)}")
        worst_eps, worst_vol, worst_dof = max(worst_eps, de), max(worst_vol, dv), max(worst_dof, dd)
        flags, fc, n = flags + nf, fc + nfc, n + len(e0)
    print(f"compare, all: max |Δε| {worst_eps:.3g}, max rel |Δvolume| {worst_vol:.3g}, max "
          f"|Δjoint| {worst_dof:.3g}, changed collision flags {flags}, changed force-closure "
          f"flags {fc}, of {n} grasps")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--egad", type=int, default=3, help="how many of the default egad-val objects")
    ap.add_argument("--kit", type=int, default=3, help="how many of the default kit objects")
    ap.add_argument("--objects", default="", help="comma-separated object ids instead")
    ap.add_argument("--save", default="", help="write the labels to this npz")
    ap.add_argument("--compare", default="", help="compare the labels with this npz")
    ap.add_argument("--profile", default="", help="write a cProfile of the timed part here")
    ap.add_argument("--wall", action="store_true", help="phases and totals in wall time, not CPU time")
    args = ap.parse_args(argv)
    if args.wall:
        _CLOCK[0] = time.perf_counter
    cache = tempfile.mkdtemp(prefix="ddgc-bench-cold-")
    os.environ["DDGC_BENCH_CACHE"] = cache  # numba's kernels stay where NUMBA_CACHE_DIR says
    os.environ.setdefault("NUMBA_CACHE_DIR", os.path.expanduser("~/.cache/ddgc-bench/numba"))

    import trimesh

    from ddgc_bench.grasps.canonical import CanonicalParams, load_or_generate
    from ddgc_bench.metrics import scene
    from ddgc_bench.sim.hand_points import hand_points

    print("command:", " ".join([os.path.basename(sys.executable), *sys.argv]))
    ids = [s for s in args.objects.split(",") if s] or DEFAULT_EGAD[:args.egad] + DEFAULT_KIT[:args.kit]
    params = CanonicalParams()
    t0 = time.perf_counter()
    hand_points()
    warm = trimesh.creation.box((0.05, 0.07, 0.09))  # compiles / loads the numba kernels
    load_or_generate(warm, CanonicalParams(n_directions=4, n_rolls=2), use_cache=False)
    print(f"warm-up (hand lattice, numba kernels from their disk cache, a small box): "
          f"{time.perf_counter() - t0:.1f} s, not counted")
    _instrument()
    prof = cProfile.Profile() if args.profile else None
    rows, labels = [], {}
    for rec in _records(ids):
        t0 = _CLOCK[0]()
        rec.mesh()
        t_mesh = _CLOCK[0]() - t0
        scene._FIELDS.clear()
        _TIMES.clear()
        if prof:
            prof.enable()
        t0, w0 = _CLOCK[0](), time.perf_counter()
        gs, hit = load_or_generate(rec, params)
        total, wall = _CLOCK[0]() - t0, time.perf_counter() - w0
        if prof:
            prof.disable()
        assert not hit and len(gs) == params.n_candidates
        phases = dict(_TIMES)
        phases["other"] = total - sum(phases[k] for k in ("sdf grid", "field (bvh)", "approach rays",
                                                          "autograsp", "quality") if k in phases)
        rows.append((rec.id, total, t_mesh, phases, wall))
        labels[rec.id] = _labels(gs)
        s = gs.summary()
        print(f"{rec.id:>18}: {total:6.2f} s {'wall' if args.wall else f'CPU ({wall:.2f} s wall)'}  "
              f"(mesh {t_mesh:.2f} s apart)  "
              + "  ".join(f"{k} {v:.2f}" for k, v in phases.items())
              + f"  | force closure {s['force_closure']}, collision-free {s['collision_free']}",
              flush=True)
    keys = list(dict.fromkeys(k for r in rows for k in r[3]))
    print(f"median over {len(rows)} objects: {statistics.median(r[1] for r in rows):.2f} s "
          f"{'wall' if args.wall else 'CPU'} per object cold (wall {statistics.median(r[4] for r in rows):.2f} s; "
          f"{params.n_candidates} grasps; mesh {statistics.median(r[2] for r in rows):.2f} s apart); "
          + ", ".join(f"{k} {statistics.median(r[3].get(k, 0.0) for r in rows):.2f}" for k in keys))
    if prof:
        prof.dump_stats(args.profile)
        pstats.Stats(prof).sort_stats("cumulative").print_stats(30)
    if args.save:
        np.savez(args.save, **{f"{oid}/{k}": v for oid, lab in labels.items() for k, v in lab.items()})
    if args.compare:
        with np.load(args.compare) as z:
            _compare({k: z[k] for k in z.files}, labels)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
