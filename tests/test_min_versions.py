"""ci/min_versions.py: the pins it installs are the floors pyproject.toml declares.

The check itself (a fresh virtual environment with those pins and the pipeline smoke
test) runs from .ci/run; here only its reading of the requirements is tested.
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


def test_pins_keep_extras_and_markers_and_refuse_a_missing_floor(min_versions):
    pins = min_versions.minimum_pins(
        ["cholespy>=2.0", "dask[distributed] >= 2023.1", "tomli>=2; python_version < '3.11'",
         "scipy>=1.10,<2"])
    assert pins == ["cholespy==2.0", "dask[distributed]==2023.1",
                    "tomli==2; python_version < '3.11'", "scipy==1.10"]
    for bad in ("numpy", "numpy<3", "numpy==1.25"):
        with pytest.raises(ValueError, match="must declare exactly one floor"):
            min_versions.minimum_pins([bad])
