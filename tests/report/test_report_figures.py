"""Fig. 4b's layout and the paper's Fig. 4b figures as the report shows them."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

from ddgc_bench.report import paper
from ddgc_bench.report.plots import _pyplot, spread_figure
from ddgc_bench.report.tables import SPREAD_BIN_EDGES_DEG

PAPER_TEX = Path(__file__).resolve().parents[2].parent / "shared" / "paper" / "ddgc-paper.tex"


def _histograms(methods):
    rng = np.random.default_rng(0)
    out = []
    for m in methods:
        f = rng.random(len(SPREAD_BIN_EDGES_DEG) - 1)
        out.append({"method": m, "grasps": 1000, "bin_edges_deg": list(SPREAD_BIN_EDGES_DEG),
                    "fraction": (f / f.sum()).tolist()})
    return out


@pytest.mark.parametrize("methods", [("ddgc",), ("graspit", "multifingan", "ddgc", "random (standoff=0.04)")])
def test_fig4b_tick_labels_do_not_overlap(methods):
    plt = _pyplot()
    if plt is None:
        pytest.skip("matplotlib is not installed")
    fig = spread_figure(plt, _histograms(methods))
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            boxes = [t.get_window_extent(renderer) for t in ax.get_xticklabels()
                     if t.get_visible() and t.get_text()]
            assert len(boxes) >= 5
            for a, b in itertools.combinations(boxes, 2):
                assert not a.overlaps(b), (ax.get_title(), a, b)
    finally:
        plt.close(fig)


def test_paper_fig4b_values_are_the_papers_and_not_called_fractions():
    if PAPER_TEX.is_file():
        text = PAPER_TEX.read_text()
        m = re.search(r"\\label\{fig:finger_spread_histogram\}", text)
        coords = re.findall(r"ybar interval,mark=no\] plot coordinates \{([^}]*)\}", text)
        assert m and len(coords) == 1
        pts = [tuple(map(float, c.split(","))) for c in re.findall(r"\(([^)]*)\)", coords[0])]
        assert [x for x, _ in pts] == list(paper.FIG4B["bin_edges_deg"])
        assert [y for _, y in pts[:-1]] == pytest.approx(paper.FIG4B["bar_heights"])
    assert "fraction" not in paper.FIG4B
    assert sum(paper.FIG4B["bar_heights"]) == pytest.approx(1.67)
    assert "not a distribution" in paper.FIG4B_NOTE and "1.67" in paper.FIG4B_NOTE
    assert sum(paper.fig4b_shape()) == pytest.approx(1.0)


def test_report_md_says_what_the_paper_values_are():
    from ddgc_bench.report.markdown import _fig4b

    md = "\n".join(_fig4b({"file": None, "skipped": "test", "series": _histograms(("ddgc",))}, "", "##"))
    assert "paper: DDGC, bar heights as printed | — | 0.54 | 0.34 | 0.26 | 0.20 | 0.33" in md
    assert "not a distribution" in md and "each row sums to 1" in md
