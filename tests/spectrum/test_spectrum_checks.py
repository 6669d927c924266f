"""compute_spectrum and LBOSpectrum on defective meshes: defects that reach the operators,
refusals that say what to do, and checks against truth (the analytic sphere, a dense
generalized ``eigh``) under renumbering of the caller's vertices."""

import numpy as np
import pytest
import scipy.linalg as sla

from sklearn_gsgw import LBOSpectrum, TriMesh, compute_spectrum, make_icosphere
from sklearn_gsgw.solvers import solve_eigenpairs
from sklearn_gsgw.solvers.dispatch import EigenSolveError
from sklearn_gsgw.spectrum import laplace_beltrami_operators
from tests.helpers.meshes import defective_icosphere

SCALES = [1e-3, 1.0, 1e3]  # metres, millimetres, micrometres: the same bone


def _sphere(subdivisions=2):
    ico = make_icosphere(subdivisions)
    return ico.vertices, ico.faces


def _two_meshes(V1, F1, V2, F2):
    return np.vstack([V1, V2]), np.vstack([F1, F2 + len(V1)])


def _needles(subdivisions, distance, seed=0):
    """An icosphere with up to 60 vertices moved to ``distance`` (relative to the edge) of a
    neighbour: valid triangles (far above the zero-area threshold), but needles."""
    V0, F = _sphere(subdivisions)
    edges = np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    V, used = V0.copy(), set()
    for i, j in edges[np.random.default_rng(seed).permutation(len(edges))[:60]]:
        if i in used or j in used:
            continue
        used |= {i, j}
        V[i] = V[j] + distance * (V0[i] - V0[j])
    return V, F


# ------------------------------------------------------------- compute_spectrum checks


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("kind, hint", [
    ("duplicate triangle", "repair it first with check_mesh"),
    ("unreferenced vertex", "repair it first with check_mesh"),
    ("duplicate vertex", "repair it first with check_mesh"),
    ("non-manifold edge", "repair it first with check_mesh"),  # a fin: repair removes it
    ("non-manifold vertex", "cannot be repaired automatically"),
])
def test_compute_spectrum_refuses_defects_that_change_the_operators(kind, hint, scale):
    """Before, compute_spectrum solved these as given: a duplicate triangle gave
    lambda_2 = 1.9957 instead of 2.0000 on a unit icosphere (its weights counted twice), a
    vertex split in two cut a slit into the surface, a
    fin or a bowtie gave a spectrum of glued sheets (lambda_2 = 0.34, 0.027), and a last
    unreferenced vertex failed inside scipy with 'wrong b dimensions (162, 162)'."""
    V, F = defective_icosphere(kind)
    mesh = TriMesh(V * scale, F, "bone.vtk")
    with pytest.raises(ValueError, match=rf"^bone\.vtk: 1 {kind}.*{hint}"):
        compute_spectrum(mesh, 8)
    with pytest.raises(ValueError, match=rf"^bone\.vtk: 1 {kind}"):  # the estimator agrees
        LBOSpectrum(n_eigs=8, cache=False).transform([mesh])


def test_compute_spectrum_accepts_open_and_inconsistently_oriented_meshes():
    """What the operators do not depend on is not refused: an open boundary (Neumann) and
    the orientation of the triangles (cotangent weights and Voronoi areas are unsigned)."""
    V, F = _sphere()
    flipped = F.copy()
    flipped[::2] = flipped[::2, ::-1]
    reference = compute_spectrum(TriMesh(V, F), 8).eigenvalues
    np.testing.assert_allclose(compute_spectrum(TriMesh(V, flipped), 8).eigenvalues,
                               reference, rtol=1e-12, atol=1e-12)
    open_mesh = compute_spectrum(TriMesh(V, F[1:]), 8)
    assert open_mesh.eigenvalues[0] == pytest.approx(0.0, abs=1e-10)
    assert np.all(open_mesh.eigenvalues[1:] > 1.0)


@pytest.mark.parametrize("n_eigs", [2.5, True, "8", 0])
def test_compute_spectrum_refuses_a_non_integer_n_eigs(n_eigs):
    """Before, int(n_eigs) turned 2.5 into 2 and True into 1 without a word."""
    with pytest.raises(ValueError, match=r"^icosphere2: The 'n_eigs' parameter of "
                                         r"compute_spectrum must be an int in the range"):
        compute_spectrum(make_icosphere(2), n_eigs)


@pytest.mark.parametrize("parameter, value", [("on_invalid", "Raise"), ("on_invalid", None),
                                              ("normalize_area", "no"), ("solver", "chol")])
def test_compute_spectrum_checks_its_other_parameters(parameter, value):
    """Before, on_invalid='Raise' (or None) only warned on two components, as 'repair'
    does; normalize_area='no' normalized; solver='chol' passed on a mesh solved densely."""
    V, F = _sphere(1)
    two = TriMesh(*_two_meshes(V, F, V + 3.0, F), "two")
    with pytest.raises(ValueError, match=rf"^two: The {parameter!r} parameter of "
                                         "compute_spectrum must be"):
        compute_spectrum(two, 6, **{parameter: value})


@pytest.mark.parametrize("laplacian", ["cotan", "intrinsic_delaunay"])
def test_operators_of_a_mesh_with_a_last_unreferenced_vertex_have_its_size(laplacian):
    """libigl's mass matrix (and its intrinsic Delaunay cotangent matrix) end at the largest
    index a triangle uses; the operators now have one row per vertex, and the solver names
    the vertex without area instead of failing on mismatched shapes."""
    V, F = defective_icosphere("unreferenced vertex")
    W, a = laplace_beltrami_operators(TriMesh(V, F, "bone.vtk"), laplacian=laplacian)
    assert W.shape == (len(V), len(V)) and a.shape == (len(V),)
    assert a[-1] == 0.0 and np.all(a[:-1] > 0)
    with pytest.raises(ValueError, match=r"^bone\.vtk: the mass matrix has non-positive .* at 1 "
                                         r"vertices .*check_mesh\(mesh, on_invalid='repair'\)"):
        solve_eigenpairs(W, a, 5, name="bone.vtk")


# ------------------------------------------------------------- refusals that say what to do


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("subdivisions", [2, 3])  # the dense path and the Krylov path
def test_an_unsolvable_needle_mesh_says_why_and_what_to_do(subdivisions, scale):
    """Needles 1e-9 of an edge wide pass validation (far above zero area) but make the
    residual bound unreachable. Before, the error named the mesh and the attempts' residuals
    only; now it names the smallest angle, its triangle and the remedy, at any scale."""
    V, F = _needles(subdivisions, 1e-9)
    mesh = TriMesh(V * scale, F, "needles.vtk")
    pattern = (r"^needles\.vtk: .*; the mesh has needle triangles \(smallest angle \S+ degrees, "
               r"triangle \d+\), which make the cotangent operator too ill-conditioned to "
               r"verify; remesh the surface or collapse its shortest edges")
    with pytest.raises(EigenSolveError, match=pattern):
        compute_spectrum(mesh, 31)
    with pytest.raises(ValueError, match=pattern):
        LBOSpectrum(n_eigs=31, cache=False).transform([mesh])


@pytest.mark.parametrize("scale", [1e-100, 1e-3, 1e3, 1e160])
def test_the_intrinsic_delaunay_angle_bound_does_not_depend_on_the_unit(scale):
    """The smallest-angle check of laplacian="intrinsic_delaunay" gives the same outcome at
    any scale: the icosphere (54.4 degrees) passes, needles 1e-7 of an edge wide are refused
    with the same angle. Coordinates of 1e-100 or 1e160 under- or overflow a check on the
    raw coordinates (an angle of 0 or NaN)."""
    V, F = _sphere()
    W1, a1 = laplace_beltrami_operators(TriMesh(V, F, "s"), laplacian="intrinsic_delaunay")
    if scale < 1e150:  # at 1e160 the areas leave float64's range (refused by name)
        W, a = laplace_beltrami_operators(TriMesh(V * scale, F, "s"),
                                          laplacian="intrinsic_delaunay")
        assert abs(W - W1).max() <= 1e-12 * abs(W1).max()
        np.testing.assert_allclose(a, a1 * scale**2, rtol=1e-12)
    else:
        with pytest.raises(ValueError, match="^s: coordinates of magnitude .* vertex areas"):
            laplace_beltrami_operators(TriMesh(V * scale, F, "s"), laplacian="intrinsic_delaunay")
    V, F = _needles(2, 1e-7)
    angles = []
    for factor in (1.0, scale):
        with pytest.raises(ValueError, match=r"^needles: laplacian='intrinsic_delaunay' needs "
                                             r"triangles .* has a minimum angle of (\S+) "
                                             "degrees") as info:
            laplace_beltrami_operators(TriMesh(V * factor, F, "needles"),
                                       laplacian="intrinsic_delaunay")
        angles.append(float(str(info.value).split("minimum angle of ")[1].split()[0]))
    assert 0 < angles[0] < 1e-4 and angles[1] == pytest.approx(angles[0], rel=1e-2)


# ------------------------------------------------------------- truth


def _projector(phi, a):
    """``Phi Phi^T A``: the A-orthogonal projector onto the span of the columns."""
    return phi @ (phi.T * a)


def test_eigenspaces_follow_a_renumbering_of_the_callers_vertices():
    """Vertices and triangles shuffled: each eigenspace (degenerate on the icosphere:
    dimensions 3 and 5) maps back to the same one, checked on projectors, not vectors,
    and against a dense generalized eigh of the operators (1e-9)."""
    V, F = _sphere(3)
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(V))  # new vertex p holds old vertex perm[p]
    new_index = np.argsort(perm)
    shuffled = compute_spectrum(TriMesh(V[perm], new_index[F][rng.permutation(len(F))]), 9)
    original = compute_spectrum(TriMesh(V, F), 9)
    W, a = laplace_beltrami_operators(TriMesh(V, F))
    values, vectors = sla.eigh(W.toarray(), np.diag(a), subset_by_index=[0, 8])
    np.testing.assert_allclose(shuffled.eigenvalues[1:], values[1:], rtol=1e-9)
    for space in (slice(1, 4), slice(4, 9)):  # l = 1 and l = 2
        truth = _projector(vectors[:, space], a)
        for spec in (original, shuffled.eigenvectors[new_index]):
            phi = spec.eigenvectors if spec is original else spec
            np.testing.assert_allclose(_projector(phi[:, space], a), truth, atol=1e-9)


def test_sphere_eigenvalues_converge_at_second_order():
    """l (l + 1) with multiplicity 2l + 1 on the unit sphere: halving the edge length
    divides the largest relative error of the first 31 eigenvalues by 4 (order 2)."""
    degrees = np.concatenate([[ell] * (2 * ell + 1) for ell in range(6)])[1:31]
    truth, errors = degrees * (degrees + 1.0), []
    for subdivisions in (3, 4):
        values = compute_spectrum(make_icosphere(subdivisions), 31).eigenvalues[1:]
        errors.append(np.max(np.abs(values - truth) / truth))
    # measured 4.44 % (642 vertices) and 1.13 % (2,562): the spectrum is the sphere's
    assert errors[0] < 0.05 and errors[1] < 0.0125
    assert 1.9 < np.log2(errors[0] / errors[1]) < 2.1


def test_components_beyond_n_eigs_are_not_undercounted():
    """Three spheres and two eigenpairs: both zero. Before, the message said the mesh had
    2 connected components; it can only know there are at least 2."""
    V, F = _sphere(1)
    V3, F3 = _two_meshes(*_two_meshes(V, F, V + 3.0, F), V + 6.0, F)
    with pytest.raises(ValueError, match=r"^three: 2 zero Laplace-Beltrami eigenvalues, so the "
                                         r"mesh has at least 2 connected components"):
        compute_spectrum(TriMesh(V3, F3, "three"), 2)
    with pytest.raises(ValueError, match=r"so the mesh has 3 connected components; pass"):
        compute_spectrum(TriMesh(V3, F3, "three"), 5)


def test_more_eigenpairs_than_vertices_says_what_to_do():
    square = TriMesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], "sq")
    with pytest.raises(ValueError, match=r"^sq: n_eigs=31 must be between 1 and the 4 mesh "
                                         r"vertices; lower n_eigs or use a finer mesh$"):
        LBOSpectrum(n_eigs=31, cache=False).transform([square])
    # by hand: cotangent weights 1/2 on the four sides (0 on the diagonal, opposite right
    # angles), Voronoi areas 1/4: the 4-cycle's Laplacian {0, 2, 2, 4} / 2 divided by 1/4
    np.testing.assert_allclose(compute_spectrum(square, 4).eigenvalues, [0, 4, 4, 8], atol=1e-12)


def test_an_error_after_repair_says_the_mesh_was_repaired():
    """The error counted the repaired mesh's 12 vertices for a 13-vertex input, and the
    repair warning, issued after the solves, never came."""
    ico = make_icosphere(0)
    extra = (np.vstack([ico.vertices, [[9.0, 9.0, 9.0]]]), ico.faces)
    with pytest.raises(ValueError, match=r"^X\[0\]: n_eigs=31 must be between 1 and the 12 mesh "
                                         r"vertices.*\(the mesh was repaired first: 1 .*removed.*; "
                                         r"the input had 13 vertices and 20 triangles\)$"):
        LBOSpectrum(n_eigs=31, on_invalid="repair").fit_transform([extra])
    # without a repair the message is as it was
    with pytest.raises(ValueError, match=r"12 mesh vertices; lower n_eigs or use a finer "
                                         r"mesh$"):
        LBOSpectrum(n_eigs=31).fit_transform([ico])
