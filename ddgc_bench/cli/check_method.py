"""``ddgc-bench check-method``: the conformance check of one method, check by check."""

from __future__ import annotations

import click
from rich.console import Console

from ddgc_bench.cli.command import Command

out = Console(soft_wrap=True, highlight=False)


def _check(name: str, **_) -> None:
    """The name (or ``module:Class`` path), before the method's module is imported."""
    from ddgc_bench.errors import InputError
    from ddgc_bench.extras import extra_of_package, require
    from ddgc_bench.methods.registry import require_method

    if ":" in name:
        module, _, cls = name.partition(":")
        if not module or not cls:
            raise InputError(f"{name!r}: expected a registered method name or 'module:Class'")
        extra = extra_of_package(module)
        if extra is not None:
            require(extra, f"method class '{name}'")
        return
    require_method(name)


@click.command("check-method", cls=Command, precheck=_check)
@click.argument("name", metavar="NAME")
@click.option("--option", "options", multiple=True, metavar="KEY=VALUE",
              help="Build the method with this option (repeatable).  [default: the class's "
                   "conformance_options, else its defaults]")
def check_method(name: str, options: tuple[str, ...]) -> None:
    """Run the conformance check on a method: NAME registered (built-in or an installed
    plug-in's ddgc_bench.methods entry point) or a module:Class path.

    \b
    Checks, each printed as PASS or FAIL:
      interface    the class loads, has name and sample(scene, n, rng), builds, config is JSON
      output       well-formed MethodOutput (shapes, rigid poses, closing, JSON info)
      limits       DOFs within the hand model's limits
      determinism  the same seed gives the same grasps
      rng          another seed gives other grasps (randomness from the rng argument)
      inputs       the scene shown to sample is left unchanged
      timing       sample(n=10) timed by the harness after an untimed warm-up; results do
                   not depend on earlier calls
    Exits non-zero naming the failed checks.
    """
    from ddgc_bench.cli.run import _options
    from ddgc_bench.methods.conformance import run_checks
    from ddgc_bench.methods.contract import MethodError

    results = run_checks(name, _options(options) if options else None)
    for r in results:
        status = "[green]PASS[/green]" if r.ok else "[bold red]FAIL[/bold red]"
        out.print(f"{status} {r.name:<11} ", end="")
        out.print(r.detail, markup=False)
    failed = [r.name for r in results if not r.ok]
    if failed:
        raise MethodError(f"method '{name}' fails the conformance check: {', '.join(failed)} (listed above); "
                          "fix these before running it")
    out.print(f"method '{name}' passes all {len(results)} checks", markup=False)
