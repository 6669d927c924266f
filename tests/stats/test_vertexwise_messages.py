"""What VertexwiseGroupTest and ShapeModel say about input they cannot use: groups too
small (without the cross-validation hint of GroupShapeTest), non-finite shapes named by
their row, a design whose smallest p cannot reach alpha, meshes given instead of points."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from sklearn_gsgw import ShapeModel
from sklearn_gsgw.datasets import make_carpal_cohort, make_icosphere
from sklearn_gsgw.stats import GroupShapeTest, VertexwiseGroupTest

SPHERE = make_icosphere(1)  # 42 vertices


def _shapes(n, seed=0):
    rng = np.random.default_rng(seed)
    radii = 1.0 + 0.01 * rng.standard_normal((n, SPHERE.n_vertices, 1))
    return radii * np.asarray(SPHERE.vertices)


def test_a_group_of_one_is_refused_without_the_cross_validation_hint():
    Y = _shapes(3)
    with pytest.raises(ValueError) as info:
        VertexwiseGroupTest().fit(Y, ["F", "F", "M"], template=SPHERE)
    assert str(info.value) == "every group needs at least two members; group(s) ['M'] have only one"
    with pytest.raises(ValueError) as info:
        VertexwiseGroupTest().fit(Y, ["F", "F", "F"], template=SPHERE)
    assert str(info.value) == "a group test needs at least two groups; y has only 1: ['F']"
    # GroupShapeTest says the same, and what to do where it is scored under cross-validation
    with pytest.raises(ValueError) as info:
        GroupShapeTest().fit(Y.reshape(3, -1)[:, :4], ["F", "F", "M"])
    assert str(info.value) == (
        "every group needs at least two members; group(s) ['M'] have only one (under "
        "cross-validation, score the test on the whole cohort with cv=WholeDataSplit())")


def test_non_finite_shapes_are_named_by_their_row_with_the_vertices_concerned():
    Y = _shapes(8)
    Y[2] = np.nan
    Y[5, 7, 1] = np.inf
    before = Y.copy()
    with pytest.raises(ValueError) as info:
        VertexwiseGroupTest().fit(Y, ["F"] * 4 + ["M"] * 4, template=SPHERE)
    assert str(info.value) == (
        "Y[2] (42 of 42 vertices), Y[5] (1 of 42 vertices): non-finite coordinates (NaN or "
        "inf); drop those shapes (and their labels) or redo their correspondence")
    np.testing.assert_array_equal(Y, before)


@pytest.mark.parametrize(("n", "n_permutations", "message"), [
    (2, 1000, "the smallest attainable p is 0.333 (all 6 relabelings of 2 vs 2 shapes), not "
              "below alpha=0.05: no vertex can be significant; it needs more shapes per "
              "group"),
    (6, 9, "the smallest attainable p is 0.1 (n_permutations=9), not below alpha=0.05: no "
           "vertex can be significant; it needs a larger n_permutations"),
])
def test_a_design_that_cannot_reach_alpha_warns_with_its_smallest_p(n, n_permutations,
                                                                   message):
    Y, y = _shapes(2 * n), ["F"] * n + ["M"] * n
    with pytest.warns(UserWarning, match="^VertexwiseGroupTest: " + re.escape(message) + "$"):
        test = VertexwiseGroupTest(n_permutations=n_permutations, random_state=0).fit(
            Y, y, template=SPHERE)
    assert test.pvalue_corrected_.min() >= 0.05 and not test.significant_.any()
    # the floor is the design's: 3 vs 3 over its 20 relabelings reaches 0.1 only
    with pytest.warns(UserWarning, match=re.escape("smallest attainable p is 0.1 (all 20")):
        VertexwiseGroupTest().fit(_shapes(6), ["F"] * 3 + ["M"] * 3, template=SPHERE)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 4 vs 4: 70 relabelings, 2 / 70 < 0.05
        VertexwiseGroupTest().fit(_shapes(8), ["F"] * 4 + ["M"] * 4, template=SPHERE)
        # a caller that says it otherwise (the study, in its notes) turns it off
        VertexwiseGroupTest(n_permutations=n_permutations, alpha_warning=False).fit(
            Y, y, template=SPHERE)


def test_shape_model_refuses_meshes_naming_what_it_takes():
    """ShapeModel().fit(list of TriMesh) raised numpy's "float() argument must be a string
    or a real number, not 'TriMesh'"."""
    table = make_carpal_cohort(2, 2, n_vertices=102, bones=["lun"])
    expected = ("X[0]: a mesh (TriMesh), not corresponded points; ShapeModel takes shapes "
                "of shape (n, m, 3), e.g. BoneCorrespondence().fit_transform(meshes)")
    for meshes in (table["mesh"].tolist(), table["mesh"]):
        with pytest.raises(ValueError) as info:
            ShapeModel().fit(meshes)
        assert str(info.value) == expected
    with pytest.raises(ValueError, match=r"^X\[1\]: a mesh file \(b.vtk\), not corresponded"):
        ShapeModel().fit([_shapes(1)[0], "b.vtk"])
    assert ShapeModel().fit(list(_shapes(4))).n_points_ == SPHERE.n_vertices
