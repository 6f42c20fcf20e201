"""The report as markdown (from the report dict ``write_report`` returns), and the BENCHMARK.md
section it regenerates between ``<!-- report:begin -->`` and ``<!-- report:end -->``."""

from __future__ import annotations

import math
import os
from pathlib import Path

from ddgc_bench.errors import InputError
from ddgc_bench.io import atomic_write_text
from ddgc_bench.report import paper
from ddgc_bench.report.tables import NOT_RUN

BEGIN = "<!-- report:begin -->"
END = "<!-- report:end -->"


def fmt(v, digits: int = 3) -> str:
    """A figure for a table: 3 significant digits, exact 0 as ``0``, None as ``—``."""
    if v is None:
        return "—"
    v = float(v)
    if v == 0 or not math.isfinite(v):
        return "0" if v == 0 else str(v)
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    return f"{v:.{digits}g}"


def pfmt(v) -> str:
    """A paper figure as printed there (two decimals)."""
    return f"{float(v):.2f}"


def _stat(st: dict | None) -> str:
    if not st or st.get("mean") is None:
        return "—"
    lo, hi = st["ci"]
    return f"{fmt(st['mean'])} [{fmt(lo)}, {fmt(hi)}]"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _cell_size(c: dict) -> str:
    if c["status"] == NOT_RUN:
        return NOT_RUN
    failed = f" (+{c['failures']} failed)" if c["failures"] else ""
    timed = "" if c["n_timing"] == [10] else f", timed on {'/'.join(map(str, c['n_timing']))} grasps"
    return (f"{c['targets']} targets{failed}, {c['scenes']} scenes, {'/'.join(map(str, c['n_grasps']))} "
            f"grasps each{timed}")


def _set_label(s: str) -> str:
    return paper.PAPER_SET_LABELS.get(s, s)


def shown_cells(cells: list[dict]) -> list[dict]:
    """The Table I columns: the paper's methods × the paper's sets (run or not), and every other
    cell that has results."""
    return [c for c in cells if c["status"] != NOT_RUN
            or (c["method"].split(" (")[0] in paper.PAPER_METHODS and c["object_set"] in paper.PAPER_SETS)]


def _table1(cells: list[dict]) -> list[str]:
    cells = shown_cells(cells)
    header = ["figure"] + [f"{c['method']} · {_set_label(c['object_set'])}" for c in cells]
    rows = []
    for key, title in {**paper.TABLE1_ROWS, **paper.COMPAT_ROWS}.items():
        row = [title]
        for c in cells:
            if c["status"] == NOT_RUN:
                row.append(NOT_RUN)
            elif c["status"] == "failed":
                row.append(f"all {c['failures']} failed")
            elif c.get(key) is None or c[key]["mean"] is None:
                row.append("—")
            else:
                row.append(_stat(c[key]))
        rows.append(row)
    rows.append(["quality (ε, ranking)"] + [", ".join(c.get("quality") or []) or "—" for c in cells])
    rows.append(["behind each figure"] + [_cell_size(c) for c in cells])
    return _table(header, rows)


def _paper_table1() -> list[str]:
    header = ["figure"] + [f"{paper.PAPER_METHODS[m]} · {_set_label(s)}" for m in paper.TABLE1 for s in paper.PAPER_SETS]
    rows = [[title] + [pfmt(paper.TABLE1[m][s][key]) for m in paper.TABLE1 for s in paper.PAPER_SETS]
            for key, title in paper.TABLE1_ROWS.items()]
    return _table(header, rows)


def _fractions(cells: list[dict]) -> list[str]:
    header = ["method · set", "grasps", "collision-free", "below the table", "force closure",
              "time for N grasps (s)", "paper: below the table"]
    rows = []
    for c in cells:
        if c["status"] == NOT_RUN:
            continue
        ref = paper.BELOW_TABLE.get(c["method"])
        rows.append([f"{c['method']} · {_set_label(c['object_set'])}", str(c["grasps"]),
                     _stat(c["fraction_collision_free"]), _stat(c["fraction_below_table"]),
                     _stat(c["fraction_force_closure"]), _stat(c["time_n_grasps_s"]),
                     f"{100 * ref:.2f}%" if ref is not None else "—"])
    return _table(header, rows) if rows else ["No results."]


def _size_notes(report: dict) -> list[str]:
    notes = []
    for c in report["table1"]["cells"]:
        if c["status"] == NOT_RUN:
            continue
        small = []
        if c["scenes"] < paper.PAPER_SCENES_PER_SET:
            small.append(f"{c['scenes']} scenes (paper: {paper.PAPER_SCENES_PER_SET})")
        if any(n < paper.PAPER_GRASPS_PER_TARGET for n in c["n_grasps"]):
            small.append(f"{'/'.join(map(str, c['n_grasps']))} grasps per target "
                         f"(paper: {paper.PAPER_GRASPS_PER_TARGET})")
        if small:
            notes.append(f"* {c['method']} on {c['object_set']}: " + ", ".join(small) + " — smaller than the paper's run.")
    return notes


def _image(title: str, rel: str | None, prefix: str, reason: str | None) -> list[str]:
    if rel is None:
        return [f"*{title}: not drawn — {reason}.*"]
    return [f"![{title}]({prefix}{rel})"]


def _fig4b(f4b: dict, link_prefix: str, h: str) -> list[str]:
    """The Fig. 4b section: the plot, our fractions per bin and the paper's bar heights, said
    for what they are."""
    lines = [f"{h}# Finger spread (Fig. 4b)", ""]
    lines += _image("finger-spread histogram per method", f4b["file"], link_prefix, f4b.get("skipped"))
    if f4b["series"]:
        edges = f4b["series"][0]["bin_edges_deg"]
        header = ["method", "grasps"] + [f"{edges[i]:.0f}–{edges[i + 1]:.0f}°" for i in range(len(edges) - 1)]
        rows = [[s["method"], str(s["grasps"])] + [fmt(f) for f in s["fraction"]] for s in f4b["series"]]
        pe = paper.FIG4B["bin_edges_deg"]
        rows.append(["paper: DDGC, bar heights as printed", "—"]
                    + [pfmt(f) for f in paper.FIG4B["bar_heights"]] + ["—"] * (len(edges) - len(pe)))
        rows.append(["paper: DDGC, the same divided by their sum", "—"]
                    + [fmt(f) for f in paper.fig4b_shape()] + ["—"] * (len(edges) - len(pe)))
        lines += [""] + _table(header, rows)
        lines += ["", f"Our rows are fractions of each method's grasps (each row sums to 1). The "
                      f"paper's rows: {paper.FIG4B_NOTE}."]
    return lines


def render_markdown(report: dict, link_prefix: str = "", level: int = 1) -> str:
    """The report as markdown; image links are ``link_prefix`` + the file's path relative to the
    report folder; headings start at ``level``."""
    h = "#" * level
    lines = [f"{h} ddgc-bench report", "",
             f"Made by `{report['command']}` (ddgc-bench {report['package_version']}, commit "
             f"{report['git_commit']}, {report['created']}). Figures are means over scored targets "
             f"with {int(report['confidence'] * 100)}% percentile-bootstrap intervals "
             f"({report['bootstrap']} resamples of the targets, seed {report['seed']}); "
             f"\"{NOT_RUN}\" marks a method or set without results. Metric definitions: BENCHMARK.md.", ""]
    notes = _size_notes(report)
    incomplete = [r for r in report["runs"] if not r["complete"]]
    if notes or incomplete:
        lines += [f"{h}# Run size", ""] + notes
        lines += [f"* {r['path']}: only {r['shards_finished']} of {r['shards_total']} shards finished "
                  "(rerun its command to finish it)." for r in incomplete]
        lines.append("")
    lines += [f"{h}# Table I (our runs)", ""] + _table1(report["table1"]["cells"]) + [""]
    lines += ["Quality `exact`: GraspIt!'s ε with the exact hull; `graspit`: GraspIt!'s own qhull call "
              "(its failures score −1); `paper-code`: ranked by the paper code's value, ε exact. The "
              "paper-code row is the DDGC / Multi-FinGAN evaluation code's frictionless, torque-free "
              "value (fingers swept to 4 mm, no autograsp), a compatibility column stored by every "
              "run: \"—\" for runs made before it existed. Definitions: BENCHMARK.md.", ""]
    lines += [f"{h}# Table I (paper)", "", f"{paper.CITATION}, Table I: {paper.PAPER_SCENES_PER_SET} "
              f"scenes per set, {paper.PAPER_GRASPS_PER_TARGET} grasps per target, GraspIt! at "
              f"{paper.PAPER_GRASPIT_STEPS:,} steps. Its ε conventions are not stated, so the columns "
              "are a reference, not a like-for-like comparison.", ""] + _paper_table1() + [""]
    lines += [f"{h}# Grasps collision-free and below the table", "",
              "Fractions of all returned grasps (per-target fractions weighted by the grasps each "
              "returned; intervals resample targets).", ""] + _fractions(report["table1"]["cells"]) + [""]
    f4a = report["fig4a"]
    lines += [f"{h}# Top-10 ε against clutter (Fig. 4a)", ""]
    lines += _image("top-10 epsilon vs objects in the scene", f4a["file"], link_prefix, f4a.get("skipped"))
    if f4a["series"]:
        levels = sorted({p["level"] for s in f4a["series"] for p in s["levels"]})
        header = ["method", "set"] + [f"{k} object{'s' if k > 1 else ''}" for k in levels]
        rows = [[s["method"], _set_label(s["object_set"])] +
                [next((f"{fmt(p['mean'])} (n={p['targets']})" for p in s["levels"] if p["level"] == k), "—")
                 for k in levels] for s in f4a["series"]]
        lines += [""] + _table(header, rows)
    paper_rows = [[paper.PAPER_METHODS[m]] + [pfmt(v) for v in pts.values()] for m, pts in paper.FIG4A.items()]
    lines += ["", "Paper, Fig. 4a:", ""] + _table(["method", "1", "2", "3", "4"], paper_rows) + [""]
    lines += _fig4b(report["fig4b"], link_prefix, h)
    lines.append("")
    rend = report["renders"]
    lines += [f"{h}# Example grasps (Fig. 5)", ""]
    if rend["items"]:
        lines += ["The best-ranked grasp of each target (left: hand white, target in full colour, other "
                  "objects dimmed, table black), beside the RGB image the method was given (right).", ""]
    for it in rend["items"]:
        eps = f", ε = {fmt(it['epsilon'])}" if it.get("epsilon") is not None else ""
        eps += f", score {fmt(it['score'])}" if it.get("score") is not None else ""
        lines += [f"{it['method']} · {it['object_set']}, scene {it['scene']} ({it['level']} "
                  f"object{'s' if it['level'] > 1 else ''}), target "
                  f"{it['object_id']}{eps}:", "", f"![{it['method']} scene {it['scene']}]({link_prefix}{it['file']})", ""]
    for s in rend["skipped"]:
        lines += [f"* {s['method']}: no renders — {s['reason']}."]
    if not rend["items"] and not rend["skipped"]:
        lines.append("No results to render.")
    lines += ["", f"{h}# Provenance", ""]
    for r in report["runs"]:
        o = r["objects"]
        ds = r["dataset"]
        v = r["versions"]
        lines += [f"**{r['label']} on {r['object_set']}** — `{r['path']}`: {r['targets']} targets "
                  f"({r['failures']} failed) in {r['scenes']} scenes, {r['shards_finished']}/{r['shards_total']} shards.", "",
                  "```bash"]
        if ds["gen_command"]:
            lines.append(ds["gen_command"])
        lines += [r["command"], "```", ""]
        if r.get("command_note"):
            lines += [f"* note: {r['command_note']}"]
        lines += [
                  f"* seeds: run {r['seed']}, dataset {ds['seed'] if ds['seed'] is not None else 'unknown (dataset not found)'}",
                  f"* objects: set `{o['set']}` of {o['set_objects']} ({o['set_real']} real meshes, "
                  f"{o['set_stand_in']} stand-ins); targets: {o['targets_real']} real, {o['targets_stand_in']} "
                  f"stand-in, {o['distinct_target_objects']} distinct objects",
                  f"* made {r['created']} at commit {r['git_commit']}",
                  "* versions: " + ", ".join(f"{k} {val}" for k, val in v.items()), ""]
    if not report["runs"]:
        lines.append("No runs.")
    lines += [f"{h}# Paper reference: Table II (real robot; no counterpart here)", "",
              f"{paper.CITATION}, Table II: 7 real scenes of 4 objects, 8 grasps each.", ""]
    lines += _table(["figure"] + list(paper.PAPER_METHODS.values()),
                    [[title] + [pfmt(paper.TABLE2[m][key]) for m in paper.PAPER_METHODS]
                     for key, title in paper.TABLE2_ROWS.items()])
    return "\n".join(lines) + "\n"


def update_benchmark_md(path, report_markdown: str) -> bool:
    """Put ``report_markdown`` between the report markers of ``path`` (appended with the markers
    when the file has none; the file is made when missing). Returns whether the file changed."""
    path = Path(path)
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    block = f"{BEGIN}\n{report_markdown.rstrip()}\n{END}"
    b, e = text.find(BEGIN), text.find(END)
    if b < 0 and e < 0:
        new = (text.rstrip() + "\n\n" if text.strip() else "") + block + "\n"
    elif b < 0 or e < b or text.count(BEGIN) > 1 or text.count(END) > 1:
        raise InputError(f"{path}: the markers {BEGIN} and {END} must appear once each, in that "
                         "order; fix them by hand")
    else:
        new = text[:b] + block + text[e + len(END):]
    if new == text:
        return False
    atomic_write_text(path, new)
    return True


def relative_prefix(report_dir: Path, markdown_file: Path) -> str:
    """The link prefix that points from ``markdown_file`` into ``report_dir``."""
    rel = os.path.relpath(Path(report_dir).resolve(), Path(markdown_file).resolve().parent)
    return "" if rel == "." else rel.replace(os.sep, "/") + "/"
