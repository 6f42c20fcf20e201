"""Training records as files: a CSV of chosen columns and a PNG with one panel per column
(written atomically; the plot is skipped when matplotlib is missing, the CSV is the record)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

__all__ = ["write_columns_csv", "plot_columns"]


def write_columns_csv(path: Path, columns: Sequence[str], rows: list[dict]) -> None:
    """``rows`` (dicts) as CSV with ``columns`` (missing values empty)."""
    from ddgc_bench.io import atomic_write_text

    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore")
    wr.writeheader()
    for row in rows:
        wr.writerow({k: row.get(k, "") for k in columns})
    atomic_write_text(path, buf.getvalue())


def plot_columns(path: Path, rows: list[dict], keys: Sequence[tuple[str, str]], marker: str = "") -> None:
    """PNG of ``(column, title)`` panels against ``row["epoch"]`` (NaN where a row lacks one)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    from ddgc_bench.io import atomic_write_bytes

    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 2.8), squeeze=False)
    ep = [r["epoch"] for r in rows]
    for ax, (k, title) in zip(axes[0], keys):
        ax.plot(ep, [r.get(k, math.nan) for r in rows], marker=marker or None)
        ax.set_title(title)
        ax.set_xlabel("epoch")
    fig.tight_layout()
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(path, png.getvalue())
