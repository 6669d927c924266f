"""Acceptance of the correspondence and the vertex-wise test on the synthetic cohort.

The cohort's trapezia (``make_carpal_cohort``, 10 F + 10 M, right wrist): the template is
one subject's original mesh (2,562 vertices); every other subject is generated at its own
resolution (2,000 to 3,200 vertices: the same surface, another sphere), its vertices
shuffled and the whole mesh turned by a random angle up to 30 degrees about a random axis.
The truth of every template vertex on every subject is ``CarpalSurface.points`` at the
template vertex's direction, moved with the subject.

Why the trapezium: the part of the cohort's sex effect that is the normal component of a
rigid motion (R^2 of its least-squares fit by the normal fields of the rigid motions) is
7 % for the trapezium, but 35 % for the capitate and 53 % for the scaphoid. A surface-only
registration takes that part for a pose difference: it turns the male bones (17-19 degrees
about the long axis for the capitate) and the map error and the spurious effect follow.
benchmarks/bench_correspondence.py measures all nine bones.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import spearmanr

from sklearn_gsgw.correspondence import BoneCorrespondence
from sklearn_gsgw.datasets import carpal_shape_effect, make_carpal_cohort, make_sphere
from sklearn_gsgw.mesh import TriMesh
from sklearn_gsgw.mesh.geometry import face_areas
from sklearn_gsgw.stats import VertexwiseGroupTest

pytestmark = pytest.mark.slow

BONE = "tpm"
N_TEMPLATE = 2562


def _subject(row, n_vertices, rng, angle):
    """The subject of cohort ``row`` at ``n_vertices``, shuffled and turned; its truth
    function maps directions to points in the same (turned) frame."""
    table = make_carpal_cohort(10, 10, n_vertices, bones=[BONE])
    table = table[table.side == "R"].reset_index(drop=True)
    mesh = table.mesh[row]
    perm = rng.permutation(n_vertices)
    V = np.asarray(mesh.vertices)[perm]
    F = np.argsort(perm)[np.asarray(mesh.faces)]
    axis = rng.normal(size=3)
    R = Rotation.from_rotvec(np.radians(rng.uniform(0, angle)) * axis / np.linalg.norm(axis))
    centre = V.mean(axis=0)
    turned = TriMesh((V - centre) @ R.as_matrix().T + centre, F, mesh.name)
    return turned, (lambda P: (P - centre) @ R.as_matrix().T + centre)


@pytest.fixture(scope="module")
def synthetic():
    rng = np.random.default_rng(0)
    base = make_carpal_cohort(10, 10, N_TEMPLATE, bones=[BONE], truth=True)
    base = base[base.side == "R"].reset_index(drop=True)
    template = base.mesh[0]
    directions = np.asarray(make_sphere(N_TEMPLATE).vertices)
    meshes, truths = [template], [base.truth[0].points(directions)]
    for row in range(1, len(base)):
        mesh, move = _subject(row, int(rng.integers(2000, 3200)), rng, 30.0)
        meshes.append(mesh)
        truths.append(move(base.truth[row].points(directions)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # synthetic bones are near-symmetric: ambiguity
        points = BoneCorrespondence(template=template).fit_transform(meshes)
    errors = np.array([np.linalg.norm(p - t, axis=1).mean()
                       / np.sqrt(face_areas(np.asarray(m.vertices), np.asarray(m.faces)).sum())
                       for p, t, m in zip(points, truths, meshes, strict=True)])
    return {"points": points, "errors": errors, "sex": base.sex.to_numpy(),
            "template": template, "effect": carpal_shape_effect(BONE, directions)[1]}


def test_correspondence_error_on_the_synthetic_cohort(synthetic):
    errors = synthetic["errors"]
    assert errors.mean() <= 0.03, errors.round(3)
    assert errors.max() <= 0.06, errors.round(3)
    assert errors[0] < 1e-9  # the template maps onto itself


def test_vertexwise_test_localises_the_true_effect_under_computed_maps(synthetic):
    test = VertexwiseGroupTest(n_permutations=1000, random_state=0).fit(
        synthetic["points"], synthetic["sex"], template=synthetic["template"])
    truth = synthetic["effect"]
    region = np.abs(truth) >= np.quantile(np.abs(truth), 0.85)
    near_zero = np.abs(truth) <= 0.1 * np.abs(truth).max()
    assert test.significant_[region].mean() >= 0.85
    assert test.significant_[near_zero].mean() <= 0.05
    assert spearmanr(test.effect_, truth)[0] >= 0.85
