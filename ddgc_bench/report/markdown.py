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
    unfinished = [r for r in report.get("clearances", []) if not r["complete"]]
    if notes or incomplete or unfinished:
        lines += [f"{h}# Run size", ""] + notes
        lines += [f"* {r['path']}: only {r['shards_finished']} of {r['shards_total']} shards finished "
                  "(rerun its command to finish it)." for r in incomplete]
        lines += [f"* {r['path']}: only {r['scenes_finished']} of {r['scenes_total']} scenes cleared "
                  "(rerun its command to finish it)." for r in unfinished]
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
                  f"* ε: quality {r['quality']}, friction μ = {r['friction']:g}"
                  + (f" (dataset's grasp labels: μ = {ds['friction']:g})" if ds.get("friction") is not None else ""),
                  f"* objects: set `{o['set']}` of {o['set_objects']} ({o['set_real']} real meshes, "
                  f"{o['set_stand_in']} stand-ins); targets: {o['targets_real']} real, {o['targets_stand_in']} "
                  f"stand-in, {o['distinct_target_objects']} distinct objects",
                  f"* time: {_time_line(r['time'])}",
                  f"* made {r['created']} at commit {r['git_commit']}",
                  "* versions: " + ", ".join(f"{k} {val}" for k, val in v.items()), ""]
    if not report["runs"]:
        lines.append("No runs.")
    if report.get("table2", {}).get("cells"):
        lines += _clearance(report, link_prefix, h)
        return "\n".join(lines) + "\n"
    lines += [f"{h}# Paper reference: Table II (real robot; no counterpart here)", "",
              f"{paper.CITATION}, Table II: 7 real scenes of 4 objects, 8 grasps each.", ""]
    lines += _paper_table2()
    return "\n".join(lines) + "\n"


def _paper_table2() -> list[str]:
    return _table(["figure"] + list(paper.PAPER_METHODS.values()),
                  [[title] + [pfmt(paper.TABLE2[m][key]) for m in paper.PAPER_METHODS]
                   for key, title in paper.TABLE2_ROWS.items()])


def _pct(st: dict | None) -> str:
    """A rate as a percentage with its interval."""
    if not st or st.get("mean") is None:
        return "—"
    lo, hi = st["ci"]
    return f"{100 * st['mean']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


def _execution_line(settings: dict) -> str:
    """The execution settings of a clearance that differ from today's defaults (all of them are
    in report.json)."""
    try:
        from ddgc_bench.sim.execution import ExecutionConfig

        default = ExecutionConfig().to_dict()
    except ImportError:  # pragma: no cover - the physics is part of the package
        default = {}
    differ = {k: v for k, v in sorted(settings.items()) if default.get(k) != v}
    if not differ:
        return "`ExecutionConfig` defaults (every setting in report.json)"
    return ("`ExecutionConfig` defaults except " + ", ".join(f"{k} = {v}" for k, v in differ.items())
            + " (every setting in report.json)")


def _clearance(report: dict, link_prefix: str, h: str) -> list[str]:
    """The clearance sections: the simulated Table II beside the paper's, the outcomes, grasp
    success against ε, the render strips and the clear folders' provenance."""
    from ddgc_bench.report.clearance import OUTCOMES

    cells = report["table2"]["cells"]
    conf = int(report["confidence"] * 100)
    lines = [f"{h}# Table II in simulation (clearance), beside the paper's real robot", "",
             "Per scene: until it is empty or its budget (budget factor × objects) is spent, the "
             "method is asked for grasps on every remaining object in the scene as it is now "
             "(re-rendered after each removal), the harness scores them as `run` does, the "
             "collision-free grasp of highest ε is executed in the dynamic simulation (approach, "
             "close, lift, hold, shake), and a held object is removed; disturbed neighbours, and "
             "a failed target, are put back where they were (as the paper's experimenters did). "
             "*Clearance rate* = "
             "objects removed / objects per scene, averaged over scenes; *grasp success rate* = "
             "successful attempts / attempts over all attempts (an attempt without a feasible grasp "
             f"counts as failed); {conf}% bootstrap intervals resample scenes (times: attempts). "
             f"Paper: {paper.CITATION}, Table II, a real Panda with the Barrett hand, 7 scenes of 4 "
             "objects, 8 grasps each; simulation and hardware are not like for like.", ""]
    header = ["method · set", "clearance rate (%)", "paper (real)", "grasp success rate (%)", "paper (real)",
              "grasp sampling for 10 grasps (s)", "paper (real)", "time per attempt (s)", "behind each figure"]
    rows = []
    for c in cells:
        ref = paper.TABLE2.get(c["method"].split(" (")[0])
        size = (f"{c['scenes']} scenes of {'/'.join(map(str, c['scene_levels']))} objects, {c['attempts']} "
                f"attempts, budget × {'/'.join(f'{b:g}' for b in c['budget_factor'])}, "
                f"{'/'.join(map(str, c['n_grasps']))} grasps per object"
                + (f", {c['errors']} scenes ended in an error" if c["errors"] else "")
                + ("" if c["n_timing"] == [10] else f", timed on {'/'.join(map(str, c['n_timing']))} grasps"))
        rows.append([f"{c['method']} · {_set_label(c['object_set'])}", _pct(c["clearance_rate"]),
                     pfmt(ref["clearance_rate_pct"]) if ref else "—", _pct(c["grasp_success_rate"]),
                     pfmt(ref["grasp_success_rate_pct"]) if ref else "—", _stat(c["time_n_timing_s"]),
                     pfmt(ref["time_n_timing_s"]) if ref else "—", _stat(c["time_per_attempt_s"]), size])
    for m, name in paper.PAPER_METHODS.items():
        if not any(c["method"].split(" (")[0] == m for c in cells):
            ref = paper.TABLE2[m]
            rows.append([f"{m} ({name}; not run here)", NOT_RUN, pfmt(ref["clearance_rate_pct"]), NOT_RUN,
                         pfmt(ref["grasp_success_rate_pct"]), NOT_RUN, pfmt(ref["time_n_timing_s"]), NOT_RUN, "—"])
    lines += _table(header, rows) + [""]
    lines += ["Paper, Table II (real robot):", ""] + _paper_table2() + [""]
    kinds = list(OUTCOMES) + sorted({k for c in cells for k in c["outcomes"]} - set(OUTCOMES))
    lines += [f"{h}# Clearance attempts by outcome", "",
              "`approach_collision`, `missed`, `slipped`, `shaken_off`: the physics' failure kinds; "
              "`no_feasible_grasp`: no collision-free grasp on any remaining object, nothing executed; "
              "`method_error`: the method failed on every remaining object. *Disturbed*: executed "
              "attempts that moved a neighbour (which was then put back).", ""]
    rows = [[f"{c['method']} · {_set_label(c['object_set'])}", str(c["attempts"])]
            + [str(c["outcomes"].get(k, 0)) for k in kinds]
            + [f"{c['disturbing_attempts']} of {c['executed']}"] for c in cells]
    lines += _table(["method · set", "attempts", *kinds, "disturbed"], rows) + [""]
    sve = report["success_vs_epsilon"]
    lines += [f"{h}# Clearance: grasp success against ε", ""]
    lines += _image("grasp success rate per ε bin of the executed grasp", sve["file"], link_prefix, sve.get("skipped"))
    if sve["series"]:
        labels = [b["label"] for b in sve["series"][0]["bins"]]
        rows = [[s["method"]] + [f"{100 * b['mean']:.0f}% (n={b['attempts']})" if b["mean"] is not None else "—"
                                 for b in s["bins"]] for s in sve["series"]]
        lines += ["", "Executed attempts binned by the harness's ε of the executed grasp (ε ≤ 0: "
                      "no force closure); success rate and attempts per bin.", ""]
        lines += _table(["method", *labels], rows)
    lines.append("")
    strips = report["clear_strips"]
    lines += [f"{h}# One clearance episode per method", ""]
    if strips["items"]:
        lines += ["The scene before each attempt, as the method saw it (re-rendered after each removal), "
                  "with the executed grasp drawn in (green: held, red: failed; grey frame: nothing "
                  "executed).", ""]
    for it in strips["items"]:
        lines += [f"{it['method']} · {it['object_set']}, scene {it['scene']}: {it['removed']} of "
                  f"{it['objects']} objects removed in {it['attempts']} attempts:", "",
                  f"![{it['method']} clearance of scene {it['scene']}]({link_prefix}{it['file']})", ""]
    for s in strips["skipped"]:
        lines.append(f"* {s['method']}: no strip — {s['reason']}.")
    if not strips["items"] and not strips["skipped"]:
        lines.append("No strips drawn (`--renders 0`).")
    lines += ["", f"{h}# Provenance of the clearances", ""]
    for r in report["clearances"]:
        ds = r["dataset"]
        lines += [f"**{r['label']} on {r['object_set']}** — `{r['path']}`: {r['scenes_finished']}/"
                  f"{r['scenes_total']} scenes.", "", "```bash"]
        if ds["gen_command"]:
            lines.append(ds["gen_command"])
        lines += [r["command"], "```", ""]
        if r.get("command_note"):
            lines.append(f"* note: {r['command_note']}")
        lines += [f"* seeds: run {r['seed']}, dataset {ds['seed'] if ds['seed'] is not None else 'unknown'}",
                  f"* ε: quality {r['quality']}, friction μ = {r['friction']:g} (ε and the physics)",
                  f"* time: {_wall_line(r['wall'])}",
                  f"* made {r['created']} at commit {r['git_commit']}",
                  f"* execution: {_execution_line(r.get('execution') or {})}", ""]
    return lines


def duration(seconds: float) -> str:
    """``"42.0 s"``, ``"36 min 50 s"``, ``"2 h 05 min"``."""
    s = int(round(seconds))
    if seconds < 60:
        return f"{seconds:.1f} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def _wall_line(wall: dict) -> str:
    """A folder's recorded wall time, its sittings and where they ran."""
    if wall["seconds"] is None:
        return "wall time not recorded (made before ddgc-bench recorded it)"
    n = wall["sittings"]
    line = f"{duration(wall['seconds'])} wall in {n} sitting{'s' if n != 1 else ''} ({'; '.join(wall['on'])})"
    if wall.get("finished") is not None and wall["units"] < wall["finished"]:
        line += (f", which made {wall['units']} of its {wall['finished']} finished units (the others "
                 "before ddgc-bench recorded its time)")
    return line


def _time_line(t: dict) -> str:
    """A run's wall time, the compute its targets took (a sum, however parallel) and its dataset's."""
    c = t["compute"]
    line = _wall_line(t["wall"])
    if c["targets"]:
        line += (f"; compute {duration(c['method'] + c['scoring'])} over {c['targets']} targets "
                 f"(method {c['method'] / c['targets']:.2f} s, scoring {c['scoring'] / c['targets']:.2f} s a target)")
    if t["gen_wall"]["seconds"] is not None:
        line += f"; the dataset: {duration(t['gen_wall']['seconds'])} wall"
    return line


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
