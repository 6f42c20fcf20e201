"""The class of every ``ddgc-bench`` command: parse, check cheaply, then import the heavy parts.

``--help`` and usage errors end while click parses the arguments, before a command is invoked,
so they import nothing of the toolkit's heavy dependencies. A command's ``precheck`` then tests
its arguments (a name in a registry, a path that exists) with nothing heavier than the standard
library, so such a mistake is reported in well under a second. Only then are trimesh and the
command's own modules imported and the work done.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import click

from ddgc_bench.signals import interrupts_deferred


def setup_logging(verbose: int) -> None:
    """Log to stderr through rich: warnings, or info (``-v``) or debug (``-vv``) too."""
    from rich.logging import RichHandler

    from ddgc_bench.cli.console import err_console

    level = logging.WARNING - 10 * min(verbose, 2)
    logging.basicConfig(level=level, format="%(message)s", datefmt="[%X]",
                        handlers=[RichHandler(console=err_console, show_path=False)], force=True)


def import_trimesh() -> None:
    """Import trimesh with Ctrl-C held back until it is done.

    trimesh catches every exception (KeyboardInterrupt included) raised while it imports its
    optional parts, so a Ctrl-C that lands then would be lost and leave trimesh half-broken.
    """
    with interrupts_deferred():
        import trimesh  # noqa: F401


class Command(click.Command):
    """A click command with an optional ``precheck(**params)``, run on the parsed parameters
    before trimesh is imported and the callback runs; it raises a
    :class:`~ddgc_bench.errors.DdgcBenchError` for bad input. Invoking it also sets up
    logging at the verbosity of the top group's ``-v``."""

    def __init__(self, *args, precheck: Callable[..., None] | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.precheck = precheck

    def invoke(self, ctx: click.Context):
        setup_logging(ctx.find_root().params.get("verbose", 0))
        if self.precheck is not None:
            self.precheck(**ctx.params)
        import_trimesh()
        return super().invoke(ctx)


class Group(click.Group):
    """A click group whose subcommands are :class:`Command`\\ s."""

    command_class = Command
