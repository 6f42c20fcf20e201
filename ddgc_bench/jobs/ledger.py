"""The resumable, checksummed ledger of a job folder (``gen``'s dataset, ``run``'s results).

A job folder holds one file per finished unit of work (a dataset shard, a run's target shard)
and one document (``manifest.json``, ``run.json``) that lists every unit as an entry with at
least ``"file"`` and ``"sha256"`` (None until the unit is finished). A unit counts as done only
when its file is present with the recorded sha256, so after Ctrl-C, kill -9 or a full disk a
rerun keeps every finished unit and redoes the rest. The document's own format (its other
fields, provenance) is the job's; this module keeps the part both jobs share: the order of
writing (unit file atomically, then its checksum into the document, then the document
atomically, with Ctrl-C deferred in between), the check of a recorded unit, and the wall time of
each invocation that worked on the folder (:class:`Sitting`).
"""

from __future__ import annotations

import datetime as _dt
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ddgc_bench.errors import DataError
from ddgc_bench.io import atomic_write_bytes, sha256_bytes, sha256_file
from ddgc_bench.signals import interrupts_deferred

__all__ = ["unit_problem", "adopt_finished", "commit_unit", "read_unit", "read_units", "read_document",
           "Sitting"]

log = logging.getLogger(__name__)


def unit_problem(path: Path, sha256: str | None, record: str = "the record") -> str | None:
    """Why the unit file ``path`` recorded with ``sha256`` cannot be kept, or None: "missing",
    "corrupt (sha256 differs from <record>)"; "not finished" when nothing is recorded."""
    if not sha256:
        return "not finished"
    if not Path(path).is_file():
        return "missing"
    if sha256_file(path) != sha256:
        return f"corrupt (sha256 differs from {record})"
    return None


def adopt_finished(folder: Path, units: list[dict[str, Any]], previous: list[dict[str, Any]], key: str,
                   record: str, redo: str = "recomputed") -> None:
    """Resume a job: give each entry of ``units`` (the planned ones, ``sha256`` None) the checksum
    its namesake in ``previous`` (the document's list, matched by ``entry[key]``) recorded, where
    that unit's file in ``folder`` is intact; a recorded one that is missing or corrupt is
    logged and left to be redone (``"<file> is corrupt (...); it will be <redo>"``)."""
    done = {u[key]: u["sha256"] for u in previous if u.get("sha256")}
    for u in units:
        f = Path(folder) / u["file"]
        problem = unit_problem(f, done.get(u[key]), record)
        if problem is None:
            u["sha256"] = done[u[key]]
        elif u[key] in done:
            log.warning("%s is %s; it will be %s", f, problem, redo)


def commit_unit(path: Path, data: bytes, entry: dict[str, Any], save: Callable[[], None],
                write: Callable[[Path, bytes], None] = atomic_write_bytes, **fields: Any) -> None:
    """Record a finished unit: write ``data`` to ``path`` (atomically, with ``write``), set
    ``entry["sha256"]`` and ``fields``, then ``save()`` the document; a Ctrl-C waits until all
    three are done, so the document never names a file that is not there."""
    with interrupts_deferred():
        write(Path(path), data)
        entry.update(sha256=sha256_bytes(data), **fields)
        save()


def read_unit(path: Path, sha256: str | None, remedy: str) -> bytes:
    """The bytes of a finished unit, checked against its recorded ``sha256``; DataError naming
    the file and ``remedy`` (the command that redoes it) when it is missing or corrupt."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        data = None
    if data is None or sha256_bytes(data) != sha256:
        raise DataError(f"{path}: missing or corrupt; {remedy}")
    return data


def read_units(folder: Path, entries: list[dict[str, Any]], remedy: str) -> list[bytes]:
    """The bytes of every finished unit of ``entries`` (the document's list; unfinished ones are
    skipped), in their order, each checked as :func:`read_unit` checks it."""
    return [read_unit(Path(folder) / e["file"], e["sha256"], remedy) for e in entries if e.get("sha256")]


def read_document(path: Path, schema: str, version: int, kind: str) -> dict | None:
    """The job document at ``path`` (None when there is none), or DataError naming the file when
    it is unreadable, of another schema, or of another schema version; ``kind`` names the
    document in those errors (e.g. ``"run"``, ``"clearance"``)."""
    import json

    path = Path(path)
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: not a readable {kind} file ({exc}); remove it or choose another --out") from None
    if doc.get("schema") != schema:
        raise DataError(f"{path}: not a ddgc-bench {kind} file; choose another --out")
    if doc.get("schema_version") != version:
        raise DataError(f"{path}: {kind} schema version {doc.get('schema_version')} is not "
                        f"{version}; choose another --out")
    return doc


class Sitting:
    """One invocation's work on a job folder, appended to its document's list ``sittings`` as
    ``{"started": ISO time, "seconds": wall s, "units": units finished, "on": where it ran}``.

    :meth:`tick` brings ``seconds`` up to date; the job calls it before each save of the
    document, so a sitting that is killed keeps its time up to its last finished unit (the work
    lost with it is not counted). A job's wall time over all its sittings is the sum.
    """

    def __init__(self, sittings: list[dict[str, Any]], on: str) -> None:
        self._t0 = time.perf_counter()
        started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        self.entry: dict[str, Any] = {"started": started, "seconds": 0.0, "units": 0, "on": str(on)}
        sittings.append(self.entry)

    def tick(self, units: int = 0) -> None:
        """Add ``units`` finished and set the wall time so far."""
        self.entry["units"] += int(units)
        self.entry["seconds"] = round(time.perf_counter() - self._t0, 1)
