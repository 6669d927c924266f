"""LBOSpectrum and compute_spectrum: analytic truth, invariances, real meshes, caching, sklearn."""

from __future__ import annotations

import errno
import pickle
import pickletools
import warnings
from pathlib import Path

import numpy as np
import pytest
from joblib import Memory
from sklearn.base import clone
from sklearn.exceptions import InconsistentVersionWarning
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import FunctionTransformer

import sklearn_gsgw.spectrum.job as spectrum_job
from sklearn_gsgw import solvers, spectrum
from sklearn_gsgw._params import InvalidParameterError
from sklearn_gsgw.datasets import make_icosphere, make_sphere
from sklearn_gsgw.io import load_mesh
from sklearn_gsgw.mesh import TriMesh
from sklearn_gsgw.spectrum import (
    LBOSpectrum,
    Spectrum,
    SpectrumSummary,
    compute_spectrum,
    laplace_beltrami_operators,
)
from tests.helpers.shared_data import shared_mesh_path


def sphere_eigenvalues(k):
    """Analytic unit-sphere spectrum: l(l+1) with multiplicity 2l+1."""
    l = np.repeat(np.arange(int(np.sqrt(k)) + 2), 2 * np.arange(int(np.sqrt(k)) + 2) + 1)[:k]
    return (l * (l + 1)).astype(float)


def bumpy_sphere(subdivisions=3, seed=0, name="bumpy"):
    sphere = make_icosphere(subdivisions)
    radius = 1.0 + 0.05 * np.random.default_rng(seed).standard_normal(sphere.n_vertices)
    return TriMesh(sphere.vertices * radius[:, None], sphere.faces, name)


def eigenvalues_of(spectra):
    return np.array([s.eigenvalues for s in spectra])


def assert_verified(spec: Spectrum, *, mass="voronoi", laplacian="cotan", n_eigs=31):
    """Recompute the operators independently and check the acceptance thresholds."""
    W, a = laplace_beltrami_operators(spec.mesh, mass=mass, laplacian=laplacian)
    np.testing.assert_allclose(spec.vertex_areas * a.sum() / spec.vertex_areas.sum(), a,
                               rtol=1e-12)
    a = spec.vertex_areas
    assert spec.n_eigs == n_eigs
    assert np.all(np.diff(spec.eigenvalues) >= 0) and spec.eigenvalues.min() >= 0
    residuals = solvers.residual_norms(W, a, spec.eigenvalues, spec.eigenvectors)
    assert residuals.max() <= 1e-6
    assert solvers.a_orthonormality_error(a, spec.eigenvectors) <= 1e-8


# --------------------------------------------------------------------------- analytic truth


@pytest.mark.parametrize(("subdivisions", "bound"), [(4, 0.012), (5, 0.003)])
def test_unit_sphere_spectrum(subdivisions, bound):
    spec = LBOSpectrum().transform([make_icosphere(subdivisions)])[0]
    exact = sphere_eigenvalues(31)
    relative_error = np.abs(spec.eigenvalues[1:] - exact[1:]) / exact[1:]
    assert relative_error.max() <= bound
    assert spec.eigenvalues[0] == 0.0
    assert abs(spec.total_area - 4 * np.pi) < 0.01 * 4 * np.pi
    assert_verified(spec)


def test_eigenvectors_are_a_orthonormal_not_euclidean(sphere642):
    spec = compute_spectrum(sphere642, 10)
    gram = spec.eigenvectors.T @ (spec.vertex_areas[:, None] * spec.eigenvectors)
    np.testing.assert_allclose(gram, np.eye(10), atol=1e-10)
    euclidean = spec.eigenvectors.T @ spec.eigenvectors
    # the constant eigenvector 1/sqrt(A) has Euclidean squared norm m / A (about 51), not 1
    assert euclidean[0, 0] == pytest.approx(spec.n_vertices / spec.total_area, rel=1e-10)
    assert np.abs(euclidean - np.eye(10)).max() > 1.0
    # the first eigenvector is the constant 1/sqrt(area)
    np.testing.assert_allclose(spec.eigenvectors[:, 0], 1 / np.sqrt(spec.total_area), rtol=1e-10)


def test_sign_convention_w_is_positive_semidefinite(sphere642):
    W, a = laplace_beltrami_operators(sphere642)
    assert np.all(W.diagonal() > 0)
    np.testing.assert_allclose(W @ np.ones(W.shape[0]), 0, atol=1e-12)
    assert abs(W - W.T).max() == 0
    # positive semi-definite with a one-dimensional kernel (the constants: one component)
    spectrum_of_w = np.linalg.eigvalsh(W.toarray())
    assert spectrum_of_w[0] >= -1e-12 * spectrum_of_w[-1]
    assert abs(spectrum_of_w[0]) <= 1e-12 * spectrum_of_w[-1]
    assert spectrum_of_w[1] > 1e-6 * spectrum_of_w[-1]


# --------------------------------------------------------------------------- invariances


def random_rigid_motion(vertices, seed=0):
    rng = np.random.default_rng(seed)
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return vertices @ q.T + rng.standard_normal(3) * 10


def test_rigid_motion_invariance():
    mesh = bumpy_sphere(4)
    moved = mesh.with_vertices(random_rigid_motion(mesh.vertices))
    before, after = LBOSpectrum().transform([mesh, moved])
    np.testing.assert_allclose(after.eigenvalues[1:], before.eigenvalues[1:], rtol=1e-10)


@pytest.mark.parametrize("scale", [0.1, 3.0])
def test_uniform_scaling(scale):
    mesh = bumpy_sphere()
    scaled = mesh.with_vertices(mesh.vertices * scale)
    base, big = LBOSpectrum().transform([mesh, scaled])
    np.testing.assert_allclose(big.eigenvalues[1:], base.eigenvalues[1:] / scale**2, rtol=1e-9)
    base_n, big_n = LBOSpectrum(normalize_area=True).transform([mesh, scaled])
    np.testing.assert_allclose(big_n.eigenvalues[1:], base_n.eigenvalues[1:], rtol=1e-9)
    np.testing.assert_allclose(
        base_n.eigenvalues[1:], base.eigenvalues[1:] * base.total_area, rtol=1e-9
    )
    for spec in (base_n, big_n):
        assert spec.total_area == pytest.approx(1.0, rel=1e-12)
        W, a = laplace_beltrami_operators(spec.mesh)
        assert a.sum() == pytest.approx(1.0, rel=1e-12)  # the returned mesh is the scaled one


# --------------------------------------------------------------------------- options


def test_barycentric_mass_and_intrinsic_delaunay_on_the_sphere():
    mesh = make_icosphere(4)
    exact = sphere_eigenvalues(31)
    cotan, bary, idt = (
        LBOSpectrum(**p).transform([mesh])[0]
        for p in ({}, {"mass": "barycentric"}, {"laplacian": "intrinsic_delaunay"})
    )
    assert_verified(bary, mass="barycentric")
    assert_verified(idt, laplacian="intrinsic_delaunay")
    assert np.max(np.abs(bary.eigenvalues[1:] - exact[1:]) / exact[1:]) < 0.02
    assert np.max(np.abs(bary.eigenvalues - cotan.eigenvalues)) > 1e-6  # a different operator
    # an icosphere is already (intrinsically) Delaunay: the same operator up to round-off
    np.testing.assert_allclose(idt.eigenvalues[1:], cotan.eigenvalues[1:], rtol=1e-8)


@pytest.mark.shared_data
def test_real_mesh_gives_31_verified_pairs(real_mesh_path):
    spec = LBOSpectrum().transform([real_mesh_path])[0]
    assert spec.name == real_mesh_path.name
    assert spec.n_vertices == load_mesh(real_mesh_path).n_vertices
    assert_verified(spec)
    assert spec.eigenvalues[1] > 0  # one component


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["14819_cap_R.iv", "ControlSample1_R_Ulna_Mesh.vtk"])
def test_needle_and_open_meshes_with_intrinsic_delaunay(shared_mesh_path_factory, name):
    path = shared_mesh_path_factory(name)
    cotan, idt = (LBOSpectrum(laplacian=lap).transform([path])[0]
                  for lap in ("cotan", "intrinsic_delaunay"))
    assert_verified(idt, laplacian="intrinsic_delaunay")
    # the same surface: the two discretizations agree on the low spectrum to a few percent
    np.testing.assert_allclose(idt.eigenvalues[1:10], cotan.eigenvalues[1:10], rtol=0.05)


@pytest.fixture
def shared_mesh_path_factory():
    return shared_mesh_path


# --------------------------------------------------------------------------- components


def two_spheres():
    a, b = make_icosphere(3), make_icosphere(2)
    vertices = np.vstack([a.vertices, b.vertices + [5.0, 0, 0]])
    faces = np.vstack([a.faces, b.faces + a.n_vertices])
    return TriMesh(vertices, faces, "twins")


def test_several_components_raise():
    with pytest.raises(ValueError, match="^twins: 2 zero Laplace-Beltrami eigenvalues"):
        compute_spectrum(two_spheres(), 8)
    with pytest.raises(ValueError, match="^twins"):
        LBOSpectrum(n_eigs=8).transform([two_spheres()])


def test_several_components_only_warn_with_repair():
    with pytest.warns(RuntimeWarning, match="2 connected components"):
        spec = compute_spectrum(two_spheres(), 8, on_invalid="repair")
    assert np.count_nonzero(spec.eigenvalues * spec.total_area < 1e-6) == 2


def test_repair_keeps_the_largest_component():
    with pytest.warns(spectrum.MeshRepairWarning, match="^twins: .*1 smaller component removed"):
        spec = LBOSpectrum(n_eigs=8, on_invalid="repair").transform([two_spheres()])[0]
    assert spec.repair_report.vertex_map.shape == (642 + 162,)
    assert spec.n_vertices == make_icosphere(3).n_vertices
    # the spectrum is that of the larger sphere alone
    np.testing.assert_allclose(spec.eigenvalues[1:], compute_spectrum(make_icosphere(3), 8)
                               .eigenvalues[1:], rtol=1e-10)


# --------------------------------------------------------------------------- batches, caching


@pytest.mark.usefixtures("one_blas_thread_in_the_test")
def test_input_order_names_and_coercion():
    meshes = [bumpy_sphere(3, seed=s, name=f"m{s}") for s in range(3)]
    tuples = [(m.vertices, m.faces) for m in meshes]
    from_meshes = LBOSpectrum(n_eigs=6).transform(meshes)
    from_tuples = LBOSpectrum(n_eigs=6).transform(tuples)
    assert [s.name for s in from_meshes] == ["m0", "m1", "m2"]
    assert [s.name for s in from_tuples] == ["X[0]", "X[1]", "X[2]"]
    np.testing.assert_array_equal(eigenvalues_of(from_meshes), eigenvalues_of(from_tuples))
    assert len({tuple(s.eigenvalues) for s in from_meshes}) == 3  # different meshes, in order
    for mesh, spec in zip(meshes, from_meshes, strict=True):
        np.testing.assert_array_equal(spec.eigenvalues, compute_spectrum(mesh, 6).eigenvalues)


def eigenvalue_sum(spectrum):
    return spectrum.name, float(spectrum.eigenvalues.sum())


def test_map_spectra_applies_func_in_input_order_and_names_unnamed_meshes():
    meshes = [bumpy_sphere(3, seed=s, name="mesh") for s in range(3)] + [bumpy_sphere(3, seed=3)]
    spectra = LBOSpectrum(n_eigs=6).transform(meshes)
    assert [s.name for s in spectra][:3] == ["X[0]", "X[1]", "X[2]"]  # "mesh" means unnamed
    expected = [eigenvalue_sum(s) for s in spectra]
    assert LBOSpectrum(n_eigs=6).map_spectra(meshes, eigenvalue_sum) == expected
    assert LBOSpectrum(n_eigs=6, n_jobs=2, cache=False).map_spectra(
        meshes, eigenvalue_sum) == expected


def test_an_unnamed_mesh_that_fails_its_check_is_named_by_its_position():
    sphere = make_sphere(42)
    doubled = TriMesh(sphere.vertices, np.vstack([sphere.faces, sphere.faces[:1]]))
    with pytest.raises(ValueError, match=r"^X\[1\]: 1 duplicate triangle"):
        LBOSpectrum(n_eigs=5).fit_transform([sphere, doubled])


def test_n_jobs_2_matches_sequential():
    meshes = [bumpy_sphere(3, seed=s) for s in range(3)]
    sequential = LBOSpectrum(n_eigs=8, n_jobs=1, cache=False).transform(meshes)
    parallel = LBOSpectrum(n_eigs=8, n_jobs=2, cache=False).transform(meshes)
    np.testing.assert_allclose(eigenvalues_of(parallel), eigenvalues_of(sequential), rtol=1e-12)
    for p, s in zip(parallel, sequential, strict=True):
        np.testing.assert_allclose(p.eigenvectors, s.eigenvectors, atol=1e-8)


def test_memory_cache_skips_the_eigensolve(tmp_path, monkeypatch):
    mesh = bumpy_sphere()
    calls = []
    real_solve = spectrum_job.solve_eigenpairs

    def counting_solve(*args, **kwargs):
        calls.append(kwargs.get("name"))
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(spectrum_job, "solve_eigenpairs", counting_solve)
    est = LBOSpectrum(n_eigs=8, memory=str(tmp_path), cache=False)  # the disk cache alone
    first = est.transform([mesh, mesh.with_vertices(mesh.vertices * 2)])
    assert len(calls) == 2
    renamed = TriMesh(mesh.vertices, mesh.faces, "another name")
    second = est.transform([renamed, mesh.with_vertices(mesh.vertices * 2)])
    assert len(calls) == 2  # same content (whatever the name): no eigensolve
    assert second[0].name == "another name"
    np.testing.assert_array_equal(second[0].eigenvectors, first[0].eigenvectors)
    LBOSpectrum(n_eigs=9, memory=Memory(tmp_path, verbose=0), cache=False).transform([mesh])
    assert len(calls) == 3  # other parameters: a new entry
    moved = mesh.vertices.copy()
    moved[0, 0] += 1e-3
    est.transform([mesh.with_vertices(moved)])
    assert len(calls) == 4  # other content: a new entry
    LBOSpectrum(n_eigs=8, memory=tmp_path, cache=False).fit().transform([mesh])
    assert len(calls) == 4  # a pathlib.Path names the same cache as its string


def test_verbose_shows_a_progress_bar(capsys):
    LBOSpectrum(n_eigs=4, verbose=1).transform([make_icosphere(2), make_icosphere(2)])
    assert "LBO spectra" in capsys.readouterr().err


def test_a_missing_backend_is_reported_before_any_mesh_is_processed(monkeypatch):
    from sklearn_gsgw.solvers import backends

    def missing():
        raise ImportError("solver='cholespy' needs the package cholespy: pip install cholespy")

    checked = []
    real_check = spectrum_job.check_mesh

    def counting_check(*args, **kwargs):
        checked.append(1)
        return real_check(*args, **kwargs)

    monkeypatch.setattr(backends, "_cholespy", missing)
    monkeypatch.setattr(spectrum_job, "check_mesh", counting_check)
    meshes = [make_icosphere(2), make_icosphere(3)]
    with pytest.raises(ImportError, match="pip install cholespy"):
        LBOSpectrum(n_eigs=4, solver="cholespy", cache=False).transform(meshes)
    assert checked == []
    spectra = LBOSpectrum(n_eigs=4, solver="auto", cache=False).transform(meshes)
    assert len(checked) == 2 and spectra[0].eigenvalues.shape == (4,)


# --------------------------------------------------------------------------- scikit-learn


def test_clone_get_set_params_and_pickle():
    est = LBOSpectrum(n_eigs=12, mass="barycentric", n_jobs=2)
    cloned = clone(est)
    assert cloned.get_params() == est.get_params()
    cloned.set_params(n_eigs=5, laplacian="intrinsic_delaunay")
    assert (cloned.n_eigs, cloned.laplacian, est.n_eigs) == (5, "intrinsic_delaunay", 12)
    restored = pickle.loads(pickle.dumps(est.fit([make_icosphere(2)])))
    assert restored.get_params() == est.get_params() and restored.n_meshes_seen_ == 1
    spec = restored.set_params(n_jobs=1).transform([make_icosphere(3)])[0]
    assert pickle.loads(pickle.dumps(spec)).eigenvalues.tolist() == spec.eigenvalues.tolist()


def test_fit_validates_parameters():
    assert LBOSpectrum().fit([make_icosphere(2)]).n_meshes_seen_ == 1
    for bad in ({"mass": "lumped"}, {"n_eigs": 0}, {"laplacian": "uniform"},
                {"solver": "magic"}, {"on_invalid": "ignore"}, {"memory": 3}):
        with pytest.raises(InvalidParameterError):
            LBOSpectrum(**bad).fit([make_icosphere(2)])
        with pytest.raises(InvalidParameterError):
            LBOSpectrum(**bad).transform([make_icosphere(2)])


def test_stateless_tags_and_transform_without_fit():
    tags = LBOSpectrum().__sklearn_tags__()
    assert tags.requires_fit is False
    assert tags.input_tags.two_d_array is False
    assert len(LBOSpectrum(n_eigs=3).transform([make_icosphere(2)])) == 1


def test_a_single_mesh_must_be_wrapped_in_a_list():
    with pytest.raises(ValueError, match="list of meshes, got a single TriMesh; wrap it"):
        LBOSpectrum().transform(make_icosphere(2))


def test_first_step_of_a_pipeline_with_memory(tmp_path):
    meshes = [bumpy_sphere(3, seed=s) for s in range(2)]
    to_features = FunctionTransformer(eigenvalues_of)
    plain = Pipeline([("lbo", LBOSpectrum(n_eigs=6)), ("features", to_features)])
    cached = Pipeline([("lbo", LBOSpectrum(n_eigs=6)), ("features", to_features)],
                      memory=str(tmp_path))
    expected = plain.fit_transform(meshes)
    np.testing.assert_array_equal(cached.fit_transform(meshes), expected)
    np.testing.assert_array_equal(cached.fit_transform(meshes), expected)  # from the cache
    np.testing.assert_array_equal(cached.transform(meshes), expected)


def test_deterministic_output():
    mesh = bumpy_sphere()
    first = LBOSpectrum(n_eigs=10, cache=False).transform([mesh])
    second = LBOSpectrum(n_eigs=10, cache=False).transform([mesh])
    np.testing.assert_array_equal(first[0].eigenvalues, second[0].eigenvalues)
    np.testing.assert_array_equal(first[0].eigenvectors, second[0].eigenvectors)


def test_inputs_are_not_mutated():
    mesh = bumpy_sphere()
    vertices, faces = mesh.vertices.copy(), mesh.faces.copy()
    vertices.flags.writeable = True
    snapshot = vertices.copy(), faces.copy()
    spec = LBOSpectrum(n_eigs=5, normalize_area=True).transform([(vertices, faces)])[0]
    np.testing.assert_array_equal(vertices, snapshot[0])
    np.testing.assert_array_equal(faces, snapshot[1])
    assert vertices.flags.writeable
    assert not spec.eigenvectors.flags.writeable and not spec.eigenvalues.flags.writeable


def test_spectrum_value_contract():
    spec = compute_spectrum(make_icosphere(3), 9)
    assert (spec.n_eigs, spec.n_vertices) == (9, 642)
    short = spec.truncate(4)
    np.testing.assert_array_equal(short.eigenvalues, spec.eigenvalues[:4])
    assert short.eigenvectors.shape == (642, 4) and short.name == spec.name
    with pytest.raises(ValueError, match="cannot truncate"):
        spec.truncate(10)
    unpickled = pickle.loads(pickle.dumps(spec))  # e.g. back from a dask worker
    np.testing.assert_array_equal(unpickled.eigenvectors, spec.eigenvectors)
    assert unpickled.name == spec.name and unpickled.mesh.n_vertices == 642
    for field in ("eigenvalues", "eigenvectors", "vertex_areas"):
        assert not getattr(unpickled, field).flags.writeable


def test_summary_holds_the_moments_of_the_eigenvectors():
    spec = compute_spectrum(bumpy_sphere(3), 12)
    summary = spec.summarize()
    a, phi = spec.vertex_areas, spec.eigenvectors
    np.testing.assert_allclose(summary.area_moments, np.ones(12), rtol=1e-10)  # A-orthonormal
    np.testing.assert_allclose(summary.cubed_area_moments, (a**3) @ phi**2, rtol=1e-12)
    assert (summary.total_area, summary.n_vertices, summary.name) == (
        spec.total_area, spec.n_vertices, spec.name)
    assert summary.volume is None
    short = summary.truncate(5)
    np.testing.assert_array_equal(short.cubed_area_moments, summary.cubed_area_moments[:5])
    assert short.n_eigs == 5 and summary.truncate(12) is summary
    with pytest.raises(ValueError, match="cannot truncate a summary"):
        summary.truncate(13)
    unpickled = pickle.loads(pickle.dumps(summary))
    np.testing.assert_array_equal(unpickled.eigenvalues, summary.eigenvalues)
    assert not unpickled.area_moments.flags.writeable


def test_summary_of_the_unit_area_surface():
    """unit_area() equals the summary of the exactly rescaled spectrum (no new solve)."""
    spec = compute_spectrum(bumpy_sphere(3), 10)
    area = spec.total_area
    mesh = spec.mesh.with_vertices(spec.mesh.vertices / np.sqrt(area))
    unit = Spectrum(spec.eigenvalues * area, spec.eigenvectors * np.sqrt(area),
                    spec.vertex_areas / area, spec.name, mesh).summarize(volume=True)
    got = spec.summarize(volume=True).unit_area()
    for field in ("eigenvalues", "area_moments", "cubed_area_moments"):
        np.testing.assert_allclose(getattr(got, field), getattr(unit, field), rtol=1e-12)
    assert got.total_area == 1.0 and unit.total_area == pytest.approx(1.0, rel=1e-14)
    assert got.volume == pytest.approx(unit.volume, rel=1e-12)


def test_unit_area_multiplies_each_field_by_its_power_of_the_area():
    """Field by field, to the last bit, the scaling laws of s = A**-1/2: lambda A,
    phi sqrt(A), a / A and x / sqrt(A) for a spectrum; the moments of phi**2 weighted by
    a (unchanged) and by a**3 (/ A**2), the area (1) and the volume (/ A**1.5) for a
    summary. The name, the faces and the repair report stay."""
    solved = compute_spectrum(bumpy_sphere(2), 6)
    report = object()
    spec = Spectrum(solved.eigenvalues, solved.eigenvectors, solved.vertex_areas, "b",
                    solved.mesh, settings=solved.settings, repair_report=report)
    area = spec.total_area
    unit = spec.unit_area()
    np.testing.assert_array_equal(unit.eigenvalues, spec.eigenvalues * area)
    np.testing.assert_array_equal(unit.eigenvectors, spec.eigenvectors * np.sqrt(area))
    np.testing.assert_array_equal(unit.vertex_areas, spec.vertex_areas / area)
    np.testing.assert_array_equal(unit.mesh.vertices, spec.mesh.vertices / np.sqrt(area))
    np.testing.assert_array_equal(unit.mesh.faces, spec.mesh.faces)
    assert (unit.name, unit.repair_report) == ("b", report)
    assert unit.settings == {**spec.settings, "normalize_area": True}
    summary = spec.summarize(volume=True)
    unit_summary = summary.unit_area()
    np.testing.assert_array_equal(unit_summary.eigenvalues, summary.eigenvalues * area)
    np.testing.assert_array_equal(unit_summary.area_moments, summary.area_moments)
    np.testing.assert_array_equal(unit_summary.cubed_area_moments,
                                  summary.cubed_area_moments / area**2)
    assert unit_summary.total_area == 1.0
    assert unit_summary.volume == summary.volume / area**1.5
    assert (unit_summary.n_vertices, unit_summary.name) == (summary.n_vertices, "b")
    assert unit_summary.settings == unit.settings
    bare = Spectrum(spec.eigenvalues, spec.eigenvectors, spec.vertex_areas).unit_area()
    assert bare.mesh is None and bare.settings is None
    assert spec.summarize().unit_area().volume is None


def test_truncation_cuts_the_per_eigenpair_fields_and_keeps_the_others():
    spec = compute_spectrum(bumpy_sphere(2), 6)
    short = spec.truncate(3)
    np.testing.assert_array_equal(short.eigenvectors, spec.eigenvectors[:, :3])
    np.testing.assert_array_equal(short.vertex_areas, spec.vertex_areas)
    assert short.mesh is spec.mesh and short.settings == spec.settings
    summary = spec.summarize(volume=True)
    cut = summary.truncate(np.int64(2))  # any integral k
    np.testing.assert_array_equal(cut.area_moments, summary.area_moments[:2])
    assert (cut.total_area, cut.volume, cut.n_vertices) == (
        summary.total_area, summary.volume, summary.n_vertices)
    for k in (0, 2.5, 7):
        with pytest.raises(ValueError, match=f"^bumpy: cannot truncate a spectrum of 6 "
                                             f"eigenpairs to {k!r}$"):
            spec.truncate(k)


#: Written by sklearn-gsgw 0.1.0 (spectrum a single module): an LBOSpectrum fitted with
#: n_eigs=4, normalize_area=True, cache=False, the spectrum of make_icosphere(1) it
#: computed, its summary with the volume, and those numbers as plain lists.
OLD_PICKLES = Path(__file__).resolve().parent / "data" / "spectrum_pickles_0.1.0.pkl"


@pytest.mark.skipif(np.lib.NumpyVersion(np.__version__) < "2.0.0",
                    reason="the pickles were written with numpy 2, whose arrays pickle by "
                           "reference to numpy._core, which numpy < 2.0 does not have")
def test_pickles_written_by_version_0_1_0_still_load():
    data = OLD_PICKLES.read_bytes()
    strings = {arg for op, arg, _ in pickletools.genops(data) if isinstance(arg, str)}
    # the classes were pickled by reference to the module sklearn_gsgw.spectrum
    assert {"sklearn_gsgw.spectrum", "Spectrum", "SpectrumSummary", "LBOSpectrum"} <= strings
    assert not any(s.startswith("sklearn_gsgw.spectrum.") for s in strings)
    with warnings.catch_warnings():  # a pickle from another scikit-learn version warns
        warnings.simplefilter("ignore", InconsistentVersionWarning)
        loaded = pickle.loads(data)
    spec, summary, estimator = loaded["spectrum"], loaded["summary"], loaded["estimator"]
    expected = loaded["expected"]
    assert type(spec) is Spectrum and type(summary) is SpectrumSummary
    assert type(estimator) is LBOSpectrum
    for field in ("eigenvalues", "eigenvectors", "vertex_areas"):
        np.testing.assert_array_equal(getattr(spec, field), expected[field])
        assert not getattr(spec, field).flags.writeable
    for field in ("area_moments", "cubed_area_moments"):
        np.testing.assert_array_equal(getattr(summary, field), expected[field])
        assert not getattr(summary, field).flags.writeable
    assert (spec.name, spec.settings, summary.volume) == (
        expected["name"], expected["settings"], expected["volume"])
    assert estimator.get_params() == expected["params"]
    assert estimator.n_meshes_seen_ == expected["n_meshes_seen_"]
    # and they work as values and as an estimator of today's code
    assert spec.truncate(2).n_eigs == 2 and summary.unit_area().total_area == 1.0
    again = estimator.transform([make_icosphere(1)])[0]
    np.testing.assert_allclose(again.eigenvalues, spec.eigenvalues, rtol=1e-10, atol=1e-12)


def test_compute_spectrum_is_warning_free(sphere642):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        compute_spectrum(sphere642, 31)


def test_an_unusable_memory_folder_is_named_in_the_api_error(tmp_path):
    # before: "[Errno 20] Not a directory: '<file>/joblib'", naming neither the option
    # nor what the folder was for
    from sklearn_gsgw import LBOSpectrum
    from sklearn_gsgw.datasets import make_icosphere

    a_file = tmp_path / "cache.txt"
    a_file.write_text("not a folder")
    with pytest.raises(OSError, match="cannot write the spectrum cache there") as info:
        LBOSpectrum(n_eigs=4, memory=a_file, cache=False).fit_transform([make_icosphere(1)])
    assert str(a_file) in str(info.value) and "memory=" in str(info.value)
    assert info.value.errno == errno.ENOTDIR
    assert isinstance(info.value, NotADirectoryError)  # the caller's except clauses still match
