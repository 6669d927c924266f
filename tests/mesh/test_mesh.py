"""Tests of sklearn_gsgw.mesh: the TriMesh value, validate_mesh, repair_mesh, check_mesh."""

from __future__ import annotations

import logging
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sklearn_gsgw.datasets import make_icosphere, make_sphere
from sklearn_gsgw.mesh import (
    MeshCheckError,
    MeshReport,
    TriMesh,
    check_mesh,
    enclosed_volume,
    min_angle_degrees,
    repair_mesh,
    validate_mesh,
)
from tests.helpers.meshes import defective_icosphere

SPHERE = make_icosphere(2)  # 162 vertices, 320 triangles
M, N = SPHERE.n_vertices, SPHERE.n_faces


def _naive_boundary_edges(faces) -> int:
    """Edges used by exactly one triangle, counted with a dict (the reference)."""
    uses = {}
    for face in np.asarray(faces).tolist():
        for i in range(3):
            edge = tuple(sorted((face[i], face[(i + 1) % 3])))
            uses[edge] = uses.get(edge, 0) + 1
    return sum(1 for n in uses.values() if n == 1)


def _mesh(vertices, faces, name="bad.vtk"):
    return TriMesh(vertices, faces, name)


def _fin():
    """The sphere plus one extra triangle on an existing edge: that edge has 3 triangles."""
    a, b, _ = SPHERE.faces[0]
    vertices = np.vstack([SPHERE.vertices, [[0.0, 0.0, 3.0]]])
    return _mesh(vertices, np.vstack([SPHERE.faces, [[a, b, M]]]))


def _book():
    """Two closed spheres sharing the edge (a, b) of triangle 0 (the second one mirrored
    through a plane that holds the edge): an edge of 4 triangles and no fin."""
    a, b, _ = SPHERE.faces[0]
    normal = SPHERE.vertices[a] + SPHERE.vertices[b]
    normal /= np.linalg.norm(normal)
    offset = SPHERE.vertices @ normal - normal @ SPHERE.vertices[a]
    mirrored = SPHERE.vertices - 2 * offset[:, None] * normal
    own = np.setdiff1d(np.arange(M), [a, b])
    index = np.arange(M)
    index[own] = M + np.arange(len(own))
    return _mesh(np.vstack([SPHERE.vertices, mirrored[own]]),
                 np.vstack([SPHERE.faces, index[SPHERE.faces][:, ::-1]]))


def _two_spheres():
    other = SPHERE.vertices + 5.0
    return _mesh(np.vstack([SPHERE.vertices, other]), np.vstack([SPHERE.faces, SPHERE.faces + M]))


def _with_duplicates(k):
    """k vertices copied to the end; one triangle at each of them uses the copy."""
    vertices = np.vstack([SPHERE.vertices, SPHERE.vertices[:k]])
    faces = SPHERE.faces.copy()
    for j in range(k):
        face = np.flatnonzero((faces == j).any(axis=1) & (faces < M).all(axis=1))[0]
        faces[face][faces[face] == j] = M + j
    return _mesh(vertices, faces)


def _nan():
    vertices = SPHERE.vertices.copy()
    vertices[[3, 7], 1] = [np.nan, np.inf]
    return _mesh(vertices, SPHERE.faces)


def _indices(bad):
    faces = SPHERE.faces.copy()
    faces[[0, 5], 2] = bad
    return _mesh(SPHERE.vertices, faces)


def _zero_area():
    vertices = np.vstack([SPHERE.vertices, [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]])
    faces = np.vstack([SPHERE.faces, [[M, M + 1, M + 2]], [[0, 0, 1]]])
    return _mesh(vertices, faces)


# (mesh factory, expected problem phrase in the error)
BAD_MESHES = {
    "empty": (lambda: _mesh(np.zeros((0, 3)), np.zeros((0, 3), int)), "empty mesh"),
    "no_faces": (lambda: _mesh(SPHERE.vertices, np.zeros((0, 3), int)), "empty mesh"),
    "nan_inf": (_nan, "2 vertices with NaN or inf coordinates"),
    "negative_index": (lambda: _indices(-1),
                       "2 triangles with negative or out-of-range vertex indices"),
    "out_of_range": (lambda: _indices(M),
                     "2 triangles with negative or out-of-range vertex indices"),
    "zero_area": (_zero_area, "2 zero-area triangles"),
    "duplicate_vertices": (lambda: _with_duplicates(4), "4 duplicate vertices"),
    "unreferenced": (lambda: _mesh(np.vstack([SPHERE.vertices, np.ones((3, 3)) * [7, 8, 9]]),
                                   SPHERE.faces), "3 unreferenced vertices"),
    "fin": (_fin, "1 non-manifold edge"),
    "book": (_book, "1 non-manifold edge"),
    "components": (_two_spheres, "2 connected components"),
    "duplicate_faces": (lambda: _mesh(SPHERE.vertices, np.vstack([SPHERE.faces,
                                                                  SPHERE.faces[:2, ::-1]])),
                        "2 duplicate triangles"),
}
REPAIRABLE = ["zero_area", "duplicate_vertices", "unreferenced", "components", "duplicate_faces",
              "fin"]


# ------------------------------------------------------------------------------------
# valid meshes
# ------------------------------------------------------------------------------------


def test_valid_mesh_returns_the_same_object_and_an_empty_report():
    for policy in ("raise", "repair"):
        mesh, report = check_mesh(SPHERE, on_invalid=policy)
        assert mesh is SPHERE
        assert report.is_valid and not report.changed and report.vertex_map is None
    assert (report.n_vertices, report.n_faces, report.n_components) == (M, N, 1)
    assert report.n_boundary_edges == 0
    # icosphere2 triangles: angles between about 54 and 67 degrees; area below 4 pi
    assert 50 < report.min_angle < 60
    assert 0.97 * 4 * np.pi < report.surface_area < 4 * np.pi


def test_report_text_is_readable():
    text = str(validate_mesh(SPHERE))
    assert text.startswith("icosphere2: 162 vertices, 320 triangles")
    assert "1 connected component," in text and "problems: none" in text
    _, report = repair_mesh(_with_duplicates(2))
    text = str(report)
    # in order: what the input had, what repair changed, what the repaired mesh has
    found = text.index("\n  found: 2 duplicate vertices\n")
    repaired = text.index("\n  repaired: 2 duplicate vertices merged\n")
    assert found < repaired < text.index("\n  problems: none")
    assert "problems: 2" not in text
    _, report = repair_mesh(BAD_MESHES["duplicate_faces"][0]())
    assert report.repair_summary() == "2 duplicate triangles removed"
    _, report = repair_mesh(_mesh(SPHERE.vertices, np.vstack([SPHERE.faces, SPHERE.faces[:1]])))
    assert report.repair_summary() == "1 duplicate triangle removed"


@pytest.mark.parametrize("degrees", [1e-4, 0.01, 30.0])
def test_smallest_angle_of_needles_and_flat_triangles(degrees):
    """The smallest angle from the squared edge lengths equals the naive atan2 of each corner,
    for a needle (one tiny angle) and a flat triangle (two tiny angles, one near 180)."""
    t = np.tan(np.radians(degrees))
    needle = [[0, 0, 0], [1, 0, 0], [1, t, 0]]
    flat = [[0, 0, 0], [2, 0, 0], [1, t, 0]]
    def corner_angles(corners):  # atan2(|u x w|, u . w) at each corner: exact for tiny angles
        return [np.degrees(np.arctan2(np.linalg.norm(np.cross(u, w)), u @ w))
                for u, w in ((corners[(k + 1) % 3] - corners[k], corners[(k + 2) % 3] - corners[k])
                             for k in range(3))]

    for corners in (needle, flat):
        vertices = np.array(corners + [[0.5, 0.2, 1.0]])
        mesh = _mesh(vertices, [[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]], "thin")
        assert min(corner_angles(mesh.vertices[[0, 1, 2]])) == pytest.approx(degrees, rel=1e-9)
        naive = min(min(corner_angles(mesh.vertices[f])) for f in mesh.faces)
        assert validate_mesh(mesh).min_angle == pytest.approx(naive, rel=1e-9)


def test_duplicate_triangles_with_indices_beyond_the_int64_key():
    """Vertex indices above 2**21 fall back to a lexicographic sort: same answer."""
    from sklearn_gsgw.mesh._topology import duplicate_face_mask as _duplicate_face_mask

    small = np.array([[0, 1, 5], [5, 1, 0], [2, 3, 4], [1, 0, 5], [4, 2, 3]])
    expected = [False, True, False, True, True]
    np.testing.assert_array_equal(_duplicate_face_mask(small), expected)
    np.testing.assert_array_equal(_duplicate_face_mask(small + 3_000_000), expected)


def test_open_boundary_is_valid():
    keep = ~(SPHERE.vertices[SPHERE.faces].mean(axis=1)[:, 2] > 0.8)  # cut off a cap
    faces = SPHERE.faces[keep]
    used = np.unique(faces)
    remap = np.full(M, -1)
    remap[used] = np.arange(len(used))
    mesh = _mesh(SPHERE.vertices[used], remap[faces], "open.vtk")
    checked, report = check_mesh(mesh)
    assert checked is mesh and report.is_valid
    assert report.n_boundary_edges == _naive_boundary_edges(mesh.faces) > 0


def test_needle_triangles_are_valid():
    """A 0.5 degree needle is a real (if bad) triangle, not a degenerate one."""
    t = np.tan(np.radians(0.5))
    mesh = _mesh([[0, 0, 0], [1, 0, 0], [1, t, 0], [0.5, 0.2, 1]],
                 [[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]], "needle")
    report = validate_mesh(mesh)
    assert report.is_valid
    assert _naive_angles(mesh.vertices[[0, 1, 2]])[0] == pytest.approx(0.5, rel=1e-9)
    naive = min(min(_naive_angles(mesh.vertices[f])) for f in mesh.faces)
    assert report.min_angle == pytest.approx(naive, rel=1e-9)


def _naive_angles(corners):
    """Corner angles in degrees by the law of cosines, one corner at a time."""
    angles = []
    for k in range(3):
        p, q, r = corners[k], corners[(k + 1) % 3], corners[(k + 2) % 3]
        a, b, c = np.linalg.norm(q - r), np.linalg.norm(p - q), np.linalg.norm(p - r)
        angles.append(np.degrees(np.arccos((b * b + c * c - a * a) / (2 * b * c))))
    return angles


# ------------------------------------------------------------------------------------
# every bad input: the error names the mesh, the problem and its count
# ------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", sorted(BAD_MESHES))
def test_each_problem_raises_with_name_and_count(case):
    factory, phrase = BAD_MESHES[case]
    mesh = factory()
    report = validate_mesh(mesh)
    assert not report.is_valid
    with pytest.raises(ValueError, match=f"^bad.vtk: .*{phrase}") as info:
        check_mesh(mesh)
    message = str(info.value)
    if case in REPAIRABLE:
        assert message.endswith("pass on_invalid='repair' to fix them")
    else:
        assert "cannot be repaired" in message


def test_a_check_error_carries_the_name_and_problems_and_words_other_hints():
    """MeshCheckError (a ValueError) rebuilds its message from what it carries, so callers
    word their own hint; it survives pickling (errors come back from worker processes)."""
    mesh = _mesh(SPHERE.vertices, np.vstack([SPHERE.faces, SPHERE.faces[:2]]), "capitate.vtk")
    with pytest.raises(MeshCheckError) as info:
        check_mesh(mesh)
    error = info.value
    assert isinstance(error, ValueError)
    assert (error.name, error.found, error.hint) == ("capitate.vtk", "2 duplicate triangles", None)
    assert error.problems == validate_mesh(mesh).problems
    assert error.message(fix="REPAIR", others="OTHERS") == ("capitate.vtk: 2 duplicate "
                                                             "triangles; REPAIR")
    again = pickle.loads(pickle.dumps(error))
    assert type(again) is MeshCheckError and str(again) == str(error)
    assert again.problems == error.problems
    book = _book()  # a non-manifold edge repair cannot fix, and a repairable stray vertex
    with pytest.raises(MeshCheckError) as info:
        check_mesh(_mesh(np.vstack([book.vertices, [[4.0, 4, 4]]]), book.faces))
    assert info.value.message(fix="REPAIR", others="OTHERS").endswith(
        "cannot be repaired automatically " + _sites_of(info.value) + "; OTHERS")


def _sites_of(error) -> str:
    return "(" + "; ".join(p.where + (f"; {p.why}" if p.why else "")
                           for p in error.problems if p.where) + ")"


@pytest.mark.parametrize("scale", [1e-100, 1e-3, 1e3, 1e160])
def test_min_angle_degrees_does_not_depend_on_the_unit(scale):
    """The smallest angle and its triangle at any scale the float range holds: products of
    coordinates of 1e-100 underflow and of 1e160 overflow unless they are rescaled."""
    V, F = _needle_sphere()
    angle, face = min_angle_degrees(V, F)
    assert angle == pytest.approx(validate_mesh(_mesh(V, F)).min_angle, rel=1e-12)
    assert angle < 0.1 and face == len(F) - 1  # the needle
    scaled_angle, scaled_face = min_angle_degrees(V * scale, F)
    assert scaled_angle == pytest.approx(angle, rel=1e-9) and scaled_face == face
    assert validate_mesh(_mesh(V * scale, F)).min_angle == pytest.approx(angle, rel=1e-9)


def test_min_angle_degrees_of_a_degenerate_triangle_is_zero():
    faces = np.vstack([SPHERE.faces, [[0, 0, 1]], [[1, 2, 1]]])
    assert min_angle_degrees(SPHERE.vertices, faces) == (0.0, len(SPHERE.faces))


def _needle_sphere():
    """The icosphere with its last triangle's first vertex moved to 1e-3 of an edge from
    its second: one needle of about 0.03 degrees."""
    V = SPHERE.vertices.copy()
    i, j, _ = SPHERE.faces[-1]
    V[i] = V[j] + 1e-3 * (V[i] - V[j])
    return V, SPHERE.faces


def test_problem_counts_are_exact():
    assert validate_mesh(_with_duplicates(4)).count("duplicate_vertices") == 4
    assert validate_mesh(_zero_area()).count("degenerate_faces") == 2
    assert validate_mesh(_fin()).count("non_manifold_edges") == 1
    assert validate_mesh(_book()).count("non_manifold_edges") == 1
    assert validate_mesh(_two_spheres()).count("components") == 2
    assert validate_mesh(_two_spheres()).n_components == 2
    assert validate_mesh(_nan()).count("non_finite_vertices") == 2
    report = validate_mesh(_indices(M))
    assert report.count("invalid_indices") == 2 and report.count("degenerate_faces") == 0
    (problem,) = report.problems
    assert problem.sites == ((0,), (5,))
    assert problem.where == (f"triangle 0 ({', '.join(map(str, SPHERE.faces[0, :2]))}, {M}), "
                             f"triangle 5 ({', '.join(map(str, SPHERE.faces[5, :2]))}, {M})")


def test_several_problems_in_one_message():
    vertices = np.vstack([SPHERE.vertices, SPHERE.vertices[:1], [[9, 9, 9]]])
    faces = np.vstack([SPHERE.faces, [[0, 0, 1]]])
    with pytest.raises(ValueError) as info:
        check_mesh(_mesh(vertices, faces, "capitate.vtk"))
    assert str(info.value) == (
        "capitate.vtk: 1 zero-area triangle, 1 duplicate vertex, 2 unreferenced vertices; "
        "pass on_invalid='repair' to fix them"
    )


@pytest.mark.parametrize(
    "vertices,faces,problem",
    [
        (np.zeros((4, 2)), [[0, 1, 2]], r"vertices must have shape \(m, 3\), got \(4, 2\)"),
        (np.zeros(12), [[0, 1, 2]], r"vertices must have shape \(m, 3\)"),
        (np.eye(3), [[0, 1, 2, 0]], r"faces must have shape \(n, 3\), got \(1, 4\)"),
        (np.eye(3), [[0, 1.5, 2]], "faces must be integer indices; 1 entries are not integers"),
        (np.eye(3), [[0, np.nan, 2]], "faces must be integer indices; 1 entries are not integers"),
        (np.eye(3), [["a", "b", "c"]], "faces must be integer indices"),
        (np.eye(3), [[0, 1 + 2j, 2]], "faces must be integer indices, got dtype complex128"),
        (np.eye(3), [[0, 1, 2], [0, 1]], r"faces are not an \(n, 3\) array"),
        ([["x", 0, 0]] * 3, [[0, 1, 2]], "vertices are not a numeric array"),
        (np.eye(3) * (1 + 1e-3j), [[0, 1, 2]], "vertices must be real coordinates, got a complex"),
        ([[0, 0, 0], [1j, 0, 0], [0, 1, 0]], [[0, 1, 2]], "vertices must be real coordinates"),
    ],
)
def test_wrong_shapes_and_non_integer_faces_are_rejected_at_construction(vertices, faces,
                                                                          problem):
    with pytest.raises(ValueError, match=f"^X\\[3\\]: {problem}"):
        TriMesh(vertices, faces, "X[3]")


def test_trimesh_pickles_to_a_read_only_copy():
    clone = pickle.loads(pickle.dumps(SPHERE))
    assert clone.name == SPHERE.name and clone is not SPHERE
    np.testing.assert_array_equal(clone.vertices, SPHERE.vertices)
    np.testing.assert_array_equal(clone.faces, SPHERE.faces)
    assert not clone.vertices.flags.writeable and not clone.faces.flags.writeable


def test_unknown_policy():
    with pytest.raises(ValueError, match="on_invalid must be 'raise' or 'repair'"):
        check_mesh(SPHERE, on_invalid="ignore")


# ------------------------------------------------------------------------------------
# repair
# ------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", REPAIRABLE)
def test_repair_fixes_repairable_problems(case, caplog):
    mesh = BAD_MESHES[case][0]()
    with caplog.at_level(logging.DEBUG, logger="sklearn_gsgw"):
        repaired, report = check_mesh(mesh, on_invalid="repair")
    assert validate_mesh(repaired).is_valid
    assert report.changed and not report.is_valid  # problems found, then repaired
    assert report.remaining == ()
    assert not caplog.records  # the report is returned (and warned by the estimators) once
    assert (report.n_vertices, report.n_faces) == (repaired.n_vertices, repaired.n_faces)
    # every case here was built from the sphere plus extra junk: repair gives it back
    assert (repaired.n_vertices, repaired.n_faces) == (M, N)
    np.testing.assert_array_equal(repaired.vertices, SPHERE.vertices)
    assert {tuple(sorted(f)) for f in repaired.faces.tolist()} == \
        {tuple(sorted(f)) for f in SPHERE.faces.tolist()}


def test_repair_counts_and_vertex_map():
    # vertex 0 duplicated at the end; a stray vertex; a separate small component
    stray = np.array([[9.0, 9, 9]])
    island = np.array([[5.0, 0, 0], [6, 0, 0], [5, 1, 0]])
    vertices = np.vstack([stray, SPHERE.vertices, island, SPHERE.vertices[:1]])
    faces = np.vstack([SPHERE.faces + 1, [[M + 1, M + 2, M + 3]], [[1, 1, 2]]])
    at_vertex = np.flatnonzero((faces == 1).any(axis=1))[0]
    faces[at_vertex][faces[at_vertex] == 1] = M + 4  # one triangle uses the duplicate
    mesh = _mesh(vertices, faces)
    repaired, report = repair_mesh(mesh)
    assert report.repairs == {
        "merged_duplicate_vertices": 1,
        "removed_degenerate_faces": 1,
        "removed_components": 1,
        "removed_component_faces": 1,
        "removed_vertices": 4,
    }
    expected_map = np.r_[-1, np.arange(M), -1, -1, -1, 0]
    np.testing.assert_array_equal(report.vertex_map, expected_map)
    np.testing.assert_array_equal(repaired.vertices, SPHERE.vertices)  # order kept
    assert not report.vertex_map.flags.writeable


@pytest.mark.parametrize("case", ["book", "nan_inf", "out_of_range", "empty"])
def test_unrepairable_problems_still_raise(case):
    mesh = BAD_MESHES[case][0]()
    with pytest.raises(ValueError, match="^bad.vtk: .*cannot"):
        check_mesh(mesh, on_invalid="repair")


def test_repair_of_non_manifold_mesh_with_repairable_extras_reports_what_remains():
    book = _book()
    mesh = _mesh(np.vstack([book.vertices, [[4.0, 4, 4]]]), book.faces)
    a, b = sorted(SPHERE.faces[0, :2])
    with pytest.raises(ValueError, match=rf"^bad.vtk: 1 non-manifold edge .* remain after repair "
                                         rf"\(1 vertex removed .*\); these cannot be repaired "
                                         rf"automatically \(edge \({a}, {b}\) at \("):
        check_mesh(mesh, on_invalid="repair")
    repaired, report = repair_mesh(mesh)  # repairs what it can, and says what is left
    assert report.repairs == {"removed_vertices": 1}
    (left,) = report.remaining
    assert left.kind == "non_manifold_edges" and left.sites == ((a, b),)


def test_repair_hint_only_promises_what_repair_does():
    book = _book()
    with_stray = _mesh(np.vstack([book.vertices, [[4.0, 4, 4]]]), book.faces)
    with pytest.raises(ValueError, match=r"cannot be repaired automatically \(edge .*\); "
                                         "on_invalid='repair' fixes the others$"):
        check_mesh(with_stray)
    nan = _nan()
    with_stray = _mesh(np.vstack([nan.vertices, [[4.0, 4, 4]]]), nan.faces)
    with pytest.raises(ValueError, match=r"non finite vertices cannot be repaired automatically "
                                         r"\(vertex 3 at \(.*, nan, .*\), vertex 7 at "
                                         r"\(.*, inf, .*\)\)$"):
        check_mesh(with_stray)
    with pytest.raises(ValueError, match="cannot repair corrupt mesh data"):
        check_mesh(with_stray, on_invalid="repair")


def test_all_degenerate_mesh_cannot_be_repaired():
    mesh = _mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2], [0, 0, 1]])
    with pytest.raises(ValueError, match="bad.vtk: all 2 triangles are degenerate"):
        check_mesh(mesh, on_invalid="repair")


def test_check_and_repair_never_modify_caller_arrays():
    bad = _with_duplicates(3)
    vertices, faces = np.array(bad.vertices), np.array(bad.faces)
    v0, f0 = vertices.copy(), faces.copy()
    mesh = TriMesh(vertices, faces, "caller")
    for policy in ("raise", "repair"):
        try:
            check_mesh(mesh, on_invalid=policy)
        except ValueError:
            pass
    repair_mesh(mesh)
    np.testing.assert_array_equal(vertices, v0)
    np.testing.assert_array_equal(faces, f0)
    assert vertices.flags.writeable and faces.flags.writeable
    np.testing.assert_array_equal(mesh.vertices, v0)


# ------------------------------------------------------------------------------------
# property tests
# ------------------------------------------------------------------------------------

BASE = make_sphere(200)


def _facts(report: MeshReport):
    return (report.n_vertices, report.n_faces, report.n_components, report.n_boundary_edges,
            tuple((p.kind, p.count) for p in report.problems))


@settings(max_examples=25, deadline=None)
@given(st.permutations(range(BASE.n_vertices)))
def test_vertex_permutations_keep_the_report(permutation):
    permutation = np.asarray(permutation)
    inverse = np.argsort(permutation)  # new index of each old vertex
    permuted = TriMesh(BASE.vertices[permutation], inverse[BASE.faces], "perm")
    before, after = validate_mesh(BASE), validate_mesh(permuted)
    assert after.is_valid
    assert _facts(after) == _facts(before)
    assert after.surface_area == pytest.approx(before.surface_area, rel=1e-12)
    assert after.min_angle == pytest.approx(before.min_angle, rel=1e-12)
    assert check_mesh(permuted)[0] is permuted


@settings(max_examples=25, deadline=None)
@given(st.data())
def test_duplicated_vertices_are_counted_and_merged_back(data):
    m = BASE.n_vertices
    k = data.draw(st.integers(1, 12), label="k")
    chosen = np.asarray(data.draw(st.lists(st.integers(0, m - 1), min_size=k, max_size=k,
                                           unique=True), label="duplicated"))
    faces = BASE.faces.copy()
    used_faces = set()
    for j, vertex in enumerate(chosen):  # one triangle at each chosen vertex uses the copy
        candidates = [f for f in np.flatnonzero((BASE.faces == vertex).any(axis=1))
                      if f not in used_faces]
        face = candidates[data.draw(st.integers(0, len(candidates) - 1))]
        used_faces.add(face)
        faces[face][BASE.faces[face] == vertex] = m + j
    mesh = TriMesh(np.vstack([BASE.vertices, BASE.vertices[chosen]]), faces, "dup")

    report = validate_mesh(mesh)
    assert report.count("duplicate_vertices") == k
    assert report.count("unreferenced_vertices") == 0
    repaired, repair_report = check_mesh(mesh, on_invalid="repair")
    expected_map = np.r_[np.arange(m), chosen]
    np.testing.assert_array_equal(repair_report.vertex_map, expected_map)
    assert repair_report.repairs == {"merged_duplicate_vertices": k}
    # the same triangles, corner by corner, and the original vertex order
    np.testing.assert_array_equal(repaired.vertices[repaired.faces], mesh.vertices[mesh.faces])
    np.testing.assert_array_equal(repaired.vertices, BASE.vertices)
    np.testing.assert_array_equal(repaired.faces, BASE.faces)


def test_enclosed_volume():
    cube_vertices = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    cube_faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                           [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    assert enclosed_volume(cube_vertices * 2, cube_faces) == pytest.approx(8.0, rel=1e-14)
    sphere = make_icosphere(5)
    assert enclosed_volume(sphere.vertices, sphere.faces) == pytest.approx(4 * np.pi / 3, rel=2e-3)
    with pytest.raises(ValueError, match="half.off: the mesh is not closed"):
        enclosed_volume(sphere.vertices, sphere.faces[::2], "half.off")


# ------------------------------------------------------------------------------------
# the value knows nothing of file formats; io builds meshes without the checks
# ------------------------------------------------------------------------------------


def test_io_imports_the_value_and_not_the_checks():
    """No import cycle: io imports only the TriMesh value (which imports nothing from the
    package), the checks import io; either can be imported first."""
    import subprocess
    import sys

    code = ("import sys, sklearn_gsgw.io; "
            "print(sorted(m for m in sys.modules if m.startswith('sklearn_gsgw.mesh')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
    code = ("import sys, sklearn_gsgw; before = set(sys.modules); import sklearn_gsgw._trimesh; "
            "print(sorted(m for m in set(sys.modules) - before if m.startswith('sklearn_gsgw')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "['sklearn_gsgw._trimesh']"
    for first, second in (("io", "mesh"), ("mesh", "io")):
        code = f"import sklearn_gsgw.{first}, sklearn_gsgw.{second}"
        subprocess.run([sys.executable, "-c", code], check=True)
    from sklearn_gsgw import io, mesh

    assert io.load_mesh.__globals__["TriMesh"] is mesh.TriMesh


@pytest.mark.parametrize("check", ["validate_mesh", "check_mesh", "repair_mesh",
                                   "compute_spectrum"])
def test_the_mesh_functions_take_arrays_as_the_estimators_do(check):
    """Before, validate_mesh((V, F)) and the others raised "AttributeError: 'tuple' object
    has no attribute 'vertices'"; LBOSpectrum took the same pair. The caller's arrays are
    not modified."""
    import sklearn_gsgw

    V, F = defective_icosphere("duplicate triangle")
    V_before, F_before = V.copy(), F.copy()
    function = getattr(sklearn_gsgw, check)
    if check == "validate_mesh":
        assert function((V, F)).count("duplicate_faces") == 1
        assert function({"vertices": V, "faces": F, "name": "d.vtk"}).name == "d.vtk"
    elif check == "repair_mesh":
        assert function((V, F))[0].n_faces == len(F) - 1
    else:
        with pytest.raises(ValueError, match=r"^mesh: 1 duplicate triangle"):
            function((V, F))
    np.testing.assert_array_equal(V, V_before)
    np.testing.assert_array_equal(F, F_before)
    with pytest.raises(TypeError, match=r"cannot interpret an object of type builtins\.int"):
        function(3)
