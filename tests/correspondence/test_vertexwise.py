"""Tests of VertexwiseGroupTest against naive references, scipy, statsmodels and the null."""

from __future__ import annotations

import itertools
import pickle
import time

import numpy as np
import pytest
import scipy.stats
import statsmodels.api as sm
from sklearn.base import clone
from sklearn.utils import estimator_checks as sk

from sklearn_gsgw.datasets import (
    carpal_shape_effect,
    make_carpal_cohort,
    make_icosphere,
    make_sphere,
)
from sklearn_gsgw.mesh.geometry import vertex_areas
from sklearn_gsgw.procrustes import generalized_procrustes
from sklearn_gsgw.stats import VertexwiseGroupTest


def _shapes(n, *, seed=0, effect=0.0, groups=None, sphere=None):
    """n deformed icospheres (162 vertices): smooth random radial fields, plus ``effect``
    times a bump on the second group."""
    sphere = sphere or make_icosphere(2)
    rng = np.random.default_rng(seed)
    u = np.asarray(sphere.vertices)
    groups = np.repeat([0, 1], n // 2) if groups is None else np.asarray(groups)
    shapes = []
    for k in range(n):
        field = u @ rng.normal(scale=0.05, size=3) + (u**2) @ rng.normal(scale=0.05, size=3)
        bump = effect * np.exp(8.0 * (u[:, 2] - 1.0)) * (groups[k] == 1)
        R = scipy.stats.special_ortho_group.rvs(3, random_state=rng)
        shapes.append(((1.0 + field + bump)[:, None] * u) @ R.T * rng.uniform(0.8, 1.2)
                      + rng.normal(size=3))
    return np.stack(shapes), groups, sphere


def test_displacements_and_t_match_scipy_and_a_naive_computation():
    Y, y, sphere = _shapes(16, effect=0.5)
    test = VertexwiseGroupTest(n_permutations=200, random_state=0).fit(Y, y, template=sphere)
    gpa = generalized_procrustes(Y)
    size = np.mean(np.sqrt(((Y - Y.mean(axis=1, keepdims=True)) ** 2).sum(axis=(1, 2))))
    np.testing.assert_allclose(test.aligned_, gpa.aligned * size, atol=1e-12)
    mean = test.aligned_.mean(axis=0)
    d = np.einsum("nmk,mk->nm", test.aligned_ - mean, test.normals_)
    np.testing.assert_allclose(test.displacement_, d, atol=1e-12)
    t = scipy.stats.ttest_ind(d[y == 1], d[y == 0], axis=0).statistic
    np.testing.assert_allclose(test.statistic_, t, rtol=1e-10)
    np.testing.assert_allclose(test.effect_, d[y == 1].mean(0) - d[y == 0].mean(0), atol=1e-12)
    # the bump at the north pole pushes the second group outwards there
    north = np.argmax(np.asarray(sphere.vertices)[:, 2])
    assert test.effect_[north] > 0.1 and test.significant_[north]


def test_outward_normals_whatever_the_template_orientation():
    Y, y, sphere = _shapes(10, effect=0.2)
    inward = type(sphere)(sphere.vertices, sphere.faces[:, ::-1], "inward")
    a = VertexwiseGroupTest(n_permutations=50, random_state=0).fit(Y, y, template=sphere)
    b = VertexwiseGroupTest(n_permutations=50, random_state=0).fit(Y, y, template=inward)
    np.testing.assert_allclose(a.normals_, b.normals_)
    np.testing.assert_allclose(a.effect_, b.effect_)
    radial = a.mean_shape_ - a.mean_shape_.mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", a.normals_, radial) > 0)


def test_exact_enumeration_matches_a_naive_max_statistic_loop():
    Y, y, sphere = _shapes(6, effect=0.3, seed=3)
    # 3 vs 3: 20 relabelings, none can reach alpha (the statistics are what is checked)
    test = VertexwiseGroupTest(n_permutations=1000, alpha_warning=False).fit(
        Y, y, template=sphere)
    assert test.exact_ and test.n_permutations_ == 20
    d = test.displacement_
    maxima, per_vertex = [], np.zeros(d.shape[1])
    observed = np.abs(scipy.stats.ttest_ind(d[y == 1], d[y == 0], axis=0).statistic)
    for chosen in itertools.combinations(range(6), 3):
        labels = np.isin(np.arange(6), chosen)
        t = np.abs(scipy.stats.ttest_ind(d[labels], d[~labels], axis=0).statistic)
        maxima.append(t.max())
        per_vertex += t >= observed * (1 - 1e-9)
    maxima = np.array(maxima)
    np.testing.assert_allclose(np.sort(test.null_max_), np.sort(maxima), rtol=1e-10)
    corrected = np.array([(maxima >= o * (1 - 1e-9)).sum() / 20 for o in observed])
    np.testing.assert_allclose(test.pvalue_corrected_, corrected)
    np.testing.assert_allclose(test.pvalue_, per_vertex / 20)
    assert np.all(test.pvalue_corrected_ >= test.pvalue_)


def test_freedman_lane_with_a_covariate_matches_statsmodels_and_a_naive_loop():
    Y, y, sphere = _shapes(5, seed=4, effect=0.2, groups=[0, 0, 1, 1, 1])
    age = np.array([31.0, 45.0, 28.0, 52.0, 39.0])
    test = VertexwiseGroupTest(n_permutations=1000).fit(Y, y, template=sphere, covariates=age)
    assert test.exact_ and test.n_permutations_ == 120
    d = test.displacement_
    X = sm.add_constant(np.column_stack([age, y]))
    fits = [sm.OLS(d[:, j], X).fit() for j in range(d.shape[1])]
    np.testing.assert_allclose(test.statistic_, [f.tvalues[2] for f in fits], rtol=1e-8)
    np.testing.assert_allclose(test.effect_, [f.params[2] for f in fits], rtol=1e-8)
    hat = X[:, :2] @ np.linalg.pinv(X[:, :2])  # the reduced model d ~ 1 + age
    fitted, resid = hat @ d, d - hat @ d
    inverse = np.linalg.pinv(X)
    maxima = []
    for perm in itertools.permutations(range(5)):
        permuted = fitted + resid[list(perm)]
        beta = inverse @ permuted
        rss = np.sum((permuted - X @ beta) ** 2, axis=0)
        se = np.sqrt(rss / 2 * np.linalg.inv(X.T @ X)[2, 2])
        maxima.append(np.abs(beta[2] / se).max())
    np.testing.assert_allclose(np.sort(test.null_max_), np.sort(maxima), rtol=1e-8)


def test_three_groups_give_f_and_pairwise_effects():
    Y, _, sphere = _shapes(12, effect=0.2)
    y = np.repeat(["a", "b", "c"], 4)
    test = VertexwiseGroupTest(n_permutations=100, random_state=0).fit(Y, y, template=sphere)
    d = test.displacement_
    f = scipy.stats.f_oneway(d[y == "a"], d[y == "b"], d[y == "c"], axis=0).statistic
    np.testing.assert_allclose(test.statistic_, f, rtol=1e-10)
    assert test.pairs_ == [("a", "b"), ("a", "c"), ("b", "c")]
    assert {type(label) for pair in test.pairs_ for label in pair} == {str}  # not np.str_
    means = {g: d[y == g].mean(axis=0) for g in "abc"}
    np.testing.assert_allclose(test.effect_[2], means["c"] - means["b"], atol=1e-12)


def test_units_do_not_change_the_statistics_and_flat_input_is_accepted():
    Y, y, sphere = _shapes(10, effect=0.2)
    mm = VertexwiseGroupTest(n_permutations=99, random_state=1).fit(Y, y, template=sphere)
    m = VertexwiseGroupTest(n_permutations=99, random_state=1).fit(
        (Y * 1e-3).reshape(10, -1), y, template=sphere)
    np.testing.assert_allclose(m.statistic_, mm.statistic_, rtol=1e-8)
    np.testing.assert_allclose(m.effect_, 1e-3 * mm.effect_, rtol=1e-8, atol=1e-15)
    np.testing.assert_array_equal(m.pvalue_corrected_, mm.pvalue_corrected_)


def test_family_wise_error_under_the_null_is_at_most_alpha():
    """300 null data sets (no group effect), 99 permutations each: P(any vertex with
    corrected p <= 0.05) <= 0.05 exactly for a valid max-statistic test, so the observed
    rate must stay below 0.05 + 2.33 Monte-Carlo standard errors (one-sided 1 %)."""
    sphere = make_icosphere(1)
    rejections = 0
    n_sets = 300
    for seed in range(n_sets):
        Y, y, _ = _shapes(12, seed=100 + seed, sphere=sphere)
        test = VertexwiseGroupTest(n_permutations=99, random_state=seed).fit(
            Y, np.random.default_rng(seed).permutation(y), template=sphere)
        rejections += bool(np.any(test.pvalue_corrected_ <= 0.05))
    rate = rejections / n_sets
    assert rate <= 0.05 + 2.33 * np.sqrt(0.05 * 0.95 / n_sets), rate
    assert rate >= 0.005  # and it is not trivially conservative


def test_true_correspondence_localises_the_cohort_effect():
    table = make_carpal_cohort(10, 10, 2562, bones=["tpm"])
    table = table[table.side == "R"].reset_index(drop=True)
    Y = np.stack([m.vertices for m in table.mesh])
    test = VertexwiseGroupTest(n_permutations=1000, random_state=0).fit(
        Y, table.sex, template=table.mesh[0])
    truth = carpal_shape_effect("tpm", make_sphere(2562).vertices)[1]
    region = np.abs(truth) >= np.quantile(np.abs(truth), 0.85)
    near_zero = np.abs(truth) <= 0.1 * np.abs(truth).max()
    assert test.significant_[region].mean() >= 0.9
    assert test.significant_[near_zero].mean() <= 0.02
    assert scipy.stats.spearmanr(test.effect_, truth)[0] >= 0.95
    assert list(test.classes_) == ["F", "M"]


def test_a_thousand_permutations_of_5000_vertices_and_40_subjects_take_seconds():
    rng = np.random.default_rng(0)
    sphere = make_sphere(5000)
    u = np.asarray(sphere.vertices)
    Y = u[None] * (1.0 + 0.05 * rng.normal(size=(40, 5000, 1)))
    start = time.perf_counter()
    VertexwiseGroupTest(n_permutations=1000, random_state=0).fit(
        Y, np.repeat([0, 1], 20), template=sphere)
    assert time.perf_counter() - start < 30.0  # a few seconds on one idle core


def test_bad_inputs_get_clear_messages():
    Y, y, sphere = _shapes(6)
    test = VertexwiseGroupTest()
    with pytest.raises(ValueError, match=r"Y must have shape \(n_samples, 162, 3\)"):
        test.fit(Y[:, :100], y, template=sphere)
    bad = Y.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        test.fit(bad, y, template=sphere)
    with pytest.raises(ValueError, match="at least two groups"):
        test.fit(Y, np.zeros(6), template=sphere)
    with pytest.raises(ValueError, match="6 shapes"):
        test.fit(Y, np.repeat([0, 1], 4), template=sphere)


@pytest.mark.parametrize("check", [sk.check_estimator_cloneable, sk.check_estimator_repr,
                                   sk.check_no_attributes_set_in_init,
                                   sk.check_get_params_invariance, sk.check_set_params,
                                   sk.check_parameters_default_constructible],
                         ids=lambda c: c.__name__)
def test_sklearn_data_free_checks(check):
    check("VertexwiseGroupTest", VertexwiseGroupTest())


def test_fit_is_deterministic_and_pickles():
    Y, y, sphere = _shapes(10, effect=0.2)
    first = VertexwiseGroupTest(n_permutations=99, random_state=3).fit(Y, y, template=sphere)
    again = clone(first).fit(Y, y, template=sphere)
    np.testing.assert_array_equal(first.null_max_, again.null_max_)
    restored = pickle.loads(pickle.dumps(first))
    np.testing.assert_array_equal(restored.pvalue_corrected_, first.pvalue_corrected_)


def _naive_clusters(t, threshold, faces):
    """Connected supra-threshold components by breadth-first search, signs apart."""
    neighbours = {i: set() for i in range(len(t))}
    for a, b, c in faces:
        for u, v in ((a, b), (b, c), (c, a)):
            neighbours[u].add(v)
            neighbours[v].add(u)
    side = np.where(t > threshold, 1, np.where(t < -threshold, -1, 0))
    seen, found = set(), []
    for start in range(len(t)):
        if side[start] == 0 or start in seen:
            continue
        component, queue = [], [start]
        seen.add(start)
        while queue:
            u = queue.pop()
            component.append(u)
            for v in neighbours[u]:
                if v not in seen and side[v] == side[u]:
                    seen.add(v)
                    queue.append(v)
        found.append(sorted(component))
    return found


def test_cluster_correction_matches_a_naive_enumeration():
    Y, y, sphere = _shapes(6, effect=0.4, seed=5)
    test = VertexwiseGroupTest(correction="cluster", cluster_threshold=2.0,
                               alpha_warning=False).fit(Y, y, template=sphere)
    assert test.exact_ and test.threshold_ == 2.0
    faces = np.asarray(sphere.faces)
    areas = vertex_areas(test.mean_shape_, faces)
    d = test.displacement_
    null = []
    for chosen in itertools.combinations(range(6), 3):
        labels = np.isin(np.arange(6), chosen)
        t = scipy.stats.ttest_ind(d[labels], d[~labels], axis=0).statistic
        null.append(max([areas[c].sum() for c in _naive_clusters(t, 2.0, faces)],
                        default=0.0))
    np.testing.assert_allclose(np.sort(test.null_extent_), np.sort(null), rtol=1e-10)
    observed = _naive_clusters(test.statistic_, 2.0, faces)
    assert sorted(map(len, observed)) == sorted(test.clusters_.n_vertices)
    for component in observed:
        label = test.cluster_labels_[component[0]]
        assert np.all(test.cluster_labels_[component] == label)
        area = areas[component].sum()
        p = np.sum(np.asarray(null) >= area * (1 - 1e-9)) / 20
        assert test.clusters_.pvalue[label] == pytest.approx(p)
        np.testing.assert_allclose(test.pvalue_corrected_[component], p)
    outside = test.cluster_labels_ < 0
    assert np.all(test.pvalue_corrected_[outside] == 1.0)


def test_cluster_correction_controls_the_family_wise_error_under_the_null():
    sphere = make_icosphere(2)
    n_sets, rejections = 150, 0
    for seed in range(n_sets):
        Y, y, _ = _shapes(12, seed=500 + seed, sphere=sphere)
        test = VertexwiseGroupTest(n_permutations=99, correction="cluster",
                                   random_state=seed).fit(Y, y, template=sphere)
        rejections += bool(np.any(test.significant_))
    rate = rejections / n_sets
    assert rate <= 0.05 + 2.33 * np.sqrt(0.05 * 0.95 / n_sets), rate


def _naive_tfce(t, faces, areas, step):
    out = np.zeros(len(t))
    for sign in (1.0, -1.0):
        h = step
        while h <= (sign * t).max():
            for component in _naive_clusters(sign * t, h, faces):
                if sign * t[component[0]] > h:
                    out[component] += sign * areas[component].sum() ** 0.5 * h**2 * step
            h += step
    return out


def test_tfce_matches_a_naive_enumeration():
    Y, y, sphere = _shapes(6, effect=0.4, seed=6)
    test = VertexwiseGroupTest(correction="tfce", tfce_step=0.25, alpha_warning=False).fit(
        Y, y, template=sphere)
    faces = np.asarray(sphere.faces)
    areas = vertex_areas(test.mean_shape_, faces)
    np.testing.assert_allclose(test.tfce_, _naive_tfce(test.statistic_, faces, areas, 0.25),
                               rtol=1e-10, atol=1e-12)
    d = test.displacement_
    null = []
    for chosen in itertools.combinations(range(6), 3):
        labels = np.isin(np.arange(6), chosen)
        t = scipy.stats.ttest_ind(d[labels], d[~labels], axis=0).statistic
        null.append(np.abs(_naive_tfce(t, faces, areas, 0.25)).max())
    np.testing.assert_allclose(np.sort(test.null_tfce_), np.sort(null), rtol=1e-10)
    expected = [(np.asarray(null) >= v * (1 - 1e-9)).sum() / 20 for v in np.abs(test.tfce_)]
    np.testing.assert_allclose(test.pvalue_corrected_, expected)


def test_tfce_controls_the_family_wise_error_under_the_null():
    sphere = make_icosphere(1)
    n_sets, rejections = 80, 0
    for seed in range(n_sets):
        Y, y, _ = _shapes(12, seed=900 + seed, sphere=sphere)
        test = VertexwiseGroupTest(n_permutations=99, correction="tfce", tfce_step=1.0,
                                   random_state=seed).fit(Y, y, template=sphere)
        rejections += bool(np.any(test.significant_))
    rate = rejections / n_sets
    assert rate <= 0.05 + 2.33 * np.sqrt(0.05 * 0.95 / n_sets), rate
