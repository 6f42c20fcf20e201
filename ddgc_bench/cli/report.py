"""``ddgc-bench report``: the paper's tables and figures from run folders."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console

from ddgc_bench.cli.command import Command
from ddgc_bench.cli.console import err_console

out = Console(soft_wrap=True, highlight=False)


def _check(results: tuple[Path, ...], quality: str | None = None, **_) -> None:
    from ddgc_bench.config import quality_config
    from ddgc_bench.errors import InputError

    if quality is not None:
        quality_config(quality)
    for path in results:
        if not path.exists():
            raise InputError(f"{path}: no such results folder; give folders made by `ddgc-bench run` "
                             "or `ddgc-bench clear`")


@click.command("report", cls=Command, precheck=_check, context_settings={"show_default": True})
@click.argument("results", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("results/report"), help="Report folder (report.md, report.json, PNGs).")
@click.option("--seed", default=0, type=click.IntRange(0), help="Seed of the bootstrap resampling.")
@click.option("--bootstrap", "n_boot", default=2000, type=click.IntRange(1),
              help="Bootstrap resamples per confidence interval (95%).")
@click.option("--renders", default=3, type=click.IntRange(0), help="Example grasp renders per method (0: none, and no clearance render strips).")
@click.option("--benchmark-md", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also regenerate this file's section between <!-- report:begin --> and <!-- report:end -->.")
@click.option("--quality", default=None, metavar="NAME",
              help="Require every run to have been made with this --quality (exact, graspit, "
                   "paper-code).  [default: any; runs of different qualities are labelled]")
def report(results: tuple[Path, ...], out_dir: Path, seed: int, n_boot: int, renders: int,
           benchmark_md: Path | None, quality: str | None = None) -> None:
    """Write the report of RESULTS (folders made by `ddgc-bench run` or `ddgc-bench clear`, or
    folders holding them).

    The paper's Table I layout (method x object set, with target counts and bootstrap 95% CIs),
    Fig. 4a (top-10 epsilon vs objects in the scene) and Fig. 4b (finger spread) as PNGs, the
    fractions collision-free and below the table, example grasp renders, and the commands,
    seeds, versions and object provenance behind every number, next to the paper's figures.
    Clear folders add the simulated Table II (clearance and grasp success rates, times) beside
    the paper's real-robot figures, grasp success against epsilon (PNG) and one episode's render
    strip per method.
    """
    from ddgc_bench.report import write_report

    with err_console.status("report") as status:
        rep = write_report(list(results), out_dir, seed=seed, n_boot=n_boot, renders=renders,
                           benchmark_md=benchmark_md, quality=quality,
                           on_step=lambda what: status.update(f"report: {what}"))
    ran = [c for c in rep["table1"]["cells"] if c["status"] != "not run"]
    for c in ran:
        eps = c["top_k_epsilon"]
        k = "/".join(map(str, c["top_k"]))
        shown = f"top-{k} epsilon {eps['mean']:.4g}" if eps and eps["mean"] is not None else "all failed"
        pc = c.get("top_k_paper_code")
        if pc and pc["mean"] is not None:
            shown += f", top-{k} paper-code value {pc['mean']:.4g} (compatibility)"
        out.print(f"{c['method']} on {c['object_set']}: {c['targets']} targets, {shown}", markup=False)
    for c in rep["table2"]["cells"]:
        shown = [f"{c['scenes']} scenes, {c['attempts']} attempts"]
        for key, name in (("clearance_rate", "clearance"), ("grasp_success_rate", "grasp success")):
            if c[key]["mean"] is not None:
                shown.append(f"{name} {100 * c[key]['mean']:.1f}%")
        out.print(f"{c['method']} clearing {c['object_set']}: " + ", ".join(shown), markup=False)
    for what in ("fig4a", "fig4b"):
        if rep[what]["skipped"]:
            out.print(f"{what}: not drawn: {rep[what]['skipped']}", markup=False)
    for s in rep["renders"]["skipped"]:
        out.print(f"no renders of {s['method']}: {s['reason']}", markup=False)
    if rep["table2"]["cells"] and rep["success_vs_epsilon"]["skipped"]:
        out.print(f"success vs epsilon: not drawn: {rep['success_vs_epsilon']['skipped']}", markup=False)
    out.print(f"{out_dir}: report.md, report.json, {len(rep['renders']['items'])} renders"
              + (f", {len(rep['clear_strips']['items'])} clearance strips" if rep["table2"]["cells"] else "")
              + (f"; {benchmark_md} updated" if benchmark_md else ""), markup=False)
