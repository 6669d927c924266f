"""The correspondence checks that compare a mesh with its cohort: pose and scale.

A strong group difference can make the half-turned pose fit one group's bones better than
the upright one (the synthetic trapezium, 5 + 5 subjects, ``shape_effect=0.2``: every man
is mapped turned by about 178 degrees, every woman upright, and each map passes the
per-mesh checks). The pose check must name them, the mean template must not blend their
turned maps into the mean, and a mesh in metres among millimetres must fail the scale
check.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sklearn_gsgw.correspondence import BoneCorrespondence, CorrespondenceWarning, qc
from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.mesh import TriMesh


def _turns(degrees, axes):
    return np.stack([Rotation.from_rotvec(np.radians(d) * np.asarray(a, float)
                                          / np.linalg.norm(a)).as_matrix()
                     for d, a in zip(degrees, axes, strict=True)])


def test_rotation_angles_are_the_geodesic_angles():
    rng = np.random.default_rng(0)
    R = Rotation.random(6, random_state=rng)
    reference = Rotation.random(random_state=rng)
    expected = np.degrees((reference.inv() * R).magnitude())
    np.testing.assert_allclose(qc.rotation_angles(R.as_matrix(), reference.as_matrix()),
                               expected, atol=1e-6)


def test_cohort_pose_is_the_pose_most_meshes_share():
    rotations = np.concatenate([_turns([2, 5, 9], [[1, 0, 0], [0, 1, 0], [1, 1, 0]]),
                                _turns([178, 176], [[0, 0, 1], [0, 0, 1]])])
    pose = qc.cohort_pose(rotations)
    assert qc.rotation_angles(pose[None], rotations[0])[0] < 10
    assert qc.in_cohort_pose(rotations).tolist() == [True, True, True, False, False]


def test_a_tie_goes_to_the_pose_nearest_the_template_frame():
    rotations = _turns([170, 175, 3, 6], [[0, 0, 1], [0, 0, 1], [1, 0, 0], [0, 1, 0]])
    pose = qc.cohort_pose(rotations)
    assert qc.rotation_angles(pose[None], np.eye(3))[0] == pytest.approx(3, abs=1e-6)
    assert qc.in_cohort_pose(rotations).tolist() == [False, False, True, True]


def test_meshes_in_different_frames_share_no_pose_and_none_is_left_out():
    rotations = Rotation.random(8, random_state=1).as_matrix()
    assert qc.cohort_pose(rotations) is None
    assert qc.in_cohort_pose(rotations).all()


@pytest.fixture(scope="module")
def strong_effect():
    table = make_carpal_cohort(5, 5, n_vertices=502, random_state=0, bones=["tpm"],
                               shape_effect=0.2)
    right = table[table.side == "R"].reset_index(drop=True)
    return right.mesh.tolist(), right.sex.to_numpy()


def test_the_turned_group_is_named_and_left_out_of_the_mean(strong_effect):
    meshes, sex = strong_effect
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CorrespondenceWarning)
        model = BoneCorrespondence().fit(meshes)
    table = model.qc_
    turned = (table.pose_deviation > qc.MAX_POSE_DEVIATION).to_numpy()
    # the geometry prefers the half turn for every man: the check names exactly them
    assert turned.tolist() == (sex == "M").tolist()
    assert table.pose_deviation[~turned].max() < 10
    assert qc.qc_failures(table)["pose"].tolist() == turned.tolist()
    message = str(caught[-1].message)
    assert "5 of 10 correspondences failed" in message
    assert "degrees from the cohort's pose" in message
    # a mean blended from turned and upright maps fits the upright bones about twice as
    # badly (residual up to 0.019 instead of 0.009)
    assert table.residual[~turned].max() < 0.012
    assert model.pose_reference_.shape == (3, 3)


def test_new_meshes_are_measured_from_the_fitted_pose(strong_effect):
    meshes, sex = strong_effect
    women = [m for m, s in zip(meshes, sex, strict=True) if s == "F"]
    men = [m for m, s in zip(meshes, sex, strict=True) if s == "M"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrespondenceWarning)
        model = BoneCorrespondence().fit(women)
    _, table = model.transform_with_qc(men[:2] + women[:1])
    assert (table.pose_deviation.to_numpy() > qc.MAX_POSE_DEVIATION).tolist() == [
        True, True, False]


def test_a_mesh_in_metres_among_millimetres_fails_the_scale_check():
    table = make_carpal_cohort(3, 3, n_vertices=502, random_state=0, bones=["lun"])
    meshes = table[table.side == "R"].mesh.tolist()
    odd = meshes[2]
    meshes[2] = TriMesh(np.asarray(odd.vertices) / 1000.0, odd.faces, "in metres")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CorrespondenceWarning)
        model = BoneCorrespondence(template="medoid").fit(meshes)
    failed = qc.qc_failures(model.qc_)
    assert failed["scale"].tolist() == [False, False, True, False, False, False]
    assert model.qc_.relative_scale[2] == pytest.approx(1e-3, rel=0.2)
    message = str(caught[-1].message)
    assert "in metres (" in message
    assert f"{model.qc_.relative_scale[2]:.3g} times the cohort's median size" in message
    # the checks that divide by sqrt(area) do not see the units
    assert not failed.loc[2, ["residual", "coverage"]].any()
