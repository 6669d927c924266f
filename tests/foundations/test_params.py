"""The estimators' parameter constraints (``sklearn_gsgw._params``), on public APIs only."""

from __future__ import annotations

import ast
import importlib
import inspect
import math
import os
import warnings
from numbers import Integral, Real
from pathlib import Path

import numpy as np
import pytest
import sklearn
from sklearn.base import BaseEstimator, clone

import sklearn_gsgw
from sklearn_gsgw._params import (
    HasMethods,
    Interval,
    InvalidParameterError,
    Options,
    check_params,
)
from sklearn_gsgw.correspondence import BoneCorrespondence
from sklearn_gsgw.datasets import make_icosphere
from sklearn_gsgw.descriptors import GSGWTransformer
from sklearn_gsgw.shape_model import ShapeModel
from sklearn_gsgw.spectrum import LBOSpectrum
from sklearn_gsgw.stats import DispersionTest, GroupShapeTest, RankCappedPCA, VertexwiseGroupTest


def _public_estimators() -> list:
    """A default instance of every public estimator class of the package."""
    found = {}
    for name in ("sklearn_gsgw", "sklearn_gsgw.descriptors", "sklearn_gsgw.stats",
                 "sklearn_gsgw.correspondence", "sklearn_gsgw.shape_model"):
        module = importlib.import_module(name)
        for attribute in module.__all__:
            value = getattr(module, attribute)
            if (inspect.isclass(value) and issubclass(value, BaseEstimator)
                    and not inspect.isabstract(value)):
                found[value.__name__] = value
    return [found[name]() for name in sorted(found)]


ESTIMATORS = _public_estimators()


def test_the_estimators_are_found():
    names = {type(e).__name__ for e in ESTIMATORS}
    assert {"LBOSpectrum", "GSGWTransformer", "ShapeDNA", "GroupShapeTest",
            "RankCappedPCA", "DispersionTest", "BoneCorrespondence", "ShapeModel",
            "VertexwiseGroupTest"} <= names and len(names) == 14


class _Nothing:
    """A value that no declared constraint accepts (not None, not callable, no methods)."""

    def __repr__(self):
        return "<nothing>"


@pytest.fixture(scope="module")
def spectra():
    sphere = make_icosphere(2)
    return LBOSpectrum(n_eigs=31, cache=False).fit_transform([sphere, sphere])


def _fit(estimator, spectra):
    """Call the estimator's ``fit`` with a small input of its kind."""
    if isinstance(estimator, (GroupShapeTest, DispersionTest)):
        return estimator.fit(np.random.default_rng(0).standard_normal((6, 2)), [0, 0, 0, 1, 1, 1])
    if isinstance(estimator, RankCappedPCA):
        return estimator.fit(np.eye(3))
    if isinstance(estimator, LBOSpectrum):
        return estimator.fit(None)
    sphere = make_icosphere(1)
    shapes = sphere.vertices * np.linspace(0.9, 1.1, 6)[:, None, None]
    shapes = shapes + 0.01 * np.random.default_rng(0).standard_normal(shapes.shape)
    if isinstance(estimator, BoneCorrespondence):
        return estimator.fit([sphere.with_vertices(v) for v in shapes[:2]])
    if isinstance(estimator, ShapeModel):
        return estimator.fit(shapes)
    if isinstance(estimator, VertexwiseGroupTest):
        with warnings.catch_warnings():  # 3 vs 3 cannot reach alpha, which is not the point
            warnings.filterwarnings("ignore", "VertexwiseGroupTest: the smallest attainable p")
            return estimator.fit(shapes, [0, 0, 0, 1, 1, 1], template=sphere)
    return estimator.fit(spectra)


@pytest.mark.parametrize("kind,left,right,closed,inside,outside", [
    (Integral, 1, None, "left", [1, 2, np.int64(10**9)], [0, -3, 1.0, True, np.float64(2)]),
    (Integral, 0, 4, "both", [0, 4], [-1, 5]),
    (Real, 0, None, "neither", [1e-300, 2, np.float32(0.5)], [0, 0.0, -1e-9, math.nan, False]),
    (Real, 1, 2, "right", [2, 1.5], [1, 2.0001]),
    (Real, None, 0, "neither", [-math.inf, -1], [0, math.nan]),
])
def test_interval_bounds_kinds_and_nan(kind, left, right, closed, inside, outside):
    interval = Interval(kind, left, right, closed=closed)
    assert all(interval.is_satisfied_by(v) for v in inside)
    assert not any(interval.is_satisfied_by(v) for v in outside)


def test_interval_describes_itself_as_in_a_message():
    assert str(Interval(Integral, 1, None, closed="left")) == "an int in the range [1, inf)"
    assert str(Interval(Real, 0, 1, closed="neither")) == "a float in the range (0, 1)"
    assert str(Interval(Real, None, 2, closed="both")) == "a float in the range (-inf, 2]"
    assert str(Interval(Real, 0.5, 2**32, closed="both")) == (
        "a float in the range [0.5, 4294967296]")
    with pytest.raises(ValueError, match="closed"):
        Interval(Real, 0, 1, closed="open")
    with pytest.raises(ValueError, match="kind"):
        Interval(float, 0, 1, closed="both")


def test_options_methods_and_named_constraints():
    options = Options({"seed", "normalized"})
    assert options.is_satisfied_by("seed") and options.is_satisfied_by(np.str_("normalized"))
    assert not options.is_satisfied_by("Seed") and not options.is_satisfied_by(["seed"])
    assert str(options) == "one of {'normalized', 'seed'}"
    has = HasMethods(["fit", "transform"])
    assert has.is_satisfied_by(LBOSpectrum()) and not has.is_satisfied_by(_Nothing())
    assert not HasMethods("cache").is_satisfied_by("a/path")
    assert str(has) == "an object with the methods 'fit' and 'transform'"

    class Flags(sklearn.base.BaseEstimator):
        _constraints = {"flag": ["boolean"], "verbose": ["verbose"], "grid": ["array-like", None],
                        "seed": ["random_state"], "metric": [str, callable],
                        "path": [None, str, os.PathLike]}

        def __init__(self, *, flag=True, verbose=0, grid=None, seed=None, metric="euclidean",
                     path=None):
            self.flag, self.verbose, self.grid, self.seed = flag, verbose, grid, seed
            self.metric, self.path = metric, path

    accepted = {"flag": [False, np.bool_(True)], "verbose": [0, 3, True],
                "grid": [None, [1, 2], (0.5,), np.arange(3)],
                "seed": [None, 0, 2**32 - 1, np.random.RandomState(0)],
                "metric": ["cosine", len], "path": [None, "a/b", Path("a")]}
    refused = {"flag": [1, 0, "yes"], "verbose": [-1, 1.5], "grid": ["abc", 3.0, np.float64(1)],
               "seed": [-1, 2**32, 1.5, np.random.default_rng(0)], "metric": [3],
               "path": [3]}
    for name, values in accepted.items():
        for value in values:
            check_params(Flags(**{name: value}))
    for name, values in refused.items():
        for value in values:
            with pytest.raises(InvalidParameterError, match=f"The '{name}' parameter of Flags"):
                check_params(Flags(**{name: value}))


def test_the_message_names_parameter_class_choices_and_value():
    with pytest.raises(InvalidParameterError) as info:
        check_params(LBOSpectrum(mass="lumped"))
    assert str(info.value) == ("The 'mass' parameter of LBOSpectrum must be one of "
                               "{'barycentric', 'voronoi'}. Got 'lumped' instead.")
    with pytest.raises(InvalidParameterError) as info:
        check_params(GSGWTransformer(n_eigs=0))
    assert str(info.value) == ("The 'n_eigs' parameter of GSGWTransformer must be an int in "
                               "the range [1, inf) or None. Got 0 instead.")
    assert isinstance(info.value, ValueError) and isinstance(info.value, TypeError)


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=lambda e: type(e).__name__)
def test_every_parameter_has_constraints_and_every_constraint_a_parameter(estimator):
    assert set(type(estimator)._constraints) == set(estimator.get_params(deep=False))


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=lambda e: type(e).__name__)
def test_fit_refuses_each_invalid_parameter(estimator, spectra):
    _fit(clone(estimator), spectra)  # the defaults are valid
    for name in estimator.get_params(deep=False):
        bad = clone(estimator).set_params(**{name: _Nothing()})
        if object in type(estimator)._constraints[name]:
            # any object may be a mesh (BoneCorrespondence's template): the reader refuses
            # it, naming the parameter once
            with pytest.raises(ValueError, match=f"^{name}: cannot interpret an object"):
                _fit(bad, spectra)
            continue
        with pytest.raises(InvalidParameterError, match=f"The '{name}' parameter of "
                                                        f"{type(estimator).__name__} must be"):
            _fit(bad, spectra)


def test_skip_parameter_validation_is_honoured():
    with sklearn.config_context(skip_parameter_validation=True):
        check_params(LBOSpectrum(mass="lumped"))  # not checked
    with pytest.raises(InvalidParameterError):
        check_params(LBOSpectrum(mass="lumped"))


def _private_imports(source: str) -> list[int]:
    """Lines of ``source`` that import a private module or name of another package."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            dotted = node.module.split(".") + [alias.name for alias in node.names]
        elif isinstance(node, ast.Import):
            dotted = [part for alias in node.names for part in alias.name.split(".")]
        else:
            continue
        if dotted[0] != "sklearn_gsgw" and any(
                part.startswith("_") and not part.startswith("__") for part in dotted):
            lines.append(node.lineno)
    return lines


def test_private_imports_are_recognized():
    # parsed, never imported: the names only have to look like imports
    source = ("from sklearn.utils._param_validation import Interval\n"
              "from sklearn.base import BaseEstimator, _fit_context\n"
              "import numpy.linalg._umath_linalg\n"
              "from sklearn.base import clone\n"
              "from .._params import check_params\n"
              "from sklearn_gsgw._cache import cached\n"
              "from __future__ import annotations\n")
    assert _private_imports(source) == [1, 2, 3]


def test_the_package_imports_nothing_private_from_its_dependencies():
    root = Path(sklearn_gsgw.__file__).parent
    private = [f"{path.relative_to(root)}:{line}" for path in sorted(root.rglob("*.py"))
               for line in _private_imports(path.read_text(encoding="utf-8"))]
    assert not private, f"private imports from other packages: {private}"
