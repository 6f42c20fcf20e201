"""The paired clearance comparison (benchmarks/compare_clearance.py) on episodes with known answers."""

from __future__ import annotations

import pytest

from benchmarks.compare_clearance import paired_differences


def _episodes(rows):
    """``{scene: episode}`` from ``(successes, attempts)`` rows of 4-object scenes."""
    return {i: {"scene": i, "objects": 4, "successes": s, "n_attempts": t, "ok": True}
            for i, (s, t) in enumerate(rows)}


def test_a_run_against_itself_differs_by_nothing():
    a = _episodes([(4, 5), (2, 8), (0, 8), (3, 6)])
    out = paired_differences(a, a, sorted(a), 500, 0)
    for figure in ("clearance rate", "grasp success rate"):
        _, _, d, (lo, hi), better, worse = out[figure]
        assert d == 0 and lo == hi == 0 and better == worse == 0


def test_differences_are_the_definitions_and_pair_the_scenes():
    a = _episodes([(4, 4), (4, 6), (2, 8)])
    b = _episodes([(2, 8), (1, 8), (2, 8)])
    out = paired_differences(a, b, [0, 1, 2], 2000, 1)
    ca, cb, d, (lo, hi), better, worse = out["clearance rate"]
    assert ca == pytest.approx(10 / 12) and cb == pytest.approx(5 / 12) and d == pytest.approx(5 / 12)
    assert 0 <= lo <= d <= hi and (better, worse) == (2, 0)
    sa, sb, d, (lo, hi), better, worse = out["grasp success rate"]
    assert sa == pytest.approx(10 / 18) and sb == pytest.approx(5 / 24)  # pooled over attempts
    assert lo <= d <= hi and (better, worse) == (2, 0)
