"""ci/min_versions.py: the pins it installs are the floors pyproject.toml declares, the
test extra goes beside them but for what cannot, and the tests not marked slow run there.

The check itself (a fresh virtual environment with those pins, the pipeline smoke test and
the fast part of this suite) runs from .ci/run; here only its reading of the requirements
is tested.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "ci" / "min_versions.py"


@pytest.fixture(scope="module")
def min_versions():
    spec = importlib.util.spec_from_file_location("min_versions", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_core_dependency_is_pinned_to_its_floor(min_versions):
    dependencies = min_versions.declared_dependencies()
    pins = min_versions.minimum_pins(dependencies)
    assert len(pins) == len(dependencies)
    by_name = dict(pin.split(";")[0].strip().split("==") for pin in pins)
    # the floors that the code needs (issue #13, item 1)
    assert by_name["scikit-learn"] == "1.6"  # validate_data, __sklearn_tags__
    assert by_name["pandas"] == "2.1"  # DataFrame.map
    assert by_name["numpy"] == "1.25"  # numpy.exceptions
    assert by_name["cholespy"] == "2.0"  # the CHOLMOD backend, where wheels exist
    assert by_name["pillow"] == "9.3"  # the WebP figures of report.html


def test_pins_keep_extras_and_markers_and_refuse_a_missing_floor(min_versions):
    pins = min_versions.minimum_pins(
        ["cholespy>=2.0", "dask[distributed] >= 2023.1", "tomli>=2; python_version < '3.11'",
         "scipy>=1.10,<2"])
    assert pins == ["cholespy==2.0", "dask[distributed]==2023.1",
                    "tomli==2; python_version < '3.11'", "scipy==1.10"]
    for bad in ("numpy", "numpy<3", "numpy==1.25"):
        with pytest.raises(ValueError, match="must declare exactly one floor"):
            min_versions.minimum_pins([bad])


def test_the_test_extra_goes_beside_the_floors_but_what_cannot(min_versions):
    requirements = min_versions.floor_test_requirements()
    names = [min_versions.requirement_name(r) for r in requirements]
    assert "pytest" in names and "hypothesis" in names
    assert "scikit-bio" not in names  # 0.7.4 and later need numpy>=2.0, the floor is 1.25
    assert set(min_versions.NOT_BESIDE_THE_FLOORS) == {"scikit-bio"}


def test_a_stale_entry_of_the_left_out_list_is_an_error(min_versions, tmp_path):
    pyproject = tmp_path / "pyproject.toml"
    pyproject.write_text('[project]\nname = "x"\ndependencies = ["numpy>=1.25"]\n'
                         '[project.optional-dependencies]\n'
                         'test = ["pytest>=7.4", "Scikit_Bio>=1"]\n')
    assert min_versions.floor_test_requirements(pyproject) == ["pytest>=7.4"]
    pyproject.write_text(pyproject.read_text().replace(', "Scikit_Bio>=1"', ""))
    with pytest.raises(ValueError, match=r"NOT_BESIDE_THE_FLOORS names \['scikit-bio'\]"):
        min_versions.floor_test_requirements(pyproject)


def test_the_floor_environment_runs_the_tests_not_marked_slow(min_versions):
    args = min_versions.FLOOR_TEST_ARGS
    assert args[args.index("-m") + 1] == "not slow" and args[-1] == "tests"
