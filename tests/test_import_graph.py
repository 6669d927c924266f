"""The package's import graph, read from the source: no cycle, no upward import, no
function-level import but of an optional dependency, every module in a declared layer,
and the graph in docs/architecture.md up to date. The layers and the graph reader are
ci/module_graph.py's; the tool itself is tested here on a small package written for it.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SCRIPT = REPO_ROOT / "ci" / "module_graph.py"

#: Optional dependencies that a core dependency imports by itself when they are installed
#: (joblib's process executor imports psutil), so their presence says nothing about us.
IMPORTED_BY_CORE_DEPENDENCIES = frozenset({"psutil"})

#: Optional packages that must never load with the package, whether pyproject names them
#: or not (the extras of pyproject.toml are added to these).
NEVER_IMPORTED = frozenset({"meshio", "trimesh", "pyvista", "vtk", "dask", "distributed",
                            "skbio", "plotly", "mne", "pyfmaps", "lapy", "potpourri3d",
                            "robust_laplacian", "hypothesis", "pytest", "sphinx"})


def _load_tool():
    spec = importlib.util.spec_from_file_location("module_graph", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tool():
    return _load_tool()


@pytest.fixture(scope="module")
def graph(tool):
    return tool.ImportGraph()


def _listing(lines) -> str:
    return "\n".join(f"  {line}" for line in lines)


# ------------------------------------------------------------------------ the package


def test_no_import_cycles(graph):
    found = [graph.describe_cycle(cycle) for cycle in graph.cycles()]
    assert not found, f"{len(found)} import cycle(s):\n{_listing(found)}"


def test_no_upward_imports(graph):
    upward = [f"{graph.where(imp)}: {imp.source} ({graph.layer_of(imp.source)}) imports "
              f"{imp.target} ({graph.layer_of(imp.target)})" for imp in graph.upward_imports()]
    assert not upward, (f"{len(upward)} import(s) up the layers of ci/module_graph.py:\n"
                        f"{_listing(upward)}")


def test_function_level_imports_are_optional_dependencies_only(tool, graph):
    lazy = [f"{graph.where(imp)}: {imp.source} imports {imp.target}"
            for imp in graph.lazy_imports(tool.optional_dependencies())]
    assert not lazy, (f"{len(lazy)} function-level import(s) of a package module or of a "
                      f"required dependency; import them at the top:\n{_listing(lazy)}")


def test_every_module_is_in_a_declared_layer(graph):
    missing = graph.undeclared_modules()
    assert not missing, ("modules in no layer; add their unit to LAYERS in "
                         f"ci/module_graph.py:\n{_listing(missing)}")


def test_the_graph_in_the_architecture_page_is_current(tool, graph):
    assert tool.architecture_is_current(graph), (
        "docs/architecture.md: the module graph is out of date; regenerate it with "
        "python ci/module_graph.py --write")


#: Imports of another unit's private module that are known and not yet moved: the study's
#: bone and side names come from the cohort generator's table of names.
KNOWN_PRIVATE_IMPORTS = frozenset({
    ("sklearn_gsgw.study.names", "sklearn_gsgw.datasets._names"),
    ("sklearn_gsgw.study.table_checks", "sklearn_gsgw.datasets._names"),
})


def _private(module: str) -> bool:
    """A module private to its subpackage: below the package's top level, with a part
    that starts with one underscore (``sklearn_gsgw.mesh._geometry``)."""
    return any(part.startswith("_") and not part.startswith("__")
               for part in module.split(".")[2:])


def test_private_modules_are_imported_only_inside_their_unit(graph):
    """What several units share lives in a public module of the lowest of them (the
    surface geometry in ``mesh.geometry``), not in another unit's private module."""
    found = {(imp.source, imp.target): graph.where(imp) for imp in graph.imports
             if imp.internal and _private(imp.target)
             and graph.unit_of(imp.source) != graph.unit_of(imp.target)}
    new = [f"{where}: {source} imports {target}"
           for (source, target), where in sorted(found.items())
           if (source, target) not in KNOWN_PRIVATE_IMPORTS]
    assert not new, (f"{len(new)} import(s) of another unit's private module; import a "
                     f"public module, or make the shared code one:\n{_listing(new)}")


def test_the_statistics_need_nothing_of_the_correspondence(graph):
    """The vertex-wise statistics take corresponding points, however they were found: the
    geometry they need (areas, normals of the mean shape) is the mesh layer's."""
    used = [f"{graph.where(imp)}: {source} runs {target}"
            for source, targets in graph.edges.items() if graph.unit_of(source) == "stats"
            for target, imp in targets.items() if graph.unit_of(target) == "correspondence"]
    assert not used, f"the statistics import the correspondence:\n{_listing(used)}"


def test_the_layers_name_each_unit_once(tool):
    units = [unit for _, layer in tool.LAYERS for unit in layer]
    assert len(units) == len(set(units))


def test_the_optional_dependencies_come_from_pyproject(tool):
    optional = tool.optional_dependencies()
    assert {"meshio", "trimesh", "dask", "distributed", "skbio", "cholespy"} <= optional
    # the required dependencies are not optional, wherever else they are listed
    assert not {"numpy", "scipy", "sklearn", "igl", "joblib", "pandas"} & optional


def _modules_loaded(code: str) -> set[str]:
    """Top-level names in sys.modules after ``code`` runs in a fresh interpreter."""
    script = (code + "\nimport json, sys\n"
              "print(json.dumps(sorted({name.split('.')[0] for name in sys.modules})))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(REPO_ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    completed = subprocess.run([sys.executable, "-c", script], cwd=REPO_ROOT, env=env,
                               capture_output=True, text=True, timeout=300, check=True)
    return set(json.loads(completed.stdout.strip().splitlines()[-1]))


def test_importing_the_package_loads_no_optional_dependency(tool):
    optional = (tool.optional_dependencies() | NEVER_IMPORTED) - {"cholespy"}
    loaded = _modules_loaded("import sklearn_gsgw")
    assert "sklearn_gsgw" in loaded
    found = sorted(loaded & optional)
    assert not found, f"import sklearn_gsgw loaded {found}"


def test_importing_every_module_loads_no_optional_dependency(tool, graph):
    """All modules, so also every name of the facade: an optional dependency loads only in
    the function that needs it (cholespy, a core dependency where it has wheels, aside)."""
    optional = ((tool.optional_dependencies() | NEVER_IMPORTED)
                - {"cholespy"} - IMPORTED_BY_CORE_DEPENDENCIES)
    modules = [m for m in graph.modules if not m.endswith("__main__")]
    loaded = _modules_loaded("import importlib\n" + "\n".join(
        f"importlib.import_module({m!r})" for m in modules))
    assert {"numpy", "sklearn", "igl"} <= loaded
    found = sorted(loaded & optional)
    assert not found, f"importing the modules of the package loaded {found}"


# ------------------------------------------------------------- the tool, on a toy package


def _toy_package(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / "toy" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return root


TOY_LAYERS = (("low", ("base",)), ("middle", ("geometry",)), ("high", ("app",)), ("top", ("",)))


def test_the_tool_resolves_relative_imports_and_finds_a_lazy_cycle(tool, tmp_path):
    root = _toy_package(tmp_path, {
        "__init__.py": '_EXPORTS = {"Shape": "geometry"}\n',
        "base.py": "import os\n",
        "geometry/__init__.py": "from .shape import Shape\nfrom .. import base\n",
        "geometry/shape.py": """\
            from ..base import os as _os

            def reader():
                from ..app import run
                return run
            """,
        "app.py": "from .geometry.shape import Shape\n",
    })
    graph = tool.ImportGraph(root, "toy", TOY_LAYERS)
    assert set(graph.edges["toy.geometry"]) == {"toy.geometry.shape", "toy.base"}
    # importing toy.geometry.shape runs the package toy.geometry first
    assert set(graph.edges["toy.app"]) == {"toy.geometry", "toy.geometry.shape"}
    assert set(graph.edges["toy"]) == {"toy.geometry"}  # the facade's lazy export
    # one cycle per strongly connected component, the shortest through its first module
    assert graph.cycles() == [["toy.app", "toy.geometry.shape", "toy.app"]]
    assert graph.describe_cycle(graph.cycles()[0]) == (
        "toy.app -> toy.geometry.shape (toy/app.py:1) -> toy.app "
        "(toy/geometry/shape.py:4, in a function)")
    upward = graph.upward_imports()
    assert [(imp.source, imp.target, imp.line) for imp in upward] == [
        ("toy.geometry.shape", "toy.app", 4)]
    lazy = graph.lazy_imports(frozenset())
    assert [(imp.source, imp.target) for imp in lazy] == [("toy.geometry.shape", "toy.app")]
    assert graph.undeclared_modules() == []
    assert len(graph.offences(frozenset())) == 3


def test_the_tool_allows_lazy_optional_imports_and_reports_undeclared_modules(tool, tmp_path):
    root = _toy_package(tmp_path, {
        "__init__.py": "",
        "base.py": """\
            import numpy as np

            def load(path):
                import meshio
                import scipy.sparse
                return meshio, scipy.sparse, np
            """,
        "extra.py": "from . import base\n",
    })
    graph = tool.ImportGraph(root, "toy", TOY_LAYERS)
    assert graph.cycles() == [] and graph.upward_imports() == []
    lazy = graph.lazy_imports(frozenset({"meshio"}))
    assert [(imp.target, imp.line) for imp in lazy] == [("scipy", 5)]
    assert graph.undeclared_modules() == ["toy.extra"]
    assert "add 'extra' to LAYERS" in graph.offences(frozenset({"meshio"}))[-1]


def test_the_drawn_graph_follows_the_layers(tool, tmp_path):
    root = _toy_package(tmp_path, {
        "__init__.py": '_EXPORTS = {"run": "app"}\n',
        "base.py": "",
        "geometry.py": "from . import base\n",
        "app.py": "from .geometry import base\nfrom . import geometry\n",
    })
    text = tool.ImportGraph(root, "toy", TOY_LAYERS).graph_text(detailed=())
    rows = [line.split() for line in text.splitlines()[2:]]
    assert rows == [["low", "base", "-"], ["middle", "geometry", "base"],
                    ["high", "app", "geometry"], ["top", "toy", "app*"]]
