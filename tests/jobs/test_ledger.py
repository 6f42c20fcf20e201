"""The job ledger: a resumed job keeps exactly the units whose files are intact."""

from __future__ import annotations

import logging

from ddgc_bench.io import sha256_bytes
from ddgc_bench.jobs.ledger import Sitting, adopt_finished, commit_unit, unit_problem


def test_adopt_finished_keeps_intact_units_and_redoes_missing_or_corrupt_ones(tmp_path, caplog):
    previous = [{"index": i, "file": f"u{i}.json", "sha256": None} for i in range(4)]
    saves = []
    for i in (0, 1, 2):  # three finished units
        commit_unit(tmp_path / f"u{i}.json", f"unit {i}".encode(), previous[i], lambda: saves.append(1))
    assert len(saves) == 3 and previous[0]["sha256"] == sha256_bytes(b"unit 0")
    (tmp_path / "u1.json").write_bytes(b"flipped")  # corrupt
    (tmp_path / "u2.json").unlink()  # missing
    planned = [{"index": i, "file": f"u{i}.json", "sha256": None} for i in range(5)]
    with caplog.at_level(logging.WARNING, logger="ddgc_bench.jobs.ledger"):
        adopt_finished(tmp_path, planned, previous, "index", "run.json", redo="scored again")
    assert [u["sha256"] is not None for u in planned] == [True, False, False, False, False]
    assert planned[0]["sha256"] == previous[0]["sha256"]
    text = caplog.text
    assert "u1.json is corrupt (sha256 differs from run.json); it will be scored again" in text
    assert "u2.json is missing; it will be scored again" in text
    assert "u3.json" not in text and "u4.json" not in text  # never finished: nothing to say
    assert unit_problem(tmp_path / "u0.json", planned[0]["sha256"]) is None


def test_a_sitting_is_appended_to_the_list_and_brought_up_to_date_by_each_tick():
    sittings = [{"started": "earlier", "seconds": 12.5, "units": 3, "on": "2 local worker processes"}]
    s = Sitting(sittings, "1 process (this one)")
    assert len(sittings) == 2 and sittings[1] is s.entry
    assert s.entry["units"] == 0 and s.entry["seconds"] == 0.0 and s.entry["on"] == "1 process (this one)"
    s.tick(1)
    s.tick(2)
    first = s.entry["seconds"]
    s.tick()
    assert s.entry["units"] == 3 and 0.0 <= first <= s.entry["seconds"]
    assert sittings[0]["seconds"] == 12.5  # the earlier sitting is left as it was
