"""Every module of this folder runs its studies with one BLAS thread; a small cohort of
right hamates shared by the checks of a new user's first study."""

import pytest

from sklearn_gsgw.datasets import make_carpal_cohort
from tests.helpers.meshes import ellipsoid_bone, turned_capitate


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread_per_module(one_blas_thread):
    """The root conftest's ``one_blas_thread``, for every module here."""


@pytest.fixture(scope="module")
def right_hamates():
    """6 right hamates (3 F, 3 M) of 302 vertices, with the cohort's default sex effects."""
    table = make_carpal_cohort(n_female=3, n_male=3, n_vertices=302, bones=["ham"])
    return table[table["side"] == "R"].reset_index(drop=True)


@pytest.fixture(scope="module")
def bone():
    """An ellipsoid bone of the map-figure and projection tests."""
    return ellipsoid_bone()


@pytest.fixture(scope="module")
def capitate():
    """A synthetic capitate turned out of its principal frame."""
    return turned_capitate()
