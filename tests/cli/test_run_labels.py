"""The run table names each figure once."""

from __future__ import annotations

from ddgc_bench.cli.run import figure_labels


def test_timing_row_once_when_n_is_the_timing_size():
    labels = figure_labels(top_k=10, n_grasps=10, n_timing=10)
    assert list(labels.values()).count("time for 10 grasps (s)") == 1
    assert len(set(labels.values())) == len(labels)


def test_both_timing_rows_otherwise():
    labels = figure_labels(top_k=5, n_grasps=100, n_timing=10)
    assert labels["time_n_timing_s"] == "time for 10 grasps (s)"
    assert labels["time_n_grasps_s"] == "time for 100 grasps (s)"
    assert labels["top_k_epsilon"] == "top-5 epsilon (mean)"
