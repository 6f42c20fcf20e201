"""The report's PNG plots (matplotlib, headless): Fig. 4a and Fig. 4b of the paper from our runs,
each with a panel of the paper's own figure beside them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ddgc_bench.io import atomic_path
from ddgc_bench.report import paper

FIG4A_FILE = "fig4a_epsilon_vs_objects.png"
FIG4B_FILE = "fig4b_spread_histogram.png"
_COLOURS = {"graspit": "tab:red", "multifingan": "black", "ddgc": "tab:blue"}
_OTHER = ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def _pyplot():
    """matplotlib's pyplot on the Agg backend, or None when it is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


#: why a plot is missing when matplotlib is
MISSING = "matplotlib is not installed (pip install matplotlib)"


def _colour(label: str, others: dict) -> str:
    """The paper's colour for its methods, the next free one for any other label."""
    if label in _COLOURS:
        return _COLOURS[label]
    return others.setdefault(label, _OTHER[len(others) % len(_OTHER)])


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")


def plot_epsilon_vs_objects(series: list[dict], path: Path) -> str | None:
    """Fig. 4a: top-k ε (mean, 95% CI as error bars) against objects in the scene, one line per
    method, one panel per object set with results, then the paper's panel. ``series`` as made by
    :func:`~ddgc_bench.report.tables.by_level`. Returns the reason when nothing was drawn."""
    plt = _pyplot()
    if plt is None:
        return MISSING
    sets = list(dict.fromkeys(s["object_set"] for s in series))
    n = len(sets) + 1
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), squeeze=False)
    others: dict = {}
    for ax, name in zip(axes[0], sets):
        for s in (s for s in series if s["object_set"] == name):
            lv = [p for p in s["levels"] if p["mean"] is not None]
            x = np.array([p["level"] for p in lv])
            y = np.array([p["mean"] for p in lv])
            ci = np.array([p["ci"] for p in lv]).reshape(-1, 2)
            ax.errorbar(x, y, yerr=np.abs(ci.T - y), marker="o", capsize=3, color=_colour(s["method"], others),
                        label=f"{s['method']} ({sum(p['targets'] for p in lv)} targets)")
        ax.set_title(f"ours: {name}")
    ax = axes[0][-1]
    for m, pts in paper.FIG4A.items():
        ax.plot(list(pts), list(pts.values()), marker="x", linestyle="--", color=_COLOURS[m],
                label=paper.PAPER_METHODS[m])
    ax.set_title("paper, Fig. 4a (set not stated)")
    for ax in axes[0]:
        ax.set_xlabel("number of objects in scene")
        ax.set_ylabel("top-10 ε-quality")
        ax.xaxis.set_major_locator(plt.MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _save(fig, path)
    plt.close(fig)
    return None


def _spread_ticks(ax, top: float) -> None:
    """Spread-angle ticks at the 18° bin edges; labels every 18° up to 90°, every 36° beyond (so
    they never run together), on x from 0 to ``top``."""
    from matplotlib.ticker import MultipleLocator

    ax.set_xlim(0, top)
    ax.xaxis.set_major_locator(MultipleLocator(18 if top <= 90 else 36))
    ax.xaxis.set_minor_locator(MultipleLocator(18))
    ax.tick_params(axis="x", labelsize=8)
    ax.set_xlabel("spread angle (°)")


def plot_spread_histograms(histograms: list[dict], path: Path) -> str | None:
    """Fig. 4b: the fraction of grasps per 18° finger-spread bin, one panel per method with
    results (sharing one y-axis), then the paper's (DDGC) panel on its own axis: its bar heights
    as printed, which are not fractions (see :data:`~ddgc_bench.report.paper.FIG4B_NOTE`), with
    their shape on our scale as an outline. ``histograms`` as made by
    :func:`~ddgc_bench.report.tables.spread_histograms`. Returns the reason when nothing was drawn."""
    plt = _pyplot()
    if plt is None:
        return MISSING
    fig = spread_figure(plt, histograms)
    _save(fig, path)
    plt.close(fig)
    return None


def spread_figure(plt, histograms: list[dict]):
    """The figure of :func:`plot_spread_histograms`, not yet saved."""
    n = len(histograms) + 1
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.4), squeeze=False)
    axes = axes[0]
    others: dict = {}
    top = 90.0
    for ax, h in zip(axes, histograms):
        edges = np.asarray(h["bin_edges_deg"], float)
        frac = np.asarray(h["fraction"], float)
        ax.bar(edges[:-1], frac, width=np.diff(edges), align="edge", edgecolor="white",
               color=_colour(h["method"], others))
        used = edges[1:][frac > 0]
        top = max(top, float(used.max()) if len(used) else 0.0)
        ax.set_title(f"ours: {h['method']} ({h['grasps']} grasps)", fontsize=9)
        if ax is not axes[0]:
            ax.sharey(axes[0])
            ax.tick_params(axis="y", labelleft=False)
    for ax in axes[:-1]:
        _spread_ticks(ax, top)
        ax.grid(alpha=0.3, axis="y")
    if histograms:
        axes[0].set_ylabel("fraction of grasps (sums to 1)")
    ax = axes[-1]
    edges = np.asarray(paper.FIG4B["bin_edges_deg"], float)
    heights = paper.FIG4B["bar_heights"]
    ax.bar(edges[:-1], heights, width=np.diff(edges), align="edge", edgecolor="white",
           color=_COLOURS["ddgc"], alpha=0.6, label=f"as printed (sum {sum(heights):.2f})")
    ax.stairs(paper.fig4b_shape(), edges, color="black", linestyle="--", linewidth=1.2,
              label="divided by the sum (shape only)")
    ax.set_title("paper, Fig. 4b: DDGC", fontsize=9)
    ax.set_ylabel("bar height as printed (not a fraction)", fontsize=8)
    _spread_ticks(ax, float(edges[-1]))
    ax.set_ylim(0, 1.25 * max(heights))
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig
