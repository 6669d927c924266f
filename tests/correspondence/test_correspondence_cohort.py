"""The synthetic cohort's ground truth: exact surfaces at any direction and resolution, and
the true normal sex effect."""

from __future__ import annotations

import numpy as np
import pytest

from sklearn_gsgw.datasets import (
    CarpalSurface,
    carpal_shape_effect,
    make_carpal_cohort,
    make_sphere,
)
from sklearn_gsgw.mesh.geometry import vertex_normals


def test_truth_column_is_optional_and_reproduces_every_mesh():
    plain = make_carpal_cohort(2, 2, 400, bones=["cap", "lun"])
    table = make_carpal_cohort(2, 2, 400, bones=["cap", "lun"], truth=True)
    assert list(table.columns) == [*plain.columns, "truth"]
    u = np.asarray(make_sphere(400).vertices)
    for mesh, surface in zip(table.mesh, table.truth, strict=True):
        assert isinstance(surface, CarpalSurface)
        assert (surface.bone, surface.side) == (mesh.name.split("_")[1], mesh.name[-1])
        np.testing.assert_allclose(surface.points(u), mesh.vertices, rtol=0, atol=1e-12)
    for a, b in zip(plain.mesh, table.mesh, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)


def test_a_subject_is_the_same_surface_at_every_resolution():
    coarse = make_carpal_cohort(2, 2, 300, bones=["sca"], truth=True)
    fine = make_carpal_cohort(2, 2, 2000, bones=["sca"], truth=True)
    probe = np.random.default_rng(0).normal(size=(50, 3))
    for a, b in zip(coarse.truth, fine.truth, strict=True):
        np.testing.assert_array_equal(a.points(probe), b.points(probe))
    # and the fine mesh's vertices lie on the coarse surface's function
    u = np.asarray(make_sphere(2000).vertices)
    np.testing.assert_allclose(coarse.truth[0].points(u), fine.mesh[0].vertices, atol=1e-12)


def test_normals_agree_with_the_mesh_normals_and_point_outwards():
    table = make_carpal_cohort(1, 1, 5000, bones=["tpm"], truth=True)
    u = np.asarray(make_sphere(5000).vertices)
    for mesh, surface in zip(table.mesh, table.truth, strict=True):
        exact = surface.normals(u)
        discrete = vertex_normals(np.asarray(mesh.vertices), np.asarray(mesh.faces))
        assert np.min(np.einsum("ij,ij->i", exact, discrete)) > 0.99
        np.testing.assert_allclose(np.linalg.norm(exact, axis=1), 1.0)


def test_true_effect_is_the_normal_difference_of_the_sex_means():
    u = np.asarray(make_sphere(800).vertices)
    points, effect = carpal_shape_effect("ham", u, shape_effect=0.06)
    zero = np.zeros(21)
    male = CarpalSurface("ham", "R", 1.0, 0.03, zero, 0.0).points(u)
    female = CarpalSurface("ham", "R", 1.0, -0.03, zero, 0.0).points(u)
    normals = CarpalSurface("ham", "R", 1.0, 0.0, zero, 0.0).normals(u)
    np.testing.assert_allclose(effect, np.einsum("ij,ij->i", male - female, normals),
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(carpal_shape_effect("ham", u, shape_effect=0.0)[1], 0.0)
    left_points, left_effect = carpal_shape_effect("ham", u, side="L")
    np.testing.assert_allclose(left_points, points * [-1.0, 1.0, 1.0])
    np.testing.assert_allclose(left_effect, effect, rtol=1e-8)
    with pytest.raises(ValueError, match="bone must be one of"):
        carpal_shape_effect("femur", u)
    with pytest.raises(ValueError, match=r"directions must be a finite \(k, 3\) array"):
        carpal_shape_effect("ham", u[:, :2])
