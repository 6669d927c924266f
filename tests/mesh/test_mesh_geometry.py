"""The surface geometry of sklearn_gsgw.mesh.geometry against naive references written here
(loops over the triangles), analytic cases and the mesh checks' own computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import sklearn_gsgw
from sklearn_gsgw import correspondence, mesh
from sklearn_gsgw.datasets import make_carpal_cohort, make_icosphere
from sklearn_gsgw.mesh import enclosed_volume, validate_mesh
from sklearn_gsgw.mesh.geometry import (
    face_areas,
    face_normals,
    mirror_mesh,
    principal_axes,
    signed_volume,
    vertex_areas,
    vertex_normals,
)


@pytest.fixture(scope="module")
def bone():
    """A synthetic right capitate (not convex), faces outwards."""
    table = make_carpal_cohort(n_female=1, n_male=0, n_vertices=502, bones=["cap"])
    m = table[table.side == "R"].mesh.iloc[0]
    return np.asarray(m.vertices), np.asarray(m.faces)


def _naive_normals(V, F):
    """Face cross products (length twice the area) and their sums at each vertex, one
    triangle at a time."""
    face = np.array([np.cross(V[b] - V[a], V[c] - V[a]) for a, b, c in F])
    at_vertex = np.zeros_like(V)
    for f, corners in enumerate(F):
        for i in corners:
            at_vertex[i] += face[f]
    return face, at_vertex


def _unit(x):
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def test_areas_and_volume_match_a_loop_over_the_triangles(bone):
    V, F = bone
    face, _ = _naive_normals(V, F)
    areas = np.linalg.norm(face, axis=1) / 2
    np.testing.assert_allclose(face_areas(V, F), areas, rtol=1e-13)
    thirds = np.zeros(len(V))
    for f, corners in enumerate(F):
        thirds[corners] += areas[f] / 3
    np.testing.assert_allclose(vertex_areas(V, F), thirds, rtol=1e-13)
    assert vertex_areas(V, F).sum() == pytest.approx(validate_mesh((V, F)).surface_area,
                                                     rel=1e-12)
    volume = sum(V[a] @ np.cross(V[b], V[c]) for a, b, c in F) / 6
    assert signed_volume(V, F) == pytest.approx(volume, rel=1e-12)
    assert signed_volume(V, F) == pytest.approx(enclosed_volume(V, F), rel=1e-12)
    assert signed_volume(V, F) > 0
    assert signed_volume(V, F[:, ::-1]) == pytest.approx(-volume, rel=1e-12)


def test_normals_are_the_unit_area_weighted_normals_and_point_outwards(bone):
    V, F = bone
    face, at_vertex = _naive_normals(V, F)
    np.testing.assert_allclose(face_normals(V, F), _unit(face), atol=1e-13)
    np.testing.assert_allclose(vertex_normals(V, F), _unit(at_vertex), atol=1e-13)
    # given inwards (every triangle reversed), they are turned outwards again
    np.testing.assert_allclose(face_normals(V, F[:, ::-1]), face_normals(V, F), atol=1e-15)
    np.testing.assert_allclose(vertex_normals(V, F[:, ::-1]), vertex_normals(V, F),
                               atol=1e-15)
    # outwards: away from the centroid for most of the surface of this near-convex bone
    radial = _unit(V - V.mean(axis=0))
    assert np.mean(np.einsum("ij,ij->i", vertex_normals(V, F), radial) > 0) > 0.95


def test_degenerate_triangles_and_unused_vertices_have_zero_normals():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0], [7, 7, 7]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [0, 1, 4]])  # 4: collinear
    normals = face_normals(V, F)
    np.testing.assert_array_equal(normals[4], 0.0)
    np.testing.assert_allclose(np.linalg.norm(normals[:4], axis=1), 1.0, rtol=1e-15)
    at_vertex = vertex_normals(V, F)
    np.testing.assert_array_equal(at_vertex[5], 0.0)  # in no triangle
    assert np.isfinite(at_vertex).all()


def test_principal_axes_are_a_proper_rotation_onto_the_directions_of_spread():
    # the icosphere's vertices scatter alike in every direction (icosahedral symmetry), so
    # stretched by 6, 3 and 1 their principal axes are exactly the stretched ones
    turn = Rotation.random(random_state=2).as_matrix()
    sphere = np.asarray(make_icosphere(2).vertices)
    points = (sphere * [1.0, 6.0, 3.0]) @ turn.T + [5.0, -3.0, 8.0]
    axes = principal_axes(points)
    np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0, abs=1e-12)
    # the columns are the turned y, z and x axes (longest spread first), up to sign
    np.testing.assert_allclose(np.abs(axes.T @ turn[:, [1, 2, 0]]), np.eye(3), atol=1e-12)
    spread = np.var((points - points.mean(axis=0)) @ axes, axis=0)
    assert spread[0] > spread[1] > spread[2]


def test_an_icosphere_has_radial_normals_and_the_area_of_its_triangles():
    sphere = make_icosphere(3, radius=2.0)
    V, F = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    np.testing.assert_allclose(np.einsum("ij,ij->i", vertex_normals(V, F), _unit(V)), 1.0,
                               atol=1e-3)
    assert face_areas(V, F).sum() == pytest.approx(4 * np.pi * 4.0, rel=0.02)


def test_mirror_mesh_is_one_function_wherever_it_is_imported():
    assert (correspondence.mirror_mesh is mesh.mirror_mesh is sklearn_gsgw.mirror_mesh
            is mirror_mesh)
