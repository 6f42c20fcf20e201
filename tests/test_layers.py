"""The import graph of the installed packages: no cycles, and no import from a lower layer to a
higher one (docs/architecture.md draws the layers).

Every ``import`` statement counts, at module level or inside a function (a lazy import is still
a dependency). A module's layer is that of the longest prefix of its dotted name in
:data:`LAYERS`; an import of a package (``from ddgc_bench.metrics import X``) is an arrow to the
package's ``__init__``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: (folder, import name) of each installed package
PACKAGES = (("ddgc_bench", "ddgc_bench"), ("ddgc_model", "ddgc_model"), ("baselines", "ddgc_baselines"))

#: layers, lowest first; a module may import its own layer and those below
LAYERS: tuple[tuple[str, ...], ...] = (
    ("ddgc_bench.errors", "ddgc_bench.version", "ddgc_bench.lazy", "ddgc_bench.paths", "ddgc_bench.signals", "ddgc_bench.io",
     "ddgc_bench.lock", "ddgc_bench.config", "ddgc_bench.jit", "ddgc_bench.pybullet_client", "ddgc_bench.extras"),
    ("ddgc_bench.jobs", "ddgc_bench.geometry"),
    ("ddgc_bench.hand", "ddgc_bench.objects", "ddgc_bench.rendering"),
    ("ddgc_bench.scenes",),
    ("ddgc_bench.sim",),
    ("ddgc_bench.metrics",),
    ("ddgc_bench.grasps",),
    ("ddgc_bench.data",),
    ("ddgc_bench.methods",),
    ("ddgc_bench.runner",),
    ("ddgc_model", "ddgc_baselines"),
    ("ddgc_bench.report",),
    ("ddgc_bench.cli", "ddgc_bench.__main__", "ddgc_bench"),  # the package face: its API loads lazily
)


def _modules() -> dict[str, Path]:
    out = {}
    for folder, name in PACKAGES:
        base = ROOT / folder
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([name, *parts])] = path
    return out


MODULES = _modules()


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    is_pkg = MODULES[module].name == "__init__.py"
    base = module.split(".")[: len(module.split(".")) - node.level + (1 if is_pkg else 0)]
    return ".".join(base + ([node.module] if node.module else []))


def _known(name: str) -> str | None:
    """The measured module that ``name`` denotes (a submodule imported as ``from P import M``
    is resolved by the caller), or None for outside packages."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str) -> set[str]:
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node)
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for n in names:
            k = _known(n)
            if k is not None and k != module:
                out.add(k)
    return out


GRAPH = {m: _imports(m) for m in MODULES}


def layer_of(module: str) -> int:
    best, layer = -1, None
    for i, names in enumerate(LAYERS):
        for prefix in names:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, layer = len(prefix), i
    if layer is None:
        raise AssertionError(f"{module}: in no layer of tests/test_layers.py LAYERS")
    return layer


def test_every_module_has_a_layer():
    for m in MODULES:
        layer_of(m)


def test_no_import_runs_up_the_layers():
    bad = [f"{m} (layer {layer_of(m)}) -> {d} (layer {layer_of(d)})"
           for m, deps in GRAPH.items() for d in sorted(deps) if layer_of(d) > layer_of(m)]
    assert not bad, "imports from a lower layer to a higher one:\n" + "\n".join(bad)


def _cycles() -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    cycles = _cycles()
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


@pytest.mark.parametrize("colliding", ["baselines", "datasets"])
def test_no_import_of_a_name_that_collides_with_pypi(colliding):
    found = []
    for m, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            found += [f"{m}: {n}" for n in names if n == colliding or n.startswith(colliding + ".")]
    assert not found, found


def test_pyproject_installs_every_package_under_its_import_name():
    """Every package folder is in pyproject's explicit package list (a missing one would be
    left out of the wheel), under the import names above, none of them a PyPI name we collide
    with."""
    import tomllib

    setup = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    listed = set(setup["packages"])
    wanted = {m for m, path in MODULES.items() if path.name == "__init__.py"}
    assert listed == wanted
    assert setup["package-dir"] == {name: folder for folder, name in PACKAGES if folder != name}
    assert not {p.split(".")[0] for p in listed} & {"baselines", "datasets"}
