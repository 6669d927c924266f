"""Sphinx configuration of the sklearn-gsgw documentation.

Build (offline; warnings are errors in CI)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

Nothing here fetches from the network: no intersphinx, the theme's assets are bundled.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent

# The package is importable from the checkout even when it is not pip-installed; the
# variable reaches the gallery's worker processes (the Dask example) too.
sys.path.insert(0, str(ROOT))
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
# Figures are drawn off-screen; one BLAS thread per process on shared CI machines.
os.environ.setdefault("MPLBACKEND", "Agg")
for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(variable, "1")

import sklearn_gsgw  # noqa: E402

# -- project -------------------------------------------------------------------------------

project = "sklearn-gsgw"
author = "sklearn-gsgw developers"
copyright = "sklearn-gsgw developers"  # noqa: A001
release = sklearn_gsgw.__version__
version = ".".join(release.split(".")[:2])

# -- extensions ----------------------------------------------------------------------------

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = [
    "_build",
    "**/.ipynb_checkpoints",
    # sphinx-gallery writes these; the plain copies of its inputs are not pages
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    "auto_examples/*.zip",
    "auto_examples/*.md5",
    "auto_examples/*.json",
    "sg_execution_times.rst",
]

# MyST: the Markdown pages keep their Markdown; $...$ / $$...$$ are LaTeX.
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# -- autodoc / autosummary / numpydoc ------------------------------------------------------

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"        # the numpydoc sections already give the types
autoclass_content = "class"
numpydoc_show_class_members = False   # the class template lists the methods instead
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()
# autosummary_context holds a function (the class template calls it): not cacheable
suppress_warnings = ["config.cache"]

# -- sphinx-gallery ------------------------------------------------------------------------

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",          # plot_*.py are executed at build time
    "ignore_pattern": r"__init__\.py",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "plot_gallery": "True",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "capture_repr": (),
    "show_memory": False,
    "min_reported_time": 0,
}

# -- HTML ----------------------------------------------------------------------------------

html_theme = "pydata_sphinx_theme"
html_title = f"sklearn-gsgw {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 8,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
html_show_sourcelink = False
# MathJax draws the formulas in the browser, from its CDN unless a local copy is named here
# (to read the built pages offline). The build itself never touches the network.
if os.environ.get("GSGW_DOCS_MATHJAX"):
    mathjax_path = os.environ["GSGW_DOCS_MATHJAX"]
html_static_path: list[str] = []

# -- the API reference must list every public name -----------------------------------------

#: Modules whose ``__all__`` the API reference (api.rst) documents.
PUBLIC_MODULES = (
    "sklearn_gsgw",
    "sklearn_gsgw.io",
    "sklearn_gsgw.mesh",
    "sklearn_gsgw.spectrum",
    "sklearn_gsgw.solvers",
    "sklearn_gsgw.descriptors",
    "sklearn_gsgw.descriptors.kernels",
    "sklearn_gsgw.stats",
    "sklearn_gsgw.datasets",
    "sklearn_gsgw.study",
    "sklearn_gsgw.study.plotting",
)


def _resolve(dotted: str):
    """The object named by ``package.module.attribute`` (the longest importable prefix)."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attribute in parts[cut:]:
            value = getattr(value, attribute)
        return value
    raise ImportError(dotted)


def _documented_objects() -> list:
    """The objects of the autosummary tables in api.rst (after each ``currentmodule``)."""
    objects, module = [], None
    for line in (DOCS / "api.rst").read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if stripped.startswith(".. currentmodule::"):
            module = stripped.split("::", 1)[1].strip()
        elif (module and line.startswith("   ") and stripped
              and not stripped.startswith((":", ".."))):
            name = stripped.lstrip("~")
            objects.append(_resolve(name if name.startswith("sklearn_gsgw.")
                                    else f"{module}.{name}"))
    return objects


def _check_api_reference(app):
    """Warn (an error under ``-W``) for each public name api.rst does not document."""
    from sphinx.util import logging

    logger = logging.getLogger(__name__)
    documented = {id(value) for value in _documented_objects()}
    for module_name in PUBLIC_MODULES:
        module = importlib.import_module(module_name)
        for name in getattr(module, "__all__", ()):
            value = getattr(module, name)
            if name.startswith("__") or inspect.ismodule(value):
                continue
            if id(value) not in documented:
                logger.warning("api.rst does not document %s.%s", module_name, name)


def _own_members(fullname: str, kind: str) -> list[str]:
    """Public methods (``kind="methods"``) or properties of a class defined in sklearn_gsgw,
    in definition order. scikit-learn's own methods are left out: their docstrings link
    into scikit-learn's documentation."""
    cls = _resolve(fullname)
    wanted = ((lambda m: isinstance(m, property)) if kind == "properties"
              else (lambda m: inspect.isfunction(m) or isinstance(m, classmethod)))
    names = []
    for klass in reversed(cls.__mro__):
        if not klass.__module__.startswith("sklearn_gsgw"):
            continue
        for name, member in vars(klass).items():
            if not name.startswith("_") and name not in names and wanted(member):
                names.append(name)
    return names


def _own_methods(fullname: str) -> list[str]:
    return _own_members(fullname, "methods")


def _own_properties(fullname: str) -> list[str]:
    return _own_members(fullname, "properties")


autosummary_context = {"own_methods": _own_methods, "own_properties": _own_properties}



# -- benchmarks/README.md, maintained next to the scripts, becomes the benchmarks page -----

BENCHMARKS_README = ROOT / "benchmarks" / "README.md"
_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)(\s+\"[^\"]*\")?\)")
_IMAGE_SUFFIXES = (".png", ".svg", ".jpg", ".jpeg", ".gif")


def _site_link(match) -> str:
    """A link of benchmarks/README.md as the site can hold it.

    Web links and anchors stay; images and other docs pages are re-pointed from
    benchmarks/ to docs/; links to scripts or result files (not pages of the site)
    become the file name in code, so that a new link in the README never breaks the build.
    """
    bang, text, target, _title = match.groups()
    if re.match(r"[a-z]+:", target) or target.startswith("#"):
        return match.group(0)
    path = (BENCHMARKS_README.parent / target.split("#")[0]).resolve()
    if bang:
        if path.is_file() and path.suffix.lower() in _IMAGE_SUFFIXES:
            return f"{bang}[{text}]({os.path.relpath(path, DOCS)})"
        return f"*(figure {text or target} not in this checkout)*"
    if path.suffix == ".md" and path.parent == DOCS and path.is_file():
        return f"[{text}]({path.name})"
    relative = os.path.relpath(path, ROOT) if path.is_relative_to(ROOT) else target
    return f"{text} (`{relative}`)" if text and text.strip("`") != relative else f"`{relative}`"


def _insert_benchmarks_readme(app, docname, source):
    if docname != "benchmarks":
        return
    if not BENCHMARKS_README.is_file():
        source[0] += "\nThe benchmark scripts live in `benchmarks/`; run each with `python`.\n"
        return
    text = _LINK.sub(_site_link, BENCHMARKS_README.read_text(encoding="utf-8"))
    # the page keeps its own title: a leading title of the README is dropped, and any
    # further top-level heading moves one level down
    text = re.sub(r"\A\s*# [^\n]*\n", "", text)
    if re.search(r"^# ", text, flags=re.MULTILINE):
        text = re.sub(r"^(#{1,5}) ", r"#\1 ", text, flags=re.MULTILINE)
    source[0] += ("\nFrom `benchmarks/README.md` (the scripts and their latest results; "
                  "rerun them with `python benchmarks/<script>.py`):\n\n" + text)


def setup(app):
    app.connect("builder-inited", _check_api_reference)
    app.connect("source-read", _insert_benchmarks_readme)
