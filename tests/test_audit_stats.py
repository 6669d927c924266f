"""Audit of ``sklearn_gsgw.stats``: row alignment of pandas inputs, label checks and nullable
covariates."""

import numpy as np
import pandas as pd
import pytest

from sklearn_gsgw.stats import GroupShapeTest, permuted_statistics


def _data(n=12, p=3, seed=0):
    rng = np.random.default_rng(seed)
    y = np.repeat(["a", "b"], [n // 2, n - n // 2])
    age = rng.normal(size=n) + (y == "b")
    X = rng.normal(size=(n, p)) + 0.8 * age[:, None]
    return X, y, age


# -- pandas inputs: rows are matched by position, so their indexes must agree ----------------

def test_covariates_with_reordered_index_raise_instead_of_misaligning():
    X, y, age = _data()
    index = pd.Index(range(100, 112), name="subject")
    frame = pd.DataFrame(X, index=index, columns=["pc1", "pc2", "pc3"])
    covariates = pd.DataFrame({"age": age}, index=index).iloc[::-1]  # same subjects, reversed
    with pytest.raises(ValueError, match=r"X and covariates have different row indexes "
                                         r"\(position 0: X has 100, covariates has 111\)"):
        GroupShapeTest(n_permutations=9).fit(frame, y, covariates=covariates)
    with pytest.raises(ValueError, match="X and y have different row indexes"):
        GroupShapeTest(n_permutations=9).fit(frame, pd.Series(y, index=index).iloc[::-1])
    with pytest.raises(ValueError, match="X and covariates have different row indexes"):
        permuted_statistics(frame, y, np.arange(12)[None], covariates=covariates)


def test_aligned_or_unlabelled_pandas_inputs_give_the_positional_result():
    X, y, age = _data()
    expected = GroupShapeTest(n_permutations=9).fit(X, y, covariates=age).manova_
    index = pd.Index(range(100, 112))
    frame = pd.DataFrame(X, index=index)
    for covariates in (pd.DataFrame({"age": age}, index=index),  # same labels, same order
                       pd.DataFrame({"age": age}),               # default RangeIndex: positional
                       age):                                      # no index at all
        got = GroupShapeTest(n_permutations=9).fit(frame, pd.Series(y, index=index),
                                                   covariates=covariates).manova_
        pd.testing.assert_frame_equal(got, expected, rtol=1e-12)


# -- group labels ------------------------------------------------------------------------------

def test_missing_labels_of_a_pandas_string_array_name_their_rows():
    X, y, _ = _data()
    labels = pd.array([*y[:-1], pd.NA], dtype="string")
    with pytest.raises(ValueError, match=r"missing group labels .* at rows \[11\]"):
        GroupShapeTest(n_permutations=9).fit(X, labels)
    with pytest.raises(ValueError, match=r"missing group labels .* at rows \[3\]"):
        GroupShapeTest(n_permutations=9).fit(X, np.r_[0.0, 0, 0, np.nan, 0, 0, 1, 1, 1, 1, 1, 1])


def test_labels_of_unsortable_mixed_types_are_a_clear_error():
    X, _, _ = _data()
    labels = np.array(["a"] * 6 + [1] * 6, dtype=object)
    with pytest.raises(ValueError, match=r"mix types that cannot be sorted \(\['int', 'str'\]\)"):
        GroupShapeTest(n_permutations=9).fit(X, labels)


def test_group_names_in_messages_are_plain_values():
    X, _, _ = _data()
    with pytest.raises(ValueError, match=r"group\(s\) \['b'\] have only one") as info:
        GroupShapeTest(n_permutations=9).fit(X, np.r_[["a"] * 11, ["b"]])
    assert "np.str_" not in str(info.value)


# -- covariates --------------------------------------------------------------------------------

def test_nullable_boolean_covariate_is_encoded_like_bool():
    X, y, _ = _data()
    flags = np.array([True, False, True] * 4)
    numpy_bool = GroupShapeTest(n_permutations=9).fit(X, y, covariates=pd.DataFrame({"f": flags}))
    nullable = GroupShapeTest(n_permutations=9).fit(
        X, y, covariates=pd.DataFrame({"f": pd.array(flags, dtype="boolean")}))
    assert nullable.covariate_columns_ == numpy_bool.covariate_columns_ == ["f[T.True]"]
    pd.testing.assert_frame_equal(nullable.manova_, numpy_bool.manova_, rtol=1e-12)
