"""One exception family for the toolkit.

Every error that reaches a user is a :class:`DdgcBenchError` whose message is a single line naming
the offending input and what to do about it. The CLI prints that line and exits with
:attr:`DdgcBenchError.exit_code`; it never shows a traceback for these.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class DdgcBenchError(Exception):
    """Base class: a user-facing error with a one-line message."""

    exit_code = 1


class InputError(DdgcBenchError):
    """Bad user input: an unknown name, an invalid option value, a malformed spec file."""

    exit_code = 2


class MeshError(DdgcBenchError):
    """A mesh file that cannot be used: missing, not a mesh, empty, degenerate, NaN, absurd scale."""

    exit_code = 3


class DataError(DdgcBenchError):
    """A data file that is corrupt, foreign, or of an unsupported schema version."""

    exit_code = 4


class LockError(DdgcBenchError):
    """An output (dataset folder, run folder, checkpoint) that another process is writing."""

    exit_code = 6


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest choice, or ``""`` when none is close."""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


def unknown_name_error(kind: str, name: str, choices: Iterable[str]) -> InputError:
    """Build the standard "unknown X" error with a did-you-mean hint and the list of choices."""
    choices = sorted(choices)
    shown = ", ".join(choices[:12]) + (", ..." if len(choices) > 12 else "")
    return InputError(f"unknown {kind} '{name}'{did_you_mean(name, choices)}; choose one of: {shown}")
