"""``write_report``: run and clear folders → ``report.md``, ``report.json``, the Fig. 4 PNGs,
the simulated Table II with its plot, and renders."""

from __future__ import annotations

import json
import logging
import shlex
from pathlib import Path
from typing import Callable

from ddgc_bench.version import __version__
from ddgc_bench.errors import InputError
from ddgc_bench.io import atomic_write_text, check_writable
from ddgc_bench.report import paper
from ddgc_bench.report.clearance import (STRIP_PREFIX, SUCCESS_VS_EPSILON_FILE, clear_provenance, load_clearances,
                                         plot_success_vs_epsilon, render_strips, split_folders,
                                         success_by_epsilon, table2)
from ddgc_bench.report.markdown import relative_prefix, render_markdown, update_benchmark_md
from ddgc_bench.report.plots import FIG4A_FILE, FIG4B_FILE, plot_epsilon_vs_objects, plot_spread_histograms
from ddgc_bench.report.provenance import run_provenance
from ddgc_bench.report.renders import RENDER_DIR, render_examples
from ddgc_bench.report.tables import by_level, cell_table, columns, load_results, spread_histograms

log = logging.getLogger(__name__)

REPORT_SCHEMA = "ddgc-bench-report"
REPORT_SCHEMA_VERSION = 1
REPORT_JSON = "report.json"
REPORT_MD = "report.md"
CONFIDENCE = 0.95


def report_command(results, out, seed: int, n_boot: int, renders: int, benchmark_md,
                   quality: str | None = None) -> str:
    """The ``ddgc-bench report`` command that regenerates this report."""
    argv = ["ddgc-bench", "report", *map(str, results), "--out", str(out), "--seed", str(seed),
            "--bootstrap", str(n_boot), "--renders", str(renders)]
    if quality is not None:
        argv += ["--quality", quality]
    if benchmark_md is not None:
        argv += ["--benchmark-md", str(benchmark_md)]
    return " ".join(shlex.quote(a) for a in argv)


def _clear_stale_renders(out: Path, keep: set[str], pattern: str = "*-s[0-9][0-9][0-9][0-9]-t*.png") -> None:
    for p in (out / RENDER_DIR).glob(pattern):
        if f"{RENDER_DIR}/{p.name}" not in keep:
            p.unlink()


def write_report(results: list, out, *, seed: int = 0, n_boot: int = 2000, renders: int = 3,
                 render_size: int = 320, benchmark_md=None, quality: str | None = None,
                 on_step: Callable[[str], None] | None = None) -> dict:
    """Build the report of run folders and clear folders ``results`` into folder ``out``.

    Writes ``report.md``, ``report.json``, ``fig4a_epsilon_vs_objects.png``,
    ``fig4b_spread_histogram.png`` and ``renders/*.png`` (``renders`` targets per method; 0: none),
    all atomically. Clear folders (``ddgc-bench clear``; a folder holding ``clear.json``) add the
    simulated Table II, ``clear_success_vs_epsilon.png`` and one episode's render strip per
    method (``renders/clear-*.png``; ``renders`` 0: none) (:mod:`ddgc_bench.report.clearance`). ``seed`` and ``n_boot`` fix the bootstrap intervals. With ``benchmark_md``,
    that file's report section (between the markers) is regenerated too, links relative to it.
    ``quality``: every run must have been made with this ``--quality`` (else a one-line error);
    without it runs of different qualities are reported side by side, each labelled.
    Returns the report dict (what ``report.json`` holds).
    """
    from ddgc_bench.data.manifest import git_commit, now_iso

    step = on_step or (lambda what: log.info("%s", what))
    if n_boot < 1:
        raise InputError(f"--bootstrap {n_boot}: must be at least 1")
    out = Path(out)
    check_writable(out)
    commit = git_commit()  # before the figures below overwrite tracked files (+dirty)
    step("reading results")
    run_folders, clear_folders = split_folders(results)
    runs = load_results(run_folders, quality) if run_folders or not clear_folders else []
    clears = load_clearances(clear_folders, quality)
    methods, sets = columns(runs)
    step("tables and bootstrap intervals")
    cells = cell_table(runs, seed, n_boot)
    series = by_level(runs, seed, n_boot)
    hist = spread_histograms(runs)
    step("plots")
    why_a = plot_epsilon_vs_objects(series, out / FIG4A_FILE)
    why_b = plot_spread_histograms(hist, out / FIG4B_FILE)
    step("grasp renders")
    rend = render_examples(runs, out, renders, render_size) if renders > 0 else {"items": [], "skipped": []}
    if renders > 0:
        _clear_stale_renders(out, {it["file"] for it in rend["items"]})
    step("clearance")
    t2 = table2(clears, seed, n_boot)
    eps_series = success_by_epsilon(clears, seed, n_boot)
    why_eps = plot_success_vs_epsilon(eps_series, out / SUCCESS_VS_EPSILON_FILE) if clears else "no clearances"
    strips = render_strips(clears, out) if clears and renders > 0 else {"items": [], "skipped": []}
    if renders > 0:
        _clear_stale_renders(out, {it["file"] for it in strips["items"]}, f"{STRIP_PREFIX}*.png")
    report = {
        "schema": REPORT_SCHEMA, "schema_version": REPORT_SCHEMA_VERSION, "created": now_iso(),
        "package_version": __version__, "git_commit": commit,
        "command": report_command(results, out, seed, n_boot, renders, benchmark_md, quality),
        "qualities": sorted({r.quality for r in [*runs, *clears]}),
        "seed": seed, "bootstrap": n_boot, "confidence": CONFIDENCE,
        "methods": methods, "object_sets": sets,
        "table1": {"rows": list(paper.TABLE1_ROWS), "compat_rows": list(paper.COMPAT_ROWS), "cells": cells},
        "fig4a": {"file": None if why_a else FIG4A_FILE, "skipped": why_a, "series": series},
        "fig4b": {"file": None if why_b else FIG4B_FILE, "skipped": why_b, "series": hist},
        "renders": rend,
        "table2": {"rows": list(paper.TABLE2_ROWS), "cells": t2},
        "success_vs_epsilon": {"file": None if why_eps else SUCCESS_VS_EPSILON_FILE, "skipped": why_eps,
                               "series": eps_series},
        "clear_strips": strips,
        "runs": [run_provenance(r) for r in runs],
        "clearances": [clear_provenance(r) for r in clears],
        "paper": paper.as_dict(),
    }
    step("writing")
    atomic_write_text(out / REPORT_JSON, json.dumps(report, indent=1, sort_keys=False))
    atomic_write_text(out / REPORT_MD, render_markdown(report))
    if benchmark_md is not None:
        md = render_markdown(report, relative_prefix(out, Path(benchmark_md)), level=2)
        update_benchmark_md(benchmark_md, md)
    return report
