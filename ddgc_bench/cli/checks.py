"""Cheap checks of command arguments, for the commands' prechecks (see :mod:`.command`).

Standard library, :mod:`ddgc_bench.errors` and :mod:`ddgc_bench.extras` only: they run before any heavy import, so a
missing path or an unknown name is reported at once. The library checks the same things again
(and more) when it opens the files.
"""

from __future__ import annotations

from pathlib import Path

from ddgc_bench.errors import InputError


def dataset_exists(path: Path, label: str = "", gen_options: str = "") -> None:
    """InputError when there is nothing at dataset ``path``; ``label`` names the option (e.g.
    ``"--data"``), ``gen_options`` go into the suggested ``ddgc-bench gen`` command."""
    if not path.exists():
        prefix = f"{label} {path}" if label else str(path)
        gen = " ".join(["ddgc-bench gen", *([gen_options] if gen_options else []), "--out", str(path)])
        raise InputError(f"{prefix}: no dataset there; make one with `{gen}`")


def workers_or_scheduler(workers: int | None, scheduler: str | None) -> None:
    """InputError when both more than one local worker and a Dask scheduler are given."""
    if workers is not None and workers > 1 and scheduler:
        raise InputError(f"--workers {workers} --scheduler {scheduler}: give one of the two")


def scheduler_usable(scheduler: str | None) -> None:
    """InputError naming the extra to install (``[dask]``) when ``--scheduler`` is given and
    Dask is not installed (nothing is imported)."""
    if scheduler:
        from ddgc_bench.extras import require

        require("dask", f"--scheduler {scheduler}")


def output_file_writable(path: Path) -> None:
    """InputError when file ``path`` cannot be written: its folder is a file, cannot be made, or
    is read-only (the folder is made when it can be)."""
    from ddgc_bench.io import check_writable

    check_writable(path.parent)
