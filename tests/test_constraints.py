"""``constraints.txt`` pins exactly the dependency closure of ``ddgc-bench[test]`` (the core, the
``[learned]`` and ``[dask]`` extras, pytest), each at one version; README's test command installs
with it. The extras' import names in :mod:`ddgc_bench.extras` are those the extras install.

``python tests/test_constraints.py > constraints.txt`` writes the file again from the installed
environment (run it where the whole suite passes).
"""

from __future__ import annotations

import re
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "constraints.txt"
PROJECT = "ddgc-bench"
#: the extras README's test command installs (``.[test]`` pulls ``[learned,dask]``)
TESTED = ("test",)

HEADER = f"""\
# Tested versions: the environment the whole test suite passed in (Linux, Python 3.11, CPU torch),
# `pip freeze` restricted to the dependency closure of {PROJECT}[{",".join(TESTED)}] (the core, the
# [learned] and [dask] extras, pytest). README's test command installs with `-c constraints.txt`.
# torch is pinned without its local label (+cpu), so the CPU and the CUDA build both satisfy it.
# dask-jobqueue ([cluster]) is not tested here and not pinned.
# Written by `python tests/test_constraints.py > constraints.txt`; tests/test_constraints.py
# checks that it pins that closure exactly.
"""


def _canon(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def _wanted(requirements: list[str], extras: set[str]):
    """``(name, extras)`` of each requirement that applies here for ``extras`` of its owner."""
    from packaging.requirements import Requirement

    for text in requirements:
        req = Requirement(text)
        if req.marker is None or any(req.marker.evaluate({"extra": e}) for e in ("", *extras)):
            yield _canon(req.name), set(req.extras)


def closure(extras=TESTED) -> dict[str, set[str]]:
    """``{distribution: extras asked of it}`` that ``ddgc-bench[extras]`` needs here, the project
    itself left out (its requirements read from this checkout's pyproject.toml, the others' from
    the installed metadata). An uninstalled requirement is listed with the extras asked of it."""
    project = _project()
    optional = project.get("optional-dependencies", {})
    seen: dict[str, set[str]] = {}
    todo = [(_canon(PROJECT), set(extras))]
    done: set[tuple[str, frozenset]] = set()
    while todo:
        name, asked = todo.pop()
        if (name, frozenset(asked)) in done:
            continue
        done.add((name, frozenset(asked)))
        if name == _canon(PROJECT):
            reqs = list(project["dependencies"]) + [r for e in sorted(asked) for r in optional[e]]
        else:
            seen.setdefault(name, set()).update(asked)
            try:
                reqs = metadata.requires(name) or []
            except metadata.PackageNotFoundError:
                continue
        todo.extend(_wanted(reqs, asked))
    return seen


def read_pins(path: Path = CONSTRAINTS) -> dict[str, str]:
    """``{canonical name: version}`` of the ``name==version`` lines of ``path``."""
    pins = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, sep, version = line.partition("==")
            assert sep and version and not re.search(r"[<>!~=,; ]", version), line
            pins[_canon(name)] = version
    return pins


def frozen_lines() -> list[str]:
    """``name==version`` of the installed closure (local version labels dropped), sorted."""
    out = []
    for name in sorted(closure()):
        dist = metadata.distribution(name)
        out.append(f"{dist.metadata['Name']}=={dist.version.split('+')[0]}")
    return out


def test_constraints_pin_exactly_the_tested_closure():
    pins = read_pins()
    wanted = set(closure())
    assert sorted(wanted - set(pins)) == [], "not pinned"
    assert sorted(set(pins) - wanted) == [], "pinned, but no longer a dependency"


def test_readme_torch_is_the_pinned_torch():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert f"torch=={read_pins()['torch']}" in readme


def test_extras_import_names_are_what_the_extras_install():
    from ddgc_bench.extras import EXTRAS

    optional = _project()["optional-dependencies"]
    assert set(EXTRAS) <= set(optional)
    providers = metadata.packages_distributions()
    for extra, modules in EXTRAS.items():
        installed = set(closure((extra,)))
        for module in modules:
            dists = {_canon(d) for d in providers.get(module, [])}
            if not dists:
                pytest.skip(f"{module} is not installed here")
            assert dists & installed, (extra, module, dists)
    # the core needs none of them
    core = set(closure(()))
    assert not core & {_canon(d) for m in EXTRAS["learned"] + EXTRAS["dask"] for d in providers.get(m, [])}


if __name__ == "__main__":
    sys.stdout.write(HEADER + "\n".join(frozen_lines()) + "\n")
