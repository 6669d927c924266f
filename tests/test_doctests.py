"""The Examples sections of the docstrings, run as doctests, and their presence on every
public name of the API reference.

- ``test_docstring_examples``: one case per module of :mod:`sklearn_gsgw` whose source
  holds an example (a ``>>>`` line). Modules are found by ``pkgutil.walk_packages``, so a
  module added later is covered without a change here; a module without examples is not
  a case (nothing to run, nothing skipped). The examples run with ``ELLIPSIS`` and
  ``NORMALIZE_WHITESPACE``, numpy's print options set inside the test only (a context
  manager restores the caller's), scalars printed as numpy 1.25 prints them (``0.5``, not
  ``np.float64(0.5)``) and matplotlib on its off-screen backend.
- ``test_public_name_has_examples``: one case per class and function that
  ``docs/api.rst`` documents (its autosummary entries, under their ``currentmodule``):
  its own docstring has a numpydoc ``Examples`` section with at least one ``>>>`` line.
  Constants and instances (``SUPPORTED_FORMATS``, ``spectrum_cache``) have no examples.
"""

from __future__ import annotations

import doctest
import functools
import importlib
import importlib.util
import inspect
import pkgutil
import re
from pathlib import Path

import numpy as np
import pytest

import sklearn_gsgw

_FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

API_RST = Path(__file__).resolve().parents[1] / "docs" / "api.rst"

_PROMPT = re.compile(r"^\s*>>> ", flags=re.MULTILINE)
_EXAMPLES_SECTION = re.compile(r"^Examples\n-{8,}\n(.*?)(?=^\S[^\n]*\n-{3,}$|\Z)",
                               flags=re.MULTILINE | re.DOTALL)


def _module_names() -> list[str]:
    names = ["sklearn_gsgw"]
    for info in pkgutil.walk_packages(sklearn_gsgw.__path__, prefix="sklearn_gsgw."):
        names.append(info.name)
    return sorted(names)


def _source(module_name: str) -> str:
    return Path(importlib.util.find_spec(module_name).origin).read_text(encoding="utf-8")


@functools.cache
def _modules_with_examples() -> tuple[str, ...]:
    """The modules whose source holds a ``>>>`` line (read, not imported)."""
    return tuple(name for name in _module_names() if _PROMPT.search(_source(name)))


def _print_options() -> dict:
    """The numpy print options of the examples: numpy's defaults, with numpy >= 2 printing
    scalars as numpy 1.25 does (the oldest supported numpy), so that one expected output
    holds for every supported version."""
    options = {"precision": 8, "suppress": False, "linewidth": 75, "threshold": 1000}
    if int(np.__version__.split(".")[0]) >= 2:
        options["legacy"] = "1.25"
    return options


def _doctests(module) -> list[doctest.DocTest]:
    """The doctests of the objects defined in ``module`` (not those it imports)."""
    finder = doctest.DocTestFinder(exclude_empty=True)
    return [test for test in finder.find(module, module.__name__) if test.examples]


@pytest.mark.parametrize("module_name", _modules_with_examples())
def test_docstring_examples(module_name, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:  # an optional dependency that is not installed
        if (exc.name or "").startswith("sklearn_gsgw"):
            raise
        pytest.skip(f"{module_name} needs {exc.name}, which is not installed")
    tests = _doctests(module)
    assert tests, (f"{module_name} has '>>>' lines but no docstring examples that doctest "
                   f"finds (an example outside a docstring, or in an object defined elsewhere)")
    runner = doctest.DocTestRunner(optionflags=_FLAGS)
    report = []
    with np.printoptions(**_print_options()):
        for test in tests:
            runner.run(test, out=report.append, clear_globs=True)
    failures = "".join(report)
    assert runner.failures == 0, f"{module_name}: failing examples:\n{failures}"


def test_modules_with_examples_are_the_cases():
    """The cases reach subpackages and the defining modules, and no module without
    examples is a case."""
    names = set(_modules_with_examples())
    for expected in ("sklearn_gsgw.descriptors.gsgw", "sklearn_gsgw.descriptors.kernels",
                     "sklearn_gsgw.solvers.dispatch", "sklearn_gsgw.spectrum.estimator",
                     "sklearn_gsgw.mesh._check", "sklearn_gsgw._trimesh",
                     "sklearn_gsgw.stats.group_test", "sklearn_gsgw.io",
                     "sklearn_gsgw.procrustes", "sklearn_gsgw.study.plotting"):
        assert expected in names
    assert "sklearn_gsgw.__main__" not in names
    without = set(_module_names()) - names
    assert "sklearn_gsgw._params" in without and "sklearn_gsgw.stats.group_term" in without
    for name in without:
        assert not _doctests(importlib.import_module(name)), name


# -- every public class and function of the API reference has examples ----------------------


def _resolve(dotted: str):
    """The object named by ``package.module.attribute`` (the longest importable prefix)."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attribute in parts[cut:]:
            value = getattr(value, attribute)
        return value
    raise ImportError(dotted)


def _api_entries(text: str) -> list[str]:
    """The dotted names of the autosummary entries of ``text`` (an api.rst), each under the
    ``currentmodule`` before it."""
    entries, module, in_autosummary = [], None, False
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith(".. currentmodule::"):
            module, in_autosummary = stripped.split("::", 1)[1].strip(), False
        elif stripped.startswith(".. autosummary::"):
            in_autosummary = True
        elif in_autosummary and line and not line.startswith(" "):
            in_autosummary = False
        elif (in_autosummary and module and stripped
              and not stripped.startswith((":", ".."))):
            name = stripped.lstrip("~")
            entries.append(name if name.startswith("sklearn_gsgw.") else f"{module}.{name}")
    return entries


def _public_callables() -> list[str]:
    """The classes and functions among the entries of docs/api.rst."""
    return [name for name in _api_entries(API_RST.read_text(encoding="utf-8"))
            if inspect.isclass(_resolve(name)) or inspect.isroutine(_resolve(name))]


def _examples_section(docstring: str | None) -> str | None:
    """The body of the numpydoc ``Examples`` section of ``docstring``, or None."""
    match = _EXAMPLES_SECTION.search(inspect.cleandoc(docstring or ""))
    return None if match is None else match.group(1)


def test_api_entries_are_parsed():
    text = """
.. currentmodule:: sklearn_gsgw.io

.. autosummary::
   :toctree: generated/
   :nosignatures:

   load_mesh
   ~SUPPORTED_FORMATS

Next section
============

.. currentmodule:: sklearn_gsgw

.. autosummary::
   :nosignatures:

   procrustes.align_to
"""
    assert _api_entries(text) == ["sklearn_gsgw.io.load_mesh", "sklearn_gsgw.io.SUPPORTED_FORMATS",
                                  "sklearn_gsgw.procrustes.align_to"]
    names = _public_callables()
    assert {"sklearn_gsgw.stats.GroupShapeTest", "sklearn_gsgw.io.load_mesh",
            "sklearn_gsgw.procrustes.GPAResult", "sklearn_gsgw.WorkerDiedError",
            "sklearn_gsgw.cli.main"} <= set(names)
    assert "sklearn_gsgw.io.SUPPORTED_FORMATS" not in names
    assert "sklearn_gsgw.spectrum.spectrum_cache" not in names  # an instance
    assert len(names) == len(set(names))


def test_examples_section_is_found():
    assert _examples_section("Summary.\n\nExamples\n--------\n>>> 1 + 1\n2\n") == ">>> 1 + 1\n2"
    after = "Summary.\n\n    Examples\n    --------\n    >>> 1\n    1\n\n    Notes\n    -----\n"
    assert _examples_section(after).strip() == ">>> 1\n1"
    assert _examples_section("Summary.\n\nSee Also\n--------\nload_mesh : Reads.\n") is None
    assert _examples_section(None) is None


@pytest.mark.parametrize("name", _public_callables())
def test_public_name_has_examples(name):
    """The object's own docstring (not one it inherits) has an Examples section with an
    example; ``test_docstring_examples`` runs it."""
    obj = _resolve(name)
    section = _examples_section(obj.__doc__)
    assert section is not None, f"{name} has no Examples section in its docstring"
    assert _PROMPT.search(section), f"{name}: its Examples section has no '>>>' example"
    assert obj.__module__ in _modules_with_examples()
