"""Shared fixtures: small analytic meshes, and the real bone meshes of ../shared when present."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sklearn_gsgw.datasets import make_icosphere

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_MESHES = Path(
    os.environ.get("SKLEARN_GSGW_SHARED_MESHES", REPO_ROOT.parent / "shared" / "data" / "meshes")
)

# name -> (vertices, triangles), as documented in ../shared/data/README.md
REAL_MESHES = {
    "ControlSample1_R_Capitate_Mesh.vtk": (19856, 39708),
    "ControlSample1_R_Lunate_Mesh.vtk": (9988, 19972),
    "ControlSample1_R_Pisiform_Mesh.vtk": (6855, 13706),
    "ControlSample1_R_Scaphoid_Mesh.vtk": (15642, 31280),
    "ControlSample1_R_Ulna_Mesh.vtk": (19230, 38306),
    "14819_cap_R.iv": (11878, 23752),
}


def shared_mesh_path(name: str) -> Path:
    """Path of a real mesh in ../shared/data/meshes; skips the test when it is absent."""
    path = SHARED_MESHES / name
    if not path.is_file():
        pytest.skip(f"shared data not available: {path}")
    return path


@pytest.fixture(params=sorted(REAL_MESHES))
def real_mesh_path(request):
    """Each real bone mesh file in turn (skipped when ../shared is absent)."""
    return shared_mesh_path(request.param)


@pytest.fixture(scope="session")
def sphere2562():
    """Unit icosphere with 2,562 vertices."""
    return make_icosphere(4)


@pytest.fixture(scope="session")
def sphere642():
    """Unit icosphere with 642 vertices."""
    return make_icosphere(3)


@pytest.fixture(autouse=True)
def _empty_spectrum_cache():
    """Each test starts and ends with an empty in-memory spectrum cache, so that solve
    counts and timings of one test do not depend on the tests before it."""
    from sklearn_gsgw import spectrum_cache

    spectrum_cache.clear()
    yield
    spectrum_cache.clear()
