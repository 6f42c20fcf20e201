"""Rich progress bars with rate and ETA, shared by all commands (stderr, so stdout stays clean)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TypeVar

from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                           TimeRemainingColumn)

from ddgc_bench.cli.console import err_console

T = TypeVar("T")


def track(items: Iterable[T], total: int, description: str, unit: str = "items") -> Iterator[T]:
    """Iterate ``items`` with a progress bar (rate in ``unit``/s and ETA)."""
    with Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
        console=err_console,
    ) as bar:
        task = bar.add_task(description, total=total, rate="")
        for item in items:
            yield item
            speed = bar.tasks[0].speed
            bar.update(task, advance=1, rate=f"{speed:.1f} {unit}/s" if speed else "")


class Counter:
    """Progress bars advanced by counts (e.g. scenes per finished shard), with rate and ETA.

    ``start(phase, total, done)`` adds a bar for a phase (``done``: finished earlier, not counted
    in the rate); ``advance(n)`` moves the latest bar on. The rate is the phase's own average
    (work finishes in bursts, one shard at a time), and the ETA follows from it.
    """

    def __init__(self, description: str, units: dict[str, str] | None = None) -> None:
        self.description = description
        self.units = units or {}
        self._bar: Progress | None = None
        self._task = None
        self._unit = "items"
        self._t0 = 0.0
        self._count = self._left = 0

    def __enter__(self) -> Counter:
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.stop()

    def start(self, phase: str, total: int, done: int = 0) -> None:
        import time

        if self._bar is None:
            self._bar = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("{task.fields[eta]}"),
                console=err_console)
            self._bar.start()
        self._unit = self.units.get(phase, phase)
        self._t0, self._count, self._left = time.perf_counter(), 0, total - done
        self._task = self._bar.add_task(f"{self.description} {phase}", total=total,
                                        completed=done, rate="", eta="")

    def advance(self, n: int) -> None:
        import time

        if self._bar is None:
            return
        self._count += n
        self._left -= n
        rate = self._count / max(time.perf_counter() - self._t0, 1e-9)
        eta = f"ETA {int(self._left / rate) // 60}:{int(self._left / rate) % 60:02d}" if self._left > 0 else ""
        self._bar.update(self._task, advance=n, rate=f"{rate:.2f} {self._unit}/s", eta=eta)
