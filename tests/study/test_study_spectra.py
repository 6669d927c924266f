"""The study's spectrum stage on its own (sklearn_gsgw.study.spectra, and the mesh check of
``gsgw describe``): the names its messages lead with, the hints that name the study's and
describe's own ways to repair (built from the problems a MeshCheckError carries, not from
the mesh layer's wording), and the smallest-angle column of the QC table at any scale."""

from __future__ import annotations

import numpy as np
import pytest

from sklearn_gsgw.datasets import make_icosphere
from sklearn_gsgw.mesh import MeshCheckError, MeshProblem, TriMesh, repair_hint, validate_mesh
from sklearn_gsgw.spectrum import ConnectedComponentsError
from sklearn_gsgw.study.console import described_check
from sklearn_gsgw.study.spectra import MeshTask, _named, spectrum_estimator, study_spectra
from tests.helpers.meshes import defective_icosphere

STUDY_FIX = ("repair it in the study (gsgw study --repair, run_study(on_invalid='repair')), "
             "or write a repaired copy (gsgw describe FILE --repair --out FIXED.vtk, or "
             "sklearn_gsgw.repair_mesh then sklearn_gsgw.io.save_mesh), or leave it out "
             "(gsgw study --on-error skip, on_error='skip')")
SITE = "(vertex 0 at (-0.525731, 0.850651, 0))"  # the bowtie's shared vertex
STUDY_OTHERS = "the others are fixed by gsgw study --repair (run_study(on_invalid='repair'))"


def _solve(*tasks, on_error="skip", on_invalid="raise"):
    lbo = spectrum_estimator(4, n_jobs=1, cache=None, verbose=0, on_invalid=on_invalid)
    return study_spectra(lbo, list(tasks), keep_all=False, on_error=on_error)


def _bowtie_with_duplicate():
    """Two spheres sharing a vertex (not repairable) and a duplicate triangle (repairable)."""
    V, F = defective_icosphere("non-manifold vertex")
    return V, np.vstack([F, F[:1]])


@pytest.mark.parametrize("item", [defective_icosphere("duplicate triangle"),
                                  TriMesh(*defective_icosphere("duplicate triangle"))],
                         ids=["pair", "unnamed TriMesh"])
def test_an_unnamed_mesh_is_named_by_its_row(item):
    _, _, errors = _solve(MeshTask(3, item, "row 3"), MeshTask(4, item, "row 4", mirror=True))
    assert errors == [f"row 3: 1 duplicate triangle; {STUDY_FIX}",
                      f"row 4 (mirrored): 1 duplicate triangle; {STUDY_FIX}"]
    with pytest.raises(ValueError) as info:
        _solve(MeshTask(3, item, "row 3"), on_error="fail")
    assert str(info.value) == f"row 3: 1 duplicate triangle; {STUDY_FIX}"
    spectra, facts, errors = _solve(MeshTask(3, item, "row 3"), on_invalid="repair")
    assert errors == [None] and spectra[0].name == "row 3"
    assert facts[0].repairs == "1 duplicate triangle removed"


def test_the_study_hint_names_the_study_routes_whatever_the_mesh_layer_says(monkeypatch):
    """The study's hint is built from the problems, so rewording the mesh layer's default
    hint (``on_invalid='repair'``) changes nothing in the study's messages."""
    monkeypatch.setitem(repair_hint.__kwdefaults__, "fix", "REWORDED FIX")
    monkeypatch.setitem(repair_hint.__kwdefaults__, "others", "REWORDED OTHERS")
    _, _, errors = _solve(MeshTask(0, defective_icosphere("duplicate triangle"), "row 0"),
                          MeshTask(1, _bowtie_with_duplicate(), "data/b.vtk"))
    assert errors[0] == f"row 0: 1 duplicate triangle; {STUDY_FIX}"
    assert errors[1].startswith("data/b.vtk: 1 duplicate triangle, 1 non-manifold vertex")
    assert errors[1].endswith(f"cannot be repaired automatically {SITE}; {STUDY_OTHERS}")
    assert "REWORDED" not in " ".join(errors)
    with pytest.raises(ValueError) as info:
        described_check(TriMesh(*defective_icosphere("duplicate triangle"), "a.vtk"),
                        repair=False)
    assert str(info.value) == ("a.vtk: 1 duplicate triangle; pass --repair to repair them "
                               "(and --out FIXED.vtk to write the repaired mesh)")
    with pytest.raises(ValueError) as info:
        described_check(TriMesh(*_bowtie_with_duplicate(), "b.vtk"), repair=False)
    assert str(info.value).endswith(f"cannot be repaired automatically {SITE}; "
                                    "--repair fixes the others")


def test_several_zero_eigenvalues_get_the_study_component_hint():
    error = ConnectedComponentsError(
        "a.vtk", "2 zero Laplace-Beltrami eigenvalues, so the mesh has 2 connected components",
        (MeshProblem("components", 2),))
    assert str(error).endswith("; pass on_invalid='repair' to keep the largest one")
    assert _named(error, "data/a.vtk") == (
        "data/a.vtk: 2 zero Laplace-Beltrami eigenvalues, so the mesh has 2 connected "
        "components; keep its largest component (gsgw study --repair, "
        "run_study(on_invalid='repair')), or leave it out (gsgw study --on-error skip, "
        "on_error='skip')")
    # an error after a repair keeps its own hint: the study has nothing to add
    after = MeshCheckError("a.vtk", "1 non-manifold vertex remain after repair", (),
                           "these cannot be repaired automatically")
    assert _named(after, "data/a.vtk") == ("data/a.vtk: 1 non-manifold vertex remain after "
                                           "repair; these cannot be repaired automatically")


@pytest.mark.parametrize("scale", [1e-100, 1.0, 1e100])
def test_the_qc_smallest_angle_does_not_depend_on_the_unit(scale):
    sphere = make_icosphere(2)
    expected = validate_mesh(sphere).min_angle  # 54.4 degrees
    _, facts, errors = _solve(MeshTask(0, (sphere.vertices * scale, sphere.faces), "row 0"),
                              on_error="fail")
    assert errors == [None]
    assert facts[0].min_angle == pytest.approx(expected, rel=1e-12)
    assert facts[0].area == pytest.approx(validate_mesh(sphere).surface_area * scale**2,
                                          rel=1e-12)
