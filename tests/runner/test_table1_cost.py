"""The paper-size cost projection (benchmarks/table1_cost.py) on records with known times."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.table1_cost import projection, target_seconds


def test_target_seconds_are_the_three_timed_parts_of_finished_targets():
    records = [{"ok": True, "time_n_grasps_s": 3.0, "time_n_timing_s": 0.5, "harness_s": 1.5},
               {"ok": False, "failure": "x"},
               {"ok": True, "time_n_grasps_s": 1.0, "time_n_timing_s": None, "harness_s": 2.0}]
    parts = target_seconds(records)
    np.testing.assert_array_equal(parts, [[3.0, 0.5, 1.5], [1.0, 0.0, 2.0]])
    assert target_seconds([]).shape == (0, 3)


def test_projection_scales_by_targets_over_workers_from_mean_and_median():
    per = {"a": [1.0, 2.0, 9.0], "b": [3600.0]}
    hours = projection(per, targets=3600, workers=2)
    np.testing.assert_allclose(hours["a"], [4.0 * 3600 / 2 / 3600, 2.0 * 3600 / 2 / 3600])
    np.testing.assert_allclose(hours["b"], [1800.0, 1800.0])
    np.testing.assert_allclose(hours["all methods"], hours["a"] + hours["b"])
    assert hours["a"][0] == pytest.approx(2.0) and hours["a"][1] == pytest.approx(1.0)
