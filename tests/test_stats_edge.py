"""GroupShapeTest edge cases: equal group means, extreme separation, huge or exhausted
permutation counts, chunked streaming, memory errors (issue 15, item 7 and item 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from sklearn_gsgw.stats import GroupShapeTest, draw_permutations, permuted_statistics
from sklearn_gsgw.stats import manova as manova_module
from sklearn_gsgw.stats import permutation as permutation_module


def equal_means(sizes, n_features, seed=0):
    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(len(sizes)), sizes)
    X = rng.standard_normal((len(y), n_features))
    for g in range(len(sizes)):
        X[y == g] -= X[y == g].mean(axis=0)
    return X + 3.0, y


@pytest.mark.parametrize("sizes", [(6, 7), (5, 5, 6)], ids=["2groups", "3groups"])
@pytest.mark.parametrize("test", ["manova", "permanova"])
def test_equal_group_means_give_p_one(sizes, test):
    X, y = equal_means(sizes, 2)
    fitted = GroupShapeTest(test=test, n_permutations=99, random_state=0).fit(X, y)
    assert fitted.pvalue_ == 1.0
    assert fitted.permutation_pvalue_ == 1.0
    assert fitted.score(X, y) == 0.0
    if test == "manova":
        assert fitted.statistic_ == 1.0  # Wilks' lambda
        assert fitted.manova_["Pr > F"].eq(1.0).all()
        assert fitted.manova_.loc["Pillai's trace", "Value"] == 0.0
        assert fitted.z_ < 0  # weaker than every relabeling


def test_equal_adjusted_means_with_a_covariate_give_p_one():
    X, y = equal_means((8, 9), 2, seed=1)
    covariate = np.random.default_rng(2).standard_normal(len(y))
    covariate -= np.array([covariate[y == g].mean() for g in y])  # uncorrelated with y
    fitted = GroupShapeTest(n_permutations=50, random_state=0).fit(X, y, covariates=covariate)
    assert fitted.pvalue_ == pytest.approx(1.0, abs=1e-12)


def test_extreme_separation_keeps_p_positive_and_the_score_finite():
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1], 100)
    scores = []
    for shift in (30.0, 1e2, 1e4):
        X = rng.standard_normal((200, 3))
        X[:, 0] += shift * y
        fitted = GroupShapeTest(n_permutations=20, random_state=0).fit(X, y)
        assert fitted.pvalue_ >= np.finfo(np.float64).tiny > 0
        assert math.isfinite(fitted.log10_pvalue_) and math.isfinite(fitted.score(X, y))
        assert fitted.score(X, y) == pytest.approx(-fitted.log10_pvalue_)
        scores.append(fitted.score(X, y))
    assert scores[1] > 308 > scores[0]  # below the float range, and still ordered
    assert scores[0] < scores[1] < scores[2]


def test_f_tail_formula_matches_scipy_where_both_are_finite():
    for F, df1, df2 in [(1e5, 3, 60), (3e4, 1, 120), (1e8, 5, 30)]:
        reference = sps.f.logsf(F, df1, df2)
        assert math.isfinite(reference) and reference < -200
        assert manova_module.log_f_sf_tail(F, df1, df2) == pytest.approx(reference, rel=1e-4)
    assert manova_module.log10_f_sf(1e9, 3, 196) < -308 / 1  # scipy's logsf is -inf here
    assert math.isinf(sps.f.logsf(1e9, 3, 196))


def test_huge_n_permutations_enumerates_or_refuses():
    # n = 8 in two groups of 4: 70 labelings, enumerated instead of drawing 10**8
    X, y = equal_means((4, 4), 1, seed=3)
    X[y == 1] += 0.5
    fitted = GroupShapeTest(n_permutations=10**8).fit(X, y)
    assert fitted.exact_ and fitted.n_permutations_ == 70
    assert fitted.null_distribution_.shape == (70,)
    X, y = equal_means((15, 15), 2, seed=4)
    with pytest.raises(ValueError, match=r"n_permutations=100,000,000 is too large.*762 MiB"):
        GroupShapeTest(n_permutations=10**8).fit(X, y)
    # more permutations than the 1.2e8 labelings: enumerating them is refused as well
    with pytest.raises(ValueError, match=r"155,117,520 distinct relabelings"):
        GroupShapeTest(n_permutations=10**400).fit(X, y)


def test_permutations_are_streamed_in_chunks(monkeypatch):
    X, y = equal_means((9, 10, 11), 3, seed=5)
    X[y == 2, 0] += 0.7
    whole = GroupShapeTest(n_permutations=500, random_state=4).fit(X, y)
    sizes = []
    original = permutation_module.iter_random_chunks

    def recording(*args):
        for chunk in original(*args):
            sizes.append(len(chunk))
            yield chunk

    monkeypatch.setattr(permutation_module, "_CHUNK_ENTRIES", 30 * 8 * 37)
    import sklearn_gsgw.stats.permutation as module
    monkeypatch.setattr(module, "iter_random_chunks", recording)
    chunked = GroupShapeTest(n_permutations=500, random_state=4).fit(X, y)
    # the omnibus test and the three pairwise tests draw 500 each
    assert max(sizes) < 500 and sum(sizes) == 4 * 500 and len(sizes) > 20
    np.testing.assert_array_equal(chunked.null_distribution_, whole.null_distribution_)
    assert chunked.permutation_pvalues_.equals(whole.permutation_pvalues_)
    assert chunked.pairwise_.equals(whole.pairwise_)
    # the chunks are the stream draw_permutations returns
    rng = np.random.default_rng(4)
    np.testing.assert_array_equal(np.concatenate(list(original(30, 500, rng, 37))),
                                  draw_permutations(30, 500, 4))


def test_memory_error_becomes_a_value_error_naming_the_size(monkeypatch):
    X, y = equal_means((6, 7), 2, seed=6)

    def out_of_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(manova_module, "between_eigenvalues", out_of_memory)
    message = r"out of memory \(MemoryError\) on X of shape \(13, 2\)"
    with pytest.raises(ValueError, match=message):
        GroupShapeTest(n_permutations=99).fit(X, y)


def test_z_is_nan_for_a_single_permutation_and_permanova_has_z():
    X, y = equal_means((8, 9), 2, seed=7)
    X[y == 1] += 2.0
    assert math.isnan(GroupShapeTest(n_permutations=1).fit(X, y).z_)
    fitted = GroupShapeTest(test="permanova", n_permutations=200, random_state=0).fit(X, y)
    null = fitted.null_distribution_
    assert fitted.z_ == pytest.approx((fitted.statistic_ - null.mean()) / null.std(ddof=1))


def test_permuted_statistics_identity_row_is_the_observed_table():
    X, y = equal_means((7, 8), 3, seed=8)
    X[y == 1, 1] += 1.0
    fitted = GroupShapeTest(statistic="pillai", n_permutations=5).fit(X, y)
    row = permuted_statistics(X, y, np.arange(len(y))[None]).iloc[0]
    assert row["pillai"] == pytest.approx(fitted.statistic_, rel=1e-12)
