"""Start-up time of the ``ddgc-bench`` command line: every ``--help`` and typical input errors.

    python benchmarks/bench_startup.py [--repeats 5] [--root PATH] [--case TEXT]

Each case runs ``ddgc-bench ARGS`` in a fresh Python process (the console script's own entry,
``ddgc_bench.cli.main:main``, with the checkout at ``--root`` first on ``sys.path``; default:
this checkout) from an empty temporary folder, ``--repeats`` times. Prints per case the median
and the maximum wall time, the exit code and whether the median meets its goal: 0.5 s for a
``--help``, 1 s for an input error (which must also exit non-zero). ``--case`` keeps only the
cases whose arguments contain TEXT.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HELP_GOAL_S = 0.5
ERROR_GOAL_S = 1.0

HELP_CASES = [
    [], ["gen"], ["info"], ["verify"], ["show"], ["run"], ["train"], ["report"],
    ["objects"], ["objects", "list"], ["objects", "show"], ["objects", "import"], ["objects", "sets"],
    ["score"], ["export"], ["check-method"],
]
ERROR_CASES = [
    ["run", "--method", "nosuch"],
    ["run", "--method", "ddgc", "--data", "/nonexistent"],
    ["run", "--method", "random", "--friction", "nan"],
    ["gen", "--set", "nosuch"],
    ["info", "/nonexistent"],
    ["show", "/nonexistent"],
    ["train", "--data", "/nonexistent"],
    ["report", "/nonexistent"],
    ["score", "--data", "/nonexistent", "--grasps", "/nonexistent.csv"],
    ["export", "--format", "acronym", "--out", "/tmp/x"],
    ["check-method", "nosuch"],
]

_ENTRY = "import sys; from ddgc_bench.cli.main import main; sys.argv[0] = 'ddgc-bench'; main()"


def time_case(args: list[str], root: Path, cwd: str, repeats: int) -> tuple[list[float], int]:
    """Wall times of ``repeats`` fresh runs of ``ddgc-bench args`` and the last exit code."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]))
    times, rc = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", _ENTRY, *args], cwd=cwd, env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        times.append(time.perf_counter() - t0)
        rc = r.returncode
    return times, rc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh processes per case")
    ap.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1],
                    help="checkout to time (default: this one)")
    ap.add_argument("--case", default=None, help="only cases whose arguments contain this text")
    a = ap.parse_args()

    cases = [(c + ["--help"], HELP_GOAL_S, True) for c in HELP_CASES]
    cases += [(c, ERROR_GOAL_S, False) for c in ERROR_CASES]
    if a.case:
        cases = [c for c in cases if a.case in " ".join(c[0])]
    print(f"ddgc-bench start-up, {a.root}, median / max of {a.repeats} fresh processes")
    print(f"{'command':<50} {'median s':>9} {'max s':>7} {'exit':>5}  goal")
    met = 0
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as cwd:
        for args, goal, is_help in cases:
            times, rc = time_case(args, a.root, cwd, a.repeats)
            med = statistics.median(times)
            ok = med < goal and ((rc == 0) if is_help else (rc != 0))
            met += ok
            verdict = f"{'yes' if ok else 'NO'} (< {goal:g} s, exit {'0' if is_help else '!= 0'})"
            print(f"{'ddgc-bench ' + ' '.join(args):<50} {med:9.3f} {max(times):7.3f} {rc:5d}  {verdict}")
    print(f"{met} of {len(cases)} cases meet their goal")


if __name__ == "__main__":
    main()
