"""Options that several commands share, each stated once."""

from __future__ import annotations

from pathlib import Path

import click

from ddgc_bench.config import DEFAULT_QUALITY


def friction_option(used_in: str, positive: bool = False):
    """``--friction MU`` (default the harness's μ, :attr:`~ddgc_bench.config.QualityConfig.mu`,
    shown in ``--help``) for a command whose ε uses it in ``used_in``; ``positive``: 0 refused."""
    return click.option("--friction", "friction", default=DEFAULT_QUALITY.mu, show_default=True,
                        type=click.FloatRange(min=0, min_open=positive), metavar="MU",
                        help=f"Friction coefficient μ of the hand–object contacts, used in {used_in}; "
                             "the default is the harness's (GraspIt!'s rubber on wood). Part of the "
                             "output's configuration: resuming with another μ is refused.")


def method_option(f):
    """``--method NAME`` (required) of a command that runs a grasp method."""
    return click.option("--method", required=True, metavar="NAME",
                        help="Grasp method (built-in: ddgc, multifingan, graspit, random; plug-ins via "
                             "the ddgc_bench.methods entry points).")(f)


def dataset_options(f):
    """``--set NAME`` and ``--data DIR`` (default ``datasets/<set>``) of a command that reads a
    dataset (``--set`` listed first)."""
    f = click.option("--data", type=click.Path(path_type=Path), default=None,
                     help="Dataset folder made by `ddgc-bench gen`.  [default: datasets/<set>]")(f)
    return click.option("--set", "set_name", default="egad-val", metavar="NAME",
                        help="Object set; the dataset defaults to datasets/<set>.")(f)
