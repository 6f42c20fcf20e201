"""Options that several commands share, each stated once."""

from __future__ import annotations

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
