"""Running the CLI in tests: in this process, or as a fresh process on this checkout."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from ddgc_bench.cli.main import main
from tests.conftest import REPO_ROOT

# How long a test waits on a CLI process: a bound that catches a hang, never a speed check (on a
# loaded machine a step can take many times its usual time).
WAIT_S = 300


def run(argv, capsys):
    """Run the CLI in this process; return (exit code, stdout, stderr)."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
        raise SystemExit(0)
    captured = capsys.readouterr()
    return exc.value.code or 0, captured.out, captured.err


def run_random(dataset, out, capsys, *extra):
    """``ddgc-bench run --method random`` (12 grasps per target, top 3) on ``dataset`` into
    ``out`` in this process, with ``extra`` arguments; (exit code, stdout, stderr)."""
    return run(["run", "--method", "random", "--data", str(dataset), "--grasps", "12", "--top-k", "3",
                "--out", str(out), *extra], capsys)


def _sigint_as_at_a_terminal() -> None:
    # A test run started in the background by a non-interactive shell ignores SIGINT, and
    # children inherit that; the Ctrl-C tests need the process a user at a terminal gets.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cli_process(argv, **kw) -> subprocess.Popen:
    """``ddgc-bench ARGV`` in a fresh process running this checkout."""
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    code = "import sys; from ddgc_bench.cli.main import main; sys.argv[0] = 'ddgc-bench'; main()"
    return subprocess.Popen([sys.executable, "-c", code, *argv], env=env, cwd=REPO_ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_as_at_a_terminal, **kw)
