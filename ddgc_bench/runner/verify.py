"""``ddgc-bench verify RESULTS``: check a results folder (``run``, ``score`` or ``clear``) as
``verify`` checks a dataset: every finished unit's file against the sha256 its document
records, and its dataset, where it can be found, against what the folder recorded of it
(:mod:`ddgc_bench.runner.dataset_ref`). For a folder that was copied or moved, before it is
reported on or resumed."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path



def documents() -> dict[str, tuple[str, int, str, str]]:
    """The documents of results folders: file name -> (schema, version, kind, unit list)."""
    from ddgc_bench.runner.clearance import CLEAR_FILE, CLEAR_SCHEMA, CLEAR_SCHEMA_VERSION
    from ddgc_bench.runner.run import RUN_FILE, RUN_SCHEMA, RUN_SCHEMA_VERSION

    return {RUN_FILE: (RUN_SCHEMA, RUN_SCHEMA_VERSION, "run", "shards"),
            CLEAR_FILE: (CLEAR_SCHEMA, CLEAR_SCHEMA_VERSION, "clearance", "scenes")}


@dataclass
class FolderReport:
    """What :func:`verify_results` found: the folder's ``kind`` (``"run"``, ``"clearance"``),
    its method and object set, units planned / finished / intact, the dataset it found
    (``dataset``: None when it is not there), ``problems`` (a folder with any is not OK) and
    ``notes`` (unfinished units, a dataset not found)."""

    path: Path
    kind: str
    method: str
    object_set: str
    unit_name: str
    units: int
    finished: int
    intact: int
    dataset: str | None = None
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def is_results_folder(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a folder holding a results document (``run.json`` or ``clear.json``)."""
    return any((Path(path) / name).is_file() for name in documents())


def verify_results(path: str | os.PathLike) -> FolderReport:
    """Check the results folder ``path`` (see the module notes). DataError when its document is
    unreadable or foreign."""
    from ddgc_bench.jobs.ledger import read_document, unit_problem
    from ddgc_bench.runner.dataset_ref import dataset_problem, locate_dataset

    path = Path(path)
    docs = documents()
    name = next(n for n in docs if (path / n).is_file())
    schema, version, kind, key = docs[name]
    doc = read_document(path / name, schema, version, kind)
    units = doc.get(key) or []
    recorded = doc.get("dataset") or {}
    config = doc.get("config") or {}
    report = FolderReport(path, kind, str(config.get("method", "?")), str(recorded.get("object_set", "?")),
                          key, len(units), sum(1 for u in units if u.get("sha256")), 0)
    intact = []
    for u in units:
        if not u.get("sha256"):
            continue
        problem = unit_problem(path / u["file"], u["sha256"], name)
        if problem is None:
            intact.append(u)
        else:
            report.problems.append(f"{path / u['file']}: {problem}")
    report.intact = len(intact)
    if report.finished < report.units:
        report.notes.append(f"{report.units - report.finished} of {report.units} {key} not finished; "
                            f"the same `ddgc-bench` command finishes them")
    where = locate_dataset(str(recorded.get("path", "")), str(config.get("data") or ""), recorded.get("identity"))
    if not where or not Path(where).exists():
        report.notes.append(f"its dataset ({recorded.get('path') or config.get('data')}) is not here: the "
                            "folder's figures stand without it; renders and a resume need it (--data)")
        return report
    diff = dataset_problem(recorded, where, lambda: _placements(path, kind, intact))
    if diff:
        report.problems.append(f"{where}: not the dataset this folder was made on ({diff})")
    else:
        report.dataset = where
    return report


def _placements(path: Path, kind: str, units: list[dict]) -> list[tuple[int, int, str]]:
    """The :data:`~ddgc_bench.runner.dataset_ref.Placement` s of ``units``, already checked."""
    from ddgc_bench.runner.clearance import episode_placements
    from ddgc_bench.runner.run import record_placements

    if kind == "run":
        return record_placements(path, units, verified=True)
    return episode_placements(path, units, verified=True)


def describe(report: FolderReport) -> str:
    """The OK line of a folder without problems."""
    from ddgc_bench.runner.dataset_ref import shown_path

    dataset = (f"its dataset {shown_path(report.dataset)} is the one it was made on" if report.dataset
               else "its dataset not checked (not here)")
    return (f"OK {report.path}: {report.kind} of {report.method} on {report.object_set}, "
            f"{report.intact}/{report.units} {report.unit_name} finished, checksums verified; {dataset}")
