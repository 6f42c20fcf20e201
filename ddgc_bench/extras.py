"""The optional parts of ddgc-bench, each installed by an extra of its ``pyproject.toml``.

The core (``gen``, ``run`` and ``clear`` with the GraspIt! planner or a plug-in, ``score``,
``report``, ``verify`` / ``info`` / ``show`` / ``export``, ``check-method``) needs neither torch
nor Dask. The learned methods (DDGC, Multi-FinGAN: :mod:`ddgc_model`) and ``train`` need the
``[learned]`` extra (torch, pytorch-kinematics); ``--scheduler`` needs ``[dask]``
(``dask[distributed]``; ``[cluster]`` adds dask-jobqueue to it).

:func:`require` asks whether an extra's modules can be imported without importing them (a
module-spec look-up, standard library only), so a command refuses at once, in one line naming the
extra to install, before any work; :func:`missing_extra_error` turns an import that failed on such
a module into that same line.
"""

from __future__ import annotations

import importlib.util

from ddgc_bench.errors import InputError

#: ``{extra: (top-level import names it provides)}``; the requirements themselves are in
#: ``pyproject.toml``'s ``[project.optional-dependencies]`` (a test keeps the two in step)
EXTRAS: dict[str, tuple[str, ...]] = {
    "learned": ("torch", "pytorch_kinematics"),
    "dask": ("dask", "distributed"),
}

#: ddgc-bench's own packages that need an extra throughout (every method they declare)
PACKAGE_EXTRAS: dict[str, str] = {"ddgc_model": "learned"}


def install_command(extra: str) -> str:
    """``pip install "ddgc-bench[extra]"``."""
    return f'pip install "ddgc-bench[{extra}]"'


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a broken or blocked package is not importable either
        return False


def missing_modules(extra: str) -> list[str]:
    """The import names of ``extra`` (a key of :data:`EXTRAS`) that cannot be imported here."""
    return [m for m in EXTRAS[extra] if not _importable(m)]


def available(extra: str) -> bool:
    """Whether every module of ``extra`` can be imported (nothing is imported)."""
    return not missing_modules(extra)


def _error(what: str, extra: str, absent: list[str]) -> InputError:
    return InputError(f"{what} needs the [{extra}] extra ({', '.join(absent)} not installed): "
                      f"{install_command(extra)}")


def require(extra: str, what: str) -> None:
    """InputError ``"<what> needs the [extra] extra (...): pip install "ddgc-bench[extra]""`` when
    a module of ``extra`` cannot be imported; nothing is imported."""
    absent = missing_modules(extra)
    if absent:
        raise _error(what, extra, absent)


def extra_of_package(module: str) -> str | None:
    """The extra that ddgc-bench's package of ``module`` needs (:data:`PACKAGE_EXTRAS`), or None."""
    return PACKAGE_EXTRAS.get(module.partition(".")[0])


def missing_extra_error(exc: ImportError, what: str) -> InputError | None:
    """The one-line error for ``exc``, an import for ``what`` that failed on a module of one of
    the extras (``exc.name``); None for any other import error."""
    top = (getattr(exc, "name", None) or "").partition(".")[0]
    extra = next((e for e, modules in EXTRAS.items() if top in modules), None)
    if extra is None:
        return None
    return _error(what, extra, missing_modules(extra) or [top])
