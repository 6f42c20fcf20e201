"""No test asserts on wall-clock time: speed lives in benchmarks/ and BENCHMARK.md.

A timed assertion fails the test command on a busy machine while the code is correct. This
scans every test module for an ``assert`` that reads a clock (``time.perf_counter``,
``time.time``, ``time.monotonic``, ``time.process_time``) or a name computed from one.
"""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
CLOCKS = {"perf_counter", "perf_counter_ns", "time", "time_ns", "monotonic", "monotonic_ns",
          "process_time", "process_time_ns"}


def _reads_clock(node: ast.AST) -> bool:
    """Whether ``node`` calls ``time.<clock>()`` or a clock imported by name (``perf_counter()``)."""
    for call in ast.walk(node):
        if not isinstance(call, ast.Call):
            continue
        f = call.func
        if isinstance(f, ast.Attribute) and f.attr in CLOCKS and getattr(f.value, "id", "") == "time":
            return True
        if isinstance(f, ast.Name) and f.id in CLOCKS - {"time", "time_ns"}:
            return True
    return False


def timed_assertions(source: str) -> list[int]:
    """Line numbers of asserts that depend on a clock reading (directly or through a name)."""
    tree = ast.parse(source)
    timed_names: set[str] = set()
    for node in ast.walk(tree):  # names bound to clock readings, e.g. elapsed = now() - t0
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign)) and node.value is not None:
            uses_timed = any(isinstance(n, ast.Name) and n.id in timed_names
                             for n in ast.walk(node.value))
            if _reads_clock(node.value) or uses_timed:
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for t in targets:
                    timed_names.update(n.id for n in ast.walk(t) if isinstance(n, ast.Name))
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Assert):
            names = {n.id for n in ast.walk(node.test) if isinstance(n, ast.Name)}
            if _reads_clock(node.test) or names & timed_names:
                lines.append(node.lineno)
    return lines


def test_the_scanner_finds_a_timed_assertion():
    src = ("import time\nt0 = time.perf_counter()\nwork()\nelapsed = time.perf_counter() - t0\n"
           "assert elapsed < 2.0\nassert time.monotonic() - t0 < 10\nassert result == 3\n")
    assert timed_assertions(src) == [5, 6]


def test_no_test_asserts_on_wall_clock_time():
    found = {str(p.relative_to(TESTS)): lines for p in sorted(TESTS.rglob("test_*.py"))
             if (lines := timed_assertions(p.read_text(encoding="utf-8")))}
    assert found == {}, f"timed assertions (move them to benchmarks/): {found}"
