"""The paper-size Table I from nothing, each step a resumable ddgc-bench command, timed.

The datasets, every configuration's run on every set, and the report, as the ``ddgc-bench``
commands a user would type:

    python benchmarks/paper_table1.py [--root .] [--sets egad-val,kit,egad-val+kit]
        [--configs graspit,graspit-strong,ddgc,multifingan,ddgc-untrained,multifingan-untrained]
        [--scenes-per-level 100] [--grasps 100] [--workers 1 | --scheduler ADDRESS]
        [--report docs/report-paper-size] [--benchmark-md FILE] [--dry-run | --status]

The paper's size is the default: 400 scenes per set (100 per level of 1–4 objects, 1000
targets), 100 grasps per target, the six configurations of Table I (GraspIt!-SA at its 75,000
steps). Datasets go to ``ROOT/datasets/<set>-<scenes>``, runs to
``ROOT/results/<config>-<set>-<scenes>``, the report to ``--report``.

Every step is a command that resumes (``gen`` and ``run`` keep what they finished), so an
interrupted table (Ctrl-C, a closed session) is finished by giving the same command again; a
finished step costs a few seconds of checking. Each invocation of each step is appended to
``ROOT/results/paper-table1-log.jsonl`` (the command, its wall seconds, its exit status, the
time); the summary at the end adds them up per step, which is the table's cost on this machine
however many sittings it took. ``--status`` runs nothing: it reads each step's folder and prints
what is done of it, the compute a finished target took (mean), what is left in core-hours at
that mean (low while a run is in its first scenes: they come in order of clutter, one object
first), and the wall time its folder records (the sittings of ``gen`` and ``run``; "(k/n)" where
only k of its n finished units were made since they are recorded) beside the time this driver
logged.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

# name -> (method, options): Table I's rows; "random" is the cheap smoke-test configuration
CONFIGS = {
    "graspit": ("graspit", ()),
    "graspit-strong": ("graspit", ("strong=true",)),
    "ddgc": ("ddgc", ()),
    "multifingan": ("multifingan", ()),
    "ddgc-untrained": ("ddgc", ("untrained=true",)),
    "multifingan-untrained": ("multifingan", ("untrained=true",)),
    "random": ("random", ()),
}
TABLE_I = ("graspit", "graspit-strong", "ddgc", "multifingan", "ddgc-untrained", "multifingan-untrained")
SETS = ("egad-val", "kit", "egad-val+kit")
LOG_NAME = "paper-table1-log.jsonl"


def steps(a: argparse.Namespace) -> list[tuple[str, list[str]]]:
    """The table's ``(step name, ddgc-bench arguments)`` in order: gen per set, run per set and
    configuration, then the report of every run."""
    root = Path(a.root)
    levels = [int(v) for v in a.levels.split(",")]
    n_scenes = len(levels) * a.scenes_per_level
    scale = (["--scheduler", a.scheduler] if a.scheduler else ["--workers", str(a.workers)])
    out: list[tuple[str, list[str]]] = []
    runs = []
    for s in a.sets:
        data = root / "datasets" / f"{s}-{n_scenes}"
        out.append((f"gen {s}", ["gen", "--set", s, "--levels", a.levels, "--scenes-per-level",
                                 str(a.scenes_per_level), "--seed", str(a.seed), "--image-size", "256",
                                 "--scenes-per-shard", "10", "--no-grasps", "--renderer", "tiny",
                                 "--out", str(data), *scale]))
        for c in a.configs:
            method, options = CONFIGS[c]
            res = root / "results" / f"{c}-{s}-{n_scenes}"
            runs.append(str(res))
            out.append((f"run {c} {s}", ["run", "--method", method,
                                         *[v for o in options for v in ("--option", o)],
                                         "--data", str(data), "--grasps", str(a.grasps), "--seed", str(a.seed),
                                         "--top-k", "10", "--targets-per-shard", "4", "--out", str(res), *scale]))
    report = ["report", *runs, "--out", a.report, "--seed", str(a.seed), "--bootstrap", str(a.bootstrap),
              "--renders", str(a.renders)]
    if a.benchmark_md:
        report += ["--benchmark-md", a.benchmark_md]
    out.append(("report", report))
    return out


def command_line(args: list[str]) -> str:
    """The step as the user would type it (and as the log keys it)."""
    return shlex.join(["ddgc-bench", *args])


def _log(path: Path, entry: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8") as f:  # one short line per append: whole or absent
        f.write(json.dumps(entry, sort_keys=True) + "\n")


def read_log(path: Path) -> list[dict]:
    """The log's entries (a torn last line, from a kill mid-write, is skipped)."""
    if not path.exists():
        return []
    entries = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            entries.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return entries


def summary(entries: list[dict]) -> dict[str, dict]:
    """Per command: invocations, their wall seconds added up, whether the last one succeeded."""
    out: dict[str, dict] = {}
    for e in entries:
        s = out.setdefault(e["command"], {"invocations": 0, "seconds": 0.0, "ok": False})
        s["invocations"] += 1
        s["seconds"] += float(e["seconds"])
        s["ok"] = e["rc"] == 0
    return out


def _option(args: list[str], name: str) -> str:
    return args[args.index(name) + 1]


def progress(plan: list[tuple[str, list[str]]], planned_targets: int) -> list[dict]:
    """What is done of each step, read from its folder (nothing is run): ``done`` and ``total``
    (scenes for gen, targets for run, 1 for the report), ``failed`` (a run's failed targets among
    the done ones), and for a run with finished targets the
    mean compute per target (``s_per_target``) and what the rest would take at it (``left_s``);
    ``wall``: what the folder records of its sittings (:func:`ddgc_bench.report.provenance.wall_time`)."""
    from ddgc_bench.report.provenance import compute_time, wall_time

    rows = []
    for name, args in plan:
        row: dict = {"step": name, "command": command_line(args), "done": 0, "total": 1, "failed": 0,
                     "s_per_target": None, "left_s": None, "wall": wall_time(None)}
        if args[0] == "gen":
            manifest = Path(_option(args, "--out")) / "manifest.json"
            levels = _option(args, "--levels").split(",")
            row["total"] = len(levels) * int(_option(args, "--scenes-per-level"))
            if manifest.is_file():
                doc = json.loads(manifest.read_text(encoding="utf-8"))
                row["done"] = sum(b - a for a, b in (s["scenes"] for s in doc["shards"] if s.get("sha256")))
                row["wall"] = wall_time(doc.get("sittings"), sum(1 for s in doc["shards"] if s.get("sha256")))
        elif args[0] == "run":
            folder = Path(_option(args, "--out"))
            row["total"] = planned_targets
            if (folder / "run.json").is_file():
                doc = json.loads((folder / "run.json").read_text(encoding="utf-8"))
                shards = doc["shards"]
                row["wall"] = wall_time(doc.get("sittings"), sum(1 for s in shards if s.get("sha256")))
                row["total"] = sum(len(s["targets"]) for s in shards)
                row["done"] = sum(len(s["targets"]) for s in shards if s.get("sha256"))
                records = [r for sh in shards if sh.get("sha256")
                           for r in json.loads((folder / sh["file"]).read_text(encoding="utf-8"))["records"]]
                row["failed"] = sum(1 for r in records if not r["ok"])
                c = compute_time(records)
                if c["targets"]:
                    row["s_per_target"] = (c["method"] + c["scoring"]) / c["targets"]
                    row["left_s"] = row["s_per_target"] * (row["total"] - row["done"])
        else:
            row["done"] = int((Path(_option(args, "--out")) / "report.md").is_file())
        rows.append(row)
    return rows


def print_status(rows: list[dict], log: dict[str, dict]) -> None:
    print("| step | done | failed | compute per target, mean s | left, core-h | wall s recorded | wall s logged |\n"
          "|---|---|---|---|---|---|---|")
    left = 0.0
    unknown = 0
    for r in rows:
        per = "—" if r["s_per_target"] is None else f"{r['s_per_target']:.2f}"
        if r["done"] >= r["total"]:
            rest = "0"
        elif r["step"] == "report":
            rest = "—"
        elif r["left_s"] is None:
            rest, unknown = "?", unknown + 1
        else:
            rest, left = f"{r['left_s'] / 3600:.2f}", left + r["left_s"]
        logged = log.get(r["command"], {}).get("seconds", 0.0)
        w = r["wall"]
        recorded = "—" if w["seconds"] is None else f"{w['seconds']:.0f}"
        if w["seconds"] is not None and w["finished"] is not None and w["units"] < w["finished"]:
            recorded += f" ({w['units']}/{w['finished']})"
        n_failed = r["failed"] if r["step"].startswith("run ") else "—"
        print(f"| {r['step']} | {r['done']}/{r['total']} | {n_failed} | {per} | {rest} | {recorded} | {logged:.0f} |")
    tail = f", and {unknown} unfinished step(s) not begun" if unknown else ""
    print(f"\nleft: {left / 3600:.2f} core-hours in the steps begun{tail}")
    failed = [r["step"] for r in rows if r["failed"]]
    if failed:
        print(f"failed targets in {', '.join(failed)}: where the cause has passed, that step's command "
              "with --retry-failed runs them again")


def _call(cmd: list[str]) -> int:
    """Run one step; its exit status, 130 after Ctrl-C. The step gets the same Ctrl-C and is
    given a minute to finish writing what it had (subprocess.run would kill it at once)."""
    proc = subprocess.Popen(cmd, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        return proc.wait()
    except KeyboardInterrupt:
        try:
            proc.wait(timeout=60)
        except (subprocess.TimeoutExpired, KeyboardInterrupt):
            proc.kill()
            proc.wait()
        return 130


def parse_args(argv=None) -> argparse.Namespace:
    """The driver's options (``sets`` and ``configs`` as lists); exit status 2 on a bad one."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--root", default=".", help="folder that gets datasets/ and results/")
    ap.add_argument("--sets", default=",".join(SETS), help="object sets, comma-separated")
    ap.add_argument("--configs", default=",".join(TABLE_I), help=f"of {', '.join(CONFIGS)}")
    ap.add_argument("--levels", default="1,2,3,4", help="objects per scene, one level each")
    ap.add_argument("--scenes-per-level", type=int, default=100)
    ap.add_argument("--grasps", type=int, default=100, help="grasps per target")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1, help="local worker processes of gen and run")
    ap.add_argument("--scheduler", default=None, help="a Dask scheduler's address, in place of --workers")
    ap.add_argument("--report", default="docs/report-paper-size", help="the report's folder")
    ap.add_argument("--benchmark-md", default=None, help="also regenerate this file's report section")
    ap.add_argument("--bootstrap", type=int, default=2000)
    ap.add_argument("--renders", type=int, default=3)
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    mode.add_argument("--status", action="store_true", help="print what is done of each step, run nothing")
    a = ap.parse_args(argv)
    a.sets = [s for s in a.sets.split(",") if s]
    a.configs = [c for c in a.configs.split(",") if c]
    unknown = [c for c in a.configs if c not in CONFIGS]
    if unknown:
        ap.error(f"--configs: unknown {', '.join(unknown)}; known: {', '.join(CONFIGS)}")
    return a


def main(argv=None) -> int:
    a = parse_args(argv)
    plan = steps(a)
    if a.dry_run:
        for _, args in plan:
            print(command_line(args))
        return 0
    log_path = Path(a.root) / "results" / LOG_NAME
    if a.status:
        targets = a.scenes_per_level * sum(int(v) for v in a.levels.split(","))
        print_status(progress(plan, targets), summary(read_log(log_path)))
        return 0
    for i, (name, args) in enumerate(plan, 1):
        shown = command_line(args)
        print(f"== step {i}/{len(plan)}, {name}: {shown}", flush=True)
        t0 = time.perf_counter()
        rc = _call([sys.executable, "-m", "ddgc_bench", *args])
        entry = {"step": name, "command": shown, "rc": rc,
                 "seconds": round(time.perf_counter() - t0, 3),
                 "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        _log(log_path, entry)
        if rc != 0:
            interrupted = rc in (130, -2)  # -2: the step died of the SIGINT itself
            what = "interrupted" if interrupted else f"failed (exit status {rc})"
            print(f"paper_table1: step '{name}' {what}; what finished is kept, and the same command "
                  f"resumes from there (log: {log_path})", file=sys.stderr)
            return 130 if interrupted else 1
    rows = summary(read_log(log_path))
    total = 0.0
    print("\n| step | invocations | wall s, all invocations |\n|---|---|---|")
    for name, args in plan:
        r = rows[command_line(args)]
        total += r["seconds"]
        print(f"| {name} | {r['invocations']} | {r['seconds']:.0f} |")
    print(f"| **all** | | **{total:.0f}** ({total / 3600:.2f} h) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
