"""The ``ddgc-bench`` command line: argument parsing only; the work happens in the library."""

from __future__ import annotations

import errno
import logging
import os
import sys

import click

from ddgc_bench.version import __version__
from ddgc_bench.cli.command import Group
from ddgc_bench.cli.console import err_console
from ddgc_bench.errors import DdgcBenchError

log = logging.getLogger(__name__)


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
@click.version_option(__version__, prog_name="ddgc-bench")
@click.option("-v", "--verbose", count=True, help="More log output (-v info, -vv debug).")
def cli(verbose: int) -> None:
    """ddgc-bench: cluttered-scene datasets with Barrett BH8-280 grasps, and a grasp-planner benchmark.

    \b
    Typical use:
      ddgc-bench objects list --set egad-val     # the 49 evaluation objects
      ddgc-bench objects show egad-gen:val:A0 --out obj.png
      ddgc-bench objects import egad /data/egad  # use real meshes where you have them
      ddgc-bench gen --set egad-val              # 400 scenes with labelled grasps
      ddgc-bench run --method ddgc               # benchmark a method (graspit, multifingan, ...)
      ddgc-bench clear --method ddgc             # clear 4-object scenes in simulation (Table II)
      ddgc-bench train --method ddgc --data datasets/train
      ddgc-bench report results/*                # Table I, Fig. 4 plots, renders
      ddgc-bench score --data D --grasps g.csv   # score your own grasps with the same harness
      ddgc-bench export --format csv --run R     # GraspIt! worlds, ACRONYM HDF5, CSV / Parquet
      ddgc-bench check-method NAME               # the conformance check of a (plug-in) method
    """
    # Nothing here: this runs before a subcommand parses its arguments (so before its --help).
    # A command sets up logging when it is invoked and imports trimesh once its arguments are
    # checked (ddgc_bench.cli.command.Command).


def _register() -> None:
    from ddgc_bench.cli.check_method import check_method
    from ddgc_bench.cli.clear import clear
    from ddgc_bench.cli.data import info, show, verify
    from ddgc_bench.cli.export import export
    from ddgc_bench.cli.gen import gen
    from ddgc_bench.cli.objects import objects
    from ddgc_bench.cli.report import report
    from ddgc_bench.cli.run import run
    from ddgc_bench.cli.score import score
    from ddgc_bench.cli.train import train

    cli.add_command(objects)
    for command in (gen, info, verify, show, run, score, clear, train, report, export, check_method):
        cli.add_command(command)


_register()


def main(argv: list[str] | None = None) -> None:
    """Console-script entry: map toolkit errors to one line and an exit code, never a traceback."""
    try:
        cli.main(args=argv, prog_name="ddgc-bench", standalone_mode=False)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except click.ClickException as e:
        e.show()
        sys.exit(e.exit_code)
    except click.exceptions.Abort:
        err_console.print("interrupted; finished work is kept, run the same command again to resume")
        sys.exit(130)
    except KeyboardInterrupt:
        err_console.print("interrupted; finished work is kept, run the same command again to resume")
        sys.exit(130)
    except DdgcBenchError as e:
        err_console.print(f"error: {e}", style="bold red", highlight=False, markup=False, soft_wrap=True)
        sys.exit(e.exit_code)
    except OSError as e:
        log.debug("OSError", exc_info=True)
        err_console.print(f"error: {os_error_line(e)}", style="bold red", highlight=False,
                          markup=False, soft_wrap=True)
        sys.exit(5 if e.errno == errno.ENOSPC else 1)


def os_error_line(e: OSError) -> str:
    """One line for an operating-system error: the path, what went wrong, what to do."""
    where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None) or "a file"
    if e.errno == errno.ENOSPC:
        return (f"disk full while writing {where}; free space and rerun the same command "
                "(finished work is kept)")
    what = e.strerror or (os.strerror(e.errno) if e.errno else str(e) or type(e).__name__)
    return (f"{where}: {what}; check that the path exists and you may read and write there, or "
            "choose another path (-vv shows the details)")


if __name__ == "__main__":  # pragma: no cover
    main()
