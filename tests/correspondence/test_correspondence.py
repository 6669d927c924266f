"""Unit tests of sklearn_gsgw.correspondence: mirroring, Procrustes, ICP, the estimator."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pandas as pd
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils import estimator_checks as sk

from sklearn_gsgw.correspondence import (
    BoneCorrespondence,
    CorrespondenceWarning,
    mirror_mesh,
    pairwise,
    qc,
    rigid,
)
from sklearn_gsgw.correspondence._geometry import boundary_edges, closest_points, decimate
from sklearn_gsgw.datasets import make_carpal_cohort, make_icosphere
from sklearn_gsgw.mesh import TriMesh
from sklearn_gsgw.mesh.geometry import signed_volume, vertex_areas, vertex_normals
from sklearn_gsgw.procrustes import Similarity, similarity_procrustes
from tests.helpers.icp import similarity_icp


@pytest.fixture(scope="module")
def bones():
    table = make_carpal_cohort(3, 3, 600, bones=["tpm"])
    return table[table.side == "R"].mesh.tolist(), table[table.side == "L"].mesh.tolist()


def _moved(mesh, rotation, scale=1.0, shift=(0.0, 0.0, 0.0), name=None):
    V = np.asarray(mesh.vertices)
    centre = V.mean(axis=0)
    return TriMesh(scale * (V - centre) @ rotation.T + centre + np.asarray(shift), mesh.faces,
                   name or mesh.name)


# --------------------------------------------------------------------------- geometry


def test_mirror_mesh_negates_x_reverses_faces_and_keeps_the_volume_positive(bones):
    right = bones[0][0]
    left = mirror_mesh(right)
    np.testing.assert_array_equal(left.vertices[:, 0], -right.vertices[:, 0])
    np.testing.assert_array_equal(left.vertices[:, 1:], right.vertices[:, 1:])
    np.testing.assert_array_equal(left.faces, right.faces[:, ::-1])
    volume = signed_volume(np.asarray(right.vertices), np.asarray(right.faces))
    assert volume > 0
    assert signed_volume(np.asarray(left.vertices), np.asarray(left.faces)) == pytest.approx(
        volume, rel=1e-12)
    assert left.name == f"{right.name} (mirrored)"
    assert mirror_mesh(right, axis=2, name="z").vertices[0, 2] == -right.vertices[0, 2]
    with pytest.raises(ValueError, match="axis must be 0, 1 or 2"):
        mirror_mesh(right, axis=3)


def test_the_cohort_left_wrist_is_the_mirror_of_the_right_up_to_the_asymmetry():
    table = make_carpal_cohort(1, 1, 300, bones=["cap"], asymmetry=0.0)
    left, right = table[table.side == "L"].mesh.iloc[0], table[table.side == "R"].mesh.iloc[0]
    back = mirror_mesh(left)
    np.testing.assert_allclose(back.vertices, right.vertices, rtol=0, atol=1e-9 * 30)
    np.testing.assert_array_equal(back.faces, right.faces)


def test_decimate_keeps_a_closed_mesh_on_the_surface():
    sphere = make_icosphere(4, radius=3.0)
    V, F = decimate(np.asarray(sphere.vertices), np.asarray(sphere.faces), 600)
    assert 590 <= len(V) <= 610
    assert boundary_edges(F) == 0
    np.testing.assert_allclose(np.linalg.norm(V, axis=1), 3.0, rtol=2e-3)
    assert signed_volume(V, F) > 0
    same = decimate(np.asarray(sphere.vertices), np.asarray(sphere.faces), 5000)
    assert same[0] is not None and len(same[0]) == sphere.n_vertices


def test_closest_points_lie_on_the_surface_at_the_right_distance():
    sphere = make_icosphere(3)
    V, F = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    P = np.array([2.0 * V[0], 3.5 * V[7]])  # outside, on the rays of two vertices
    distances, faces, points = closest_points(P, V, F)
    np.testing.assert_allclose(distances, [1.0, 2.5], rtol=1e-12)
    np.testing.assert_allclose(points, V[[0, 7]], atol=1e-12)
    assert 0 in F[faces[0]] and 7 in F[faces[1]]


# --------------------------------------------------------------------------- Procrustes, ICP


def test_similarity_procrustes_recovers_a_known_similarity_and_never_reflects():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 3))
    R = Rotation.random(random_state=3).as_matrix()
    Y = 2.5 * X @ R.T + [1.0, -2.0, 3.0]
    fit = similarity_procrustes(X, Y)
    assert fit.scale == pytest.approx(2.5, rel=1e-12)
    np.testing.assert_allclose(fit.rotation, R, atol=1e-12)
    np.testing.assert_allclose(fit.apply(X), Y, atol=1e-10)
    mirrored = similarity_procrustes(X, X * [-1.0, 1.0, 1.0])
    assert np.linalg.det(mirrored.rotation) == pytest.approx(1.0)
    assert similarity_procrustes(X, Y, scaling=False).scale == 1.0


@pytest.mark.parametrize("degrees", [0.0, 20.0, 35.0])
def test_registration_finds_a_turned_scaled_copy_from_the_common_frame(bones, degrees):
    mesh = bones[0][1]
    R = Rotation.from_rotvec(np.radians(degrees) * np.array([0.3, -0.5, 0.8]) / np.sqrt(0.98))
    target = _moved(mesh, R.as_matrix(), scale=1.7, shift=(3.0, 1.0, -2.0))
    fit = pairwise.register(pairwise.Surface.of(mesh.vertices, mesh.faces),
                            pairwise.Surface.of(target.vertices, target.faces))
    assert fit.transform.scale == pytest.approx(1.7, rel=1e-6)
    np.testing.assert_allclose(fit.points, target.vertices, atol=1e-6 * np.ptp(target.vertices))


def test_similarity_icp_reduces_the_residual_monotonically_to_a_fixed_point(bones):
    template, subject = bones[0][0], bones[0][2]
    V, W = np.asarray(template.vertices), np.asarray(subject.vertices)
    a, b = vertex_areas(V, np.asarray(template.faces)), vertex_areas(W, np.asarray(subject.faces))
    start = rigid.start_transform(np.eye(3), V, a, W, b, 1.0)
    trees = (cKDTree(V), cKDTree(W))
    residuals = [rigid.similarity_icp_many(V, a, W, b, [start], trees=trees, max_iter=k)[0]
                 .residual for k in (1, 2, 5, 20)]
    assert all(x >= y - 1e-12 for x, y in zip(residuals, residuals[1:], strict=False))
    assert residuals[-1] < residuals[0]


def _coarse_pair(bones):
    template, subject = bones[0][0], bones[0][2]
    T = pairwise.Surface.of(template.vertices, template.faces)
    S = pairwise.Surface.of(subject.vertices, subject.faces)
    (X, a), (Y, b) = T.points("coarse"), S.points("coarse")
    starts = [rigid.start_transform(R, X, a, Y, b, 1.1) for R in rigid.frame_starts(40.0)]
    return T, S, starts


def test_icp_of_many_starts_at_once_equals_one_start_at_a_time(bones):
    T, S, starts = _coarse_pair(bones)
    (X, a), (Y, b) = T.points("coarse"), S.points("coarse")
    trees = (T.trees["coarse"], S.trees["coarse"])
    together = rigid.similarity_icp_many(X, a, Y, b, starts, trees=trees, max_iter=15)
    assert len({round(f.residual, 6) for f in together}) > 1  # the starts differ
    for start, fit in zip(starts, together, strict=True):
        alone = similarity_icp(X, a, Y, b, start, trees=trees, max_iter=15)
        assert fit.residual == pytest.approx(alone.residual, rel=1e-12)
        np.testing.assert_allclose(fit.transform.rotation, alone.transform.rotation,
                                   atol=1e-12)
        assert fit.transform.scale == pytest.approx(alone.transform.scale, rel=1e-12)
        np.testing.assert_allclose(fit.transform.translation, alone.transform.translation,
                                   atol=1e-12)


def test_point_to_plane_of_many_starts_at_once_equals_one_at_a_time(bones):
    T, S, starts = _coarse_pair(bones)
    (X, a), (Y, b) = T.points("coarse"), S.points("coarse")
    args = (X, T.normals[T.coarse], a, Y, S.normals[S.coarse], b)
    trees = (T.trees["coarse"], S.trees["coarse"])
    together = rigid.similarity_icp_plane_many(*args, starts, trees=trees, tol=1e-3,
                                               rtol=1e-3, max_iter=8)
    for start, fit in zip(starts, together, strict=True):
        alone = rigid.similarity_icp_plane(*args, start, trees=trees, tol=1e-3, rtol=1e-3,
                                           max_iter=8)
        assert fit.residual == pytest.approx(alone.residual, rel=1e-12)
        np.testing.assert_allclose(fit.transform.apply(X), alone.transform.apply(X),
                                   atol=1e-12)
        # the residual is that of the pose returned
        check = similarity_icp(X, a, Y, b, fit.transform, trees=trees, max_iter=1)
        assert fit.residual == pytest.approx(check.residual, rel=1e-12)


def test_similarity_compose_applies_the_inner_map_first():
    rng = np.random.default_rng(4)
    first = Similarity(1.5, Rotation.random(random_state=1).as_matrix(), rng.normal(size=3))
    second = Similarity(0.3, Rotation.random(random_state=2).as_matrix(), rng.normal(size=3))
    X = rng.normal(size=(10, 3))
    np.testing.assert_allclose(second.compose(first).apply(X), second.apply(first.apply(X)),
                               atol=1e-12)


def test_point_to_plane_polish_converges_to_the_same_pose_from_different_starts(bones):
    template, subject = bones[0][0], bones[0][2]
    V, W = np.asarray(template.vertices), np.asarray(subject.vertices)
    a, b = vertex_areas(V, np.asarray(template.faces)), vertex_areas(W, np.asarray(subject.faces))
    NV, NW = vertex_normals(V, np.asarray(template.faces)), vertex_normals(W, subject.faces)
    trees = (cKDTree(V), cKDTree(W))
    poses = []
    for degrees in (-12.0, 0.0, 12.0):
        start = rigid.start_transform(Rotation.from_rotvec([np.radians(degrees), 0, 0])
                                      .as_matrix(), V, a, W, b, 1.0)
        poses.append(rigid.similarity_icp_plane(V, NV, a, W, NW, b, start, trees=trees,
                                                max_iter=100).transform)
    for pose in poses[1:]:
        assert pose.angle_to(poses[0]) < 0.05
        np.testing.assert_allclose(pose.apply(V), poses[0].apply(V), atol=1e-3)


# --------------------------------------------------------------------------- the estimator


def test_a_subject_equal_to_the_template_maps_onto_itself_whatever_its_vertex_order(bones):
    template = bones[0][0]
    rng = np.random.default_rng(2)
    perm = rng.permutation(template.n_vertices)
    shuffled = TriMesh(np.asarray(template.vertices)[perm],
                       np.argsort(perm)[np.asarray(template.faces)], "shuffled")
    turned = _moved(template, Rotation.from_rotvec([0.0, 0.4, 0.2]).as_matrix(), 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrespondenceWarning)
        model = BoneCorrespondence(template=template).fit([shuffled, turned])
        points = model.transform([shuffled, turned])
    np.testing.assert_allclose(points[0], template.vertices, atol=1e-8)
    np.testing.assert_allclose(points[1], turned.vertices, atol=1e-8 * np.ptp(turned.vertices))
    np.testing.assert_array_equal(model.template_.vertices, template.vertices)
    assert model.n_vertices_ == template.n_vertices
    assert model.template_index_ is None
    np.testing.assert_allclose(model.qc_.residual, 0.0, atol=1e-9)
    np.testing.assert_allclose(model.qc_.coverage, 1.0)
    assert model.qc_.scale.iloc[1] == pytest.approx(1e-3, rel=1e-9)


def test_qc_is_scale_invariant_and_points_scale_with_the_mesh(bones):
    rights = bones[0][:3]
    in_metres = [TriMesh(np.asarray(m.vertices) * 1e-3, m.faces, m.name) for m in rights]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrespondenceWarning)
        mm = BoneCorrespondence(template=rights[0]).fit(rights)
        m = BoneCorrespondence(template=in_metres[0]).fit(in_metres)
    np.testing.assert_allclose(m.transform(in_metres), 1e-3 * mm.transform(rights),
                               rtol=0, atol=1e-9)
    columns = ["residual", "ambiguity", "coverage", "scale", "rotation_degrees"]
    pd.testing.assert_frame_equal(m.qc_[columns], mm.qc_[columns], rtol=1e-6, atol=1e-9)


def test_a_left_bone_given_as_a_right_one_is_flagged_and_named(bones):
    rights, lefts = bones
    with pytest.warns(CorrespondenceWarning, match=r"90001_tpm_L \(mirrored\?, .*residual "):
        model = BoneCorrespondence(template=rights[0]).fit([rights[1], lefts[0]])
    assert model.qc_.orientation_ok.tolist() == [True, False]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrespondenceWarning)
        mirrored = BoneCorrespondence(template=rights[0]).fit([mirror_mesh(lefts[0])])
    assert mirrored.qc_.orientation_ok.tolist() == [True]


def test_qc_warning_false_leaves_the_failed_checks_to_qc(bones):
    rights, lefts = bones
    with warnings.catch_warnings():
        warnings.simplefilter("error", CorrespondenceWarning)
        model = BoneCorrespondence(template=rights[0], qc_warning=False).fit(
            [rights[1], lefts[0]])
    failed = qc.qc_failures(model.qc_)
    assert list(failed.columns) == ["residual", "ambiguity", "orientation", "coverage",
                                    "pose", "scale"]
    assert failed["orientation"].tolist() == [False, True]
    assert failed["orientation"].tolist() == (~model.qc_.orientation_ok).tolist()


def test_default_template_is_the_medoid_refined_into_the_mean_shape(bones):
    rights = bones[0][:4]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrespondenceWarning)
        medoid = BoneCorrespondence(template="medoid", n_vertices=400).fit(rights)
        mean = BoneCorrespondence(n_vertices=400).fit(rights)
    assert medoid.template_index_ in range(4)
    assert 390 <= medoid.template_.n_vertices <= 410
    np.testing.assert_array_equal(mean.template_.faces, medoid.template_.faces)
    assert mean.template_.name == "mean shape"
    # the mean lies between the bones: closer to each than the medoid is on average
    assert mean.qc_.residual.mean() < medoid.qc_.residual.mean()


def test_mean_template_maps_from_the_medoid_poses_as_a_full_search_would(bones):
    rights = bones[0][:5]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrespondenceWarning)
        model = BoneCorrespondence(n_vertices=400)
        reused = model.fit_transform(rights)
        searched, table = model.transform_with_qc(rights)
    # the same basin: the poses agree within the polish's stopping tolerance (a tenth of
    # a degree), and so do the points, far below the map error of the method (a few % of
    # the bone's size; a vertex near a crease may project onto its other side)
    length = np.ptp(np.asarray(rights[0].vertices), axis=0).max()
    distance = np.linalg.norm(reused - searched, axis=2)
    assert distance.mean() <= 1e-3 * length
    assert np.quantile(distance, 0.99) <= 3e-3 * length
    np.testing.assert_allclose(model.qc_.rotation_degrees, table.rotation_degrees, atol=0.1)
    columns = ["residual", "coverage", "scale"]
    pd.testing.assert_frame_equal(model.qc_[columns], table[columns], rtol=1e-2)


def test_open_and_bad_inputs_get_clear_messages(bones):
    sphere = make_icosphere(2)
    open_mesh = TriMesh(sphere.vertices, sphere.faces[1:], "cut")
    with pytest.raises(ValueError, match=r"^cut: the surface is open \(3 boundary edges\)"):
        BoneCorrespondence(template=bones[0][0]).fit([open_mesh])
    model = BoneCorrespondence(template=bones[0][0])
    for bad, message in [([], "non-empty list"), ("abc", "got a single str"),
                         (np.zeros((4, 3)), "numeric array"), (bones[0][0], "single TriMesh"),
                         (pd.DataFrame({"mesh": bones[0]}), "got a table")]:
        with pytest.raises(ValueError, match=message):
            clone(model).fit(bad)
    with pytest.raises(ValueError, match=r"^X\[1\]"):
        clone(model).fit([bones[0][1], object()])
    with pytest.raises(NotFittedError):
        model.transform(bones[0])
    with pytest.raises(ValueError, match="no-such-template.vtk"):
        BoneCorrespondence(template="no-such-template.vtk").fit(bones[0][:1])


DATA_FREE = [sk.check_estimator_cloneable, sk.check_estimator_repr,
             sk.check_no_attributes_set_in_init, sk.check_get_params_invariance,
             sk.check_set_params, sk.check_parameters_default_constructible,
             sk.check_do_not_raise_errors_in_init_or_set_params]


@pytest.mark.parametrize("check", DATA_FREE, ids=lambda c: c.__name__)
def test_sklearn_data_free_checks(check):
    check("BoneCorrespondence", BoneCorrespondence())


def test_fit_transform_equals_fit_then_transform_and_pickles(bones):
    rights = bones[0][:3]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrespondenceWarning)
        model = BoneCorrespondence(template=rights[0])
        together = clone(model).fit_transform(rights)
        fitted = clone(model).fit(rights)
        apart = fitted.transform(rights)
        restored = pickle.loads(pickle.dumps(fitted))
        np.testing.assert_array_equal(together, apart)
        np.testing.assert_array_equal(restored.transform(rights[::-1]), apart[::-1])
        np.testing.assert_array_equal(fitted.transform(rights[1:2])[0], apart[1])
        parallel = fitted.set_params(n_jobs=2).transform(rights)
    np.testing.assert_array_equal(parallel, apart)
    assert isinstance(Similarity(1.0, np.eye(3), np.zeros(3)).apply(np.ones((1, 3))),
                      np.ndarray)


def test_relative_sizes_are_length_ratios_to_the_median_and_flag_outside_the_scale_range():
    areas = [1.0, 4.0, 100.0, np.nan, 0.0]  # median of the finite positive ones: 4
    np.testing.assert_allclose(qc.relative_sizes(areas), [0.5, 1.0, 5.0, np.nan, np.nan])
    assert qc.size_outliers(areas).tolist() == [False, False, True, False, False]
    np.testing.assert_allclose(qc.relative_sizes(np.array([1.0, 4.0, 100.0]) * 1e-6),
                               [0.5, 1.0, 5.0], rtol=1e-12)  # a ratio: unit-free


def test_a_mesh_in_other_units_is_no_medoid_and_stays_out_of_the_mean_shape():
    table = make_carpal_cohort(4, 4, 302, bones=["tpm"], random_state=1, shape_effect=0.15)
    meshes = table[table.side == "R"].mesh.tolist()
    odd = BoneCorrespondence(template="medoid", n_vertices=200,
                             qc_warning=False).fit(meshes).template_index_
    others = meshes[:odd] + meshes[odd + 1:]
    metres = list(meshes)
    metres[odd] = meshes[odd].with_vertices(meshes[odd].vertices * 1e-3)  # the medoid in m
    for template in ("medoid", "mean"):
        with pytest.warns(CorrespondenceWarning, match=r"0\.00\d+ times the cohort's median"):
            fitted = BoneCorrespondence(template=template, n_vertices=200).fit(metres)
        alone = BoneCorrespondence(template=template, n_vertices=200,
                                   qc_warning=False).fit(others)
        assert fitted.template_index_ != odd
        assert metres[fitted.template_index_] is others[alone.template_index_]
        np.testing.assert_array_equal(fitted.template_.vertices, alone.template_.vertices)
        np.testing.assert_array_equal(fitted.template_.faces, alone.template_.faces)
        assert qc.qc_failures(fitted.qc_)["scale"].tolist() == [i == odd for i in range(8)]
