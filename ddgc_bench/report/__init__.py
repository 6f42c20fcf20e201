"""The benchmark report: the paper's Table I layout, Fig. 4a/4b plots, example grasp renders and
provenance from ``ddgc-bench run`` folders, and the simulated Table II, success against ε and an
episode's render strip from ``ddgc-bench clear`` folders, beside the paper's published figures.

* :func:`write_report` — run and clear folders → ``report.md``, ``report.json``, PNGs;
* :func:`update_benchmark_md` — regenerate BENCHMARK.md's section between the report markers;
* :func:`load_results`, :func:`cell_table` — the numbers alone.
"""

from ddgc_bench.report.build import write_report
from ddgc_bench.report.markdown import BEGIN, END, render_markdown, update_benchmark_md
from ddgc_bench.report.tables import RunResult, bootstrap_mean, cell_table, load_results

__all__ = ["BEGIN", "END", "RunResult", "bootstrap_mean", "cell_table", "load_results",
           "render_markdown", "update_benchmark_md", "write_report"]
