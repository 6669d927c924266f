"""Group shape tests: one-way MANOVA and an exact, vectorized label-permutation test.

The question of a population study -- "do the shapes of group A and group B differ?" -- is
answered by a one-way MANOVA on the (PCA-reduced) shape descriptors, confirmed by a
label-permutation test. :class:`GroupShapeTest` does both, and doubles as the last step of a
scikit-learn ``Pipeline`` whose :meth:`~GroupShapeTest.score` is ``-log10 p``, so that
``GridSearchCV`` with :class:`WholeDataSplit` ranks descriptor settings by group difference.

The maths (SSCP matrices, the four statistics, the whitening trick, the p-value floor) is in
``docs/stats.md``.
"""

from __future__ import annotations

import math
from numbers import Integral

import numpy as np
import pandas as pd
from scipy import stats as sps
from sklearn.base import BaseEstimator, _fit_context, clone
from sklearn.model_selection import BaseCrossValidator
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import _num_samples, check_is_fitted, validate_data
from statsmodels.multivariate.manova import MANOVA
from statsmodels.multivariate.multivariate_ols import multivariate_stats
from statsmodels.stats.multitest import multipletests

__all__ = [
    "GroupShapeTest",
    "WholeDataSplit",
    "correct_pvalues",
    "draw_permutations",
    "group_test_scoring",
    "make_group_test_scorer",
    "permuted_statistics",
]

STATISTICS = ("wilks", "pillai", "hotelling-lawley", "roy")

# Row labels of statsmodels' ``mv_test()`` table for each statistic.
MANOVA_ROWS = {
    "wilks": "Wilks' lambda",
    "pillai": "Pillai's trace",
    "hotelling-lawley": "Hotelling-Lawley trace",
    "roy": "Roy's greatest root",
}

# statsmodels' ``multivariate_stats`` drops eigenvalues of (E + H)^-1 H below this tolerance.
EIGENVALUE_TOL = 1e-8
# Two statistics closer than this (relative) count as tied in the permutation p-value.
TIE_RTOL = 1e-9
# Permutations are processed in chunks holding at most this many one-hot entries.
_CHUNK_ENTRIES = 1 << 22


# ---------------------------------------------------------------------------------------------
# The permutation engine
# ---------------------------------------------------------------------------------------------


def _as_generator(random_state) -> np.random.Generator:
    """A numpy Generator from None, an int, a Generator or a legacy RandomState."""
    if isinstance(random_state, np.random.Generator):
        return random_state
    if isinstance(random_state, np.random.RandomState):
        return np.random.default_rng(random_state.randint(0, 2**31 - 1, size=4))
    return np.random.default_rng(random_state)


def draw_permutations(n_samples: int, n_permutations: int, random_state=None) -> np.ndarray:
    """The label permutations :class:`GroupShapeTest` uses for a given ``random_state``.

    Row ``b`` is a uniformly random permutation of ``range(n_samples)``; permutation ``b``
    relabels sample ``i`` with the label of sample ``perm[b, i]``. Drawing is independent
    (with replacement across rows), as for a Monte-Carlo permutation test.

    Parameters
    ----------
    n_samples : int
    n_permutations : int
    random_state : None, int, numpy Generator or RandomState
        For an int seed ``s``, ``GroupShapeTest(n_permutations=B, random_state=s).fit(X, y)``
        uses exactly ``draw_permutations(len(y), B, s)``.

    Returns
    -------
    ndarray of shape (n_permutations, n_samples), dtype intp
    """
    rng = _as_generator(random_state)
    base = np.broadcast_to(np.arange(n_samples, dtype=np.intp), (n_permutations, n_samples))
    return rng.permuted(base, axis=1)


def _whiten(X: np.ndarray) -> np.ndarray:
    """Centered data in the whitened space, ``Z = Xc V S^-1 = U`` with ``Z^T Z = I``.

    Raises a ``ValueError`` when the centered X has numerical rank below its width (the
    rank of ``numpy.linalg.matrix_rank``: singular values above ``max(n, p) eps s_max``).
    """
    Xc = X - X.mean(axis=0)
    U, s, _ = np.linalg.svd(Xc, full_matrices=False)
    tol = s.max(initial=0.0) * max(Xc.shape) * np.finfo(np.float64).eps
    rank = int((s > tol).sum())
    if rank < X.shape[1]:
        raise ValueError(
            f"X is rank deficient: rank {rank} < {X.shape[1]} features after centering (some "
            f"features are linear combinations of others); reduce it first, e.g. with "
            f"PCA(n_components<={rank})"
        )
    return U


def _two_group_eigenvalues(Z, labels, counts):
    """theta and 1 - theta for two groups; ``labels`` (b, n) holds 0/1 per permutation.

    ``H_w`` has rank one: with ``s = S_0`` (group 0's whitened sum, ``S_1 = -S_0``),
    ``theta = |s|^2 (1/n_0 + 1/n_1)``. ``1 - theta``, the eigenvalue of ``E_w = I - H_w``
    along ``s``, is the within-group sum of squares of the projections ``u = Z s/|s|``.
    Computing it that way, not as a difference, keeps its relative accuracy when theta is
    close to 1 (small Wilks' lambda). Plain einsum contractions: no BLAS thread start-up.
    """
    in_first = labels == 0
    weights = in_first.astype(np.float64)
    sums = np.einsum("bn,np->bp", weights, Z)
    squared = np.einsum("bp,bp->b", sums, sums)
    theta = squared * (1.0 / counts[0] + 1.0 / counts[1])
    norms = np.sqrt(squared)
    directions = sums / np.where(norms > 0, norms, 1.0)[:, None]
    projected = np.einsum("bp,np->bn", directions, Z)
    first_sums = np.einsum("bn,bn->b", weights, projected)
    first_means = first_sums / counts[0]
    second_means = (projected.sum(axis=1) - first_sums) / counts[1]
    residuals = projected - np.where(in_first, first_means[:, None], second_means[:, None])
    complement = np.where(norms > 0, np.einsum("bn,bn->b", residuals, residuals), 1.0)
    return theta[:, None], complement[:, None]  # equal group means: theta = 0, complement 1


def _many_group_eigenvalues(Z, labels, counts):
    """theta (eigenvalues of ``M = N^-1/2 S S^T N^-1/2``, g x g) and ``1 - theta``."""
    onehot = (labels[:, None, :] == np.arange(len(counts))[None, :, None]).astype(np.float64)
    scaled_sums = (onehot @ Z) / np.sqrt(counts)[None, :, None]  # N^-1/2 S, (b, g, p)
    theta = np.linalg.eigvalsh(scaled_sums @ scaled_sums.transpose(0, 2, 1))
    return theta, 1.0 - theta


def _between_eigenvalues(Z, codes, counts, permutations) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues theta of the whitened between-group SSCP ``H_w``, and ``1 - theta``.

    With group sums ``S_g = sum_{i in g} z_i`` of the whitened rows, ``H_w = sum_g S_g S_g^T
    / n_g``; its non-zero eigenvalues are those of the g x g matrix ``M = N^-1/2 S S^T
    N^-1/2`` (rank <= g - 1 since the rows of S sum to zero). Permutations are processed in
    chunks of at most ``_CHUNK_ENTRIES`` label entries per group.

    Returns two ndarrays of shape (n_permutations, 1) for two groups, else (n_permutations, g).
    """
    n_samples, n_groups = Z.shape[0], counts.shape[0]
    compute = _two_group_eigenvalues if n_groups == 2 else _many_group_eigenvalues
    chunk = max(1, _CHUNK_ENTRIES // (n_samples * n_groups))
    parts = [compute(Z, codes[permutations[start:start + chunk]], counts)
             for start in range(0, len(permutations), chunk)]
    theta = np.concatenate([theta for theta, _ in parts])
    complement = np.concatenate([complement for _, complement in parts])
    return np.clip(theta, 0.0, 1.0), np.clip(complement, 0.0, 1.0)


def _statistics_from_eigenvalues(theta: np.ndarray, complement: np.ndarray
                                 ) -> dict[str, np.ndarray]:
    """The four MANOVA statistics from the eigenvalues theta of (E + H)^-1 H (last axis).

    ``complement`` holds ``1 - theta`` (computed directly where that is more accurate).
    Following statsmodels, eigenvalues <= ``EIGENVALUE_TOL`` are dropped, and Roy's greatest
    root is the largest eigenvalue of ``H E^-1``, i.e. ``max theta / (1 - theta)``.
    """
    keep = theta > EIGENVALUE_TOL
    with np.errstate(divide="ignore"):
        ratio = np.where(keep, theta / complement, 0.0)
    return {
        "wilks": np.prod(np.where(keep, complement, 1.0), axis=-1),
        "pillai": np.where(keep, theta, 0.0).sum(axis=-1),
        "hotelling-lawley": ratio.sum(axis=-1),
        "roy": ratio.max(axis=-1),
    }


def _encode_groups(y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    classes, codes, counts = np.unique(np.asarray(y), return_inverse=True, return_counts=True)
    return classes, codes.ravel(), counts


def permuted_statistics(X, y, permutations) -> pd.DataFrame:
    """All four MANOVA statistics for each given relabeling, by the vectorized engine.

    The total SSCP ``T = Xc^T Xc`` does not depend on the labels, so the data are whitened
    once (``Z = U`` from the thin SVD of the centered X, ``Z^T Z = I``); for each permutation
    only the whitened group sums change, and all permutations are evaluated with batched
    matrix products (in chunks to bound memory).

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features)
        Full column rank after centering (see :class:`GroupShapeTest` for the checks).
    y : array-like of shape (n_samples,)
        Group labels.
    permutations : array-like of int, shape (n_permutations, n_samples)
        Relabeling b gives sample i the label ``y[permutations[b, i]]``; the identity row
        gives the observed statistics.

    Returns
    -------
    DataFrame of shape (n_permutations, 4)
        Columns ``"wilks"``, ``"pillai"``, ``"hotelling-lawley"``, ``"roy"``.
    """
    X = np.asarray(X, dtype=np.float64)
    permutations = np.atleast_2d(np.asarray(permutations, dtype=np.intp))
    _, codes, counts = _encode_groups(y)
    Z = _whiten(X)
    statistics = _statistics_from_eigenvalues(*_between_eigenvalues(Z, codes, counts,
                                                                     permutations))
    return pd.DataFrame(statistics, columns=list(STATISTICS))


def _count_as_extreme(null: np.ndarray, observed: float, statistic: str) -> int:
    """#{null statistics at least as extreme as observed}, ties within ``TIE_RTOL`` counted."""
    slack = TIE_RTOL * abs(observed)
    if statistic == "wilks":  # small Wilks' lambda = strong group difference
        return int(np.count_nonzero(null <= observed + slack))
    return int(np.count_nonzero(null >= observed - slack))


# ---------------------------------------------------------------------------------------------
# MANOVA table and effect sizes
# ---------------------------------------------------------------------------------------------


def _manova_table(X: np.ndarray, codes: np.ndarray, n_groups: int,
                  theta: np.ndarray) -> pd.DataFrame:
    """statsmodels' one-way MANOVA of the group term, as ``mv_test()`` reports it.

    The design is intercept + treatment dummies of groups 1..g-1 and the hypothesis sets the
    dummy coefficients to zero: the same test ``MANOVA.from_formula("... ~ C(group)")``
    reports for ``C(group)``, built from arrays so column names never matter. statsmodels'
    MANOVA refuses a single feature; then its ``multivariate_stats`` (what ``mv_test`` calls)
    gets the eigenvalue ``theta = SS_between / SS_total`` directly, and Wilks' F is the
    one-way ANOVA F.
    """
    if X.shape[1] == 1:
        table = multivariate_stats(np.sort(theta.ravel()), 1, n_groups - 1,
                                   len(codes) - n_groups)
        return table.astype(np.float64)
    dummies = (codes[:, None] == np.arange(1, n_groups)[None, :]).astype(np.float64)
    exog = np.column_stack([np.ones(len(codes)), dummies])
    contrast = np.eye(n_groups)[1:]
    result = MANOVA(X, exog).mv_test([("group", contrast)])
    return result.results["group"]["stat"].astype(np.float64)


def _neg_log10_manova_p(table: pd.DataFrame, statistic: str) -> float:
    """-log10 of the F-approximation p, from log sf so that tiny p-values keep their order."""
    row = table.loc[MANOVA_ROWS[statistic]]
    return float(-sps.f.logsf(row["F Value"], row["Num DF"], row["Den DF"]) / math.log(10.0))


def _partial_eta_squared(table: pd.DataFrame, statistic: str) -> float:
    """SPSS' multivariate partial eta squared, ``df1 F / (df1 F + df2)``."""
    row = table.loc[MANOVA_ROWS[statistic]]
    num = row["Num DF"] * row["F Value"]
    return float(num / (num + row["Den DF"]))


def _mahalanobis_d2(X: np.ndarray, codes: np.ndarray) -> float:
    """Two-group Mahalanobis D^2 with the pooled within-group covariance E / (n - 2)."""
    means = np.stack([X[codes == g].mean(axis=0) for g in (0, 1)])
    within = X - means[codes]
    pooled = within.T @ within / (len(codes) - 2)
    diff = means[0] - means[1]
    return float(diff @ np.linalg.solve(pooled, diff))


# ---------------------------------------------------------------------------------------------
# The estimator
# ---------------------------------------------------------------------------------------------


class GroupShapeTest(BaseEstimator):
    """One-way MANOVA and label-permutation test of a group difference in shape descriptors.

    ``fit(X, y)`` tests H0: the mean descriptor vector is the same in every group. The
    MANOVA part is statsmodels' ``MANOVA``; the permutation part recomputes the chosen
    statistic for ``n_permutations`` random relabelings with a vectorized engine that whitens
    the data once by the (label-invariant) total SSCP matrix.

    Parameters
    ----------
    statistic : {"wilks", "pillai", "hotelling-lawley", "roy"}, default="wilks"
        Test statistic, from the eigenvalues theta of ``(E + H)^-1 H`` (E within-group,
        H between-group SSCP): Wilks' ``prod(1 - theta)`` (MATLAB's ``manova1``, small =
        strong effect), Pillai's ``sum theta``, Hotelling-Lawley ``sum theta / (1 - theta)``
        and Roy's greatest root ``max theta / (1 - theta)``.
    n_permutations : int, default=1000
        Number of random relabelings for the permutation p-value.
    score_pvalue : {"manova", "permutation"}, default="manova"
        Which p-value :meth:`score` turns into ``-log10 p``. The MANOVA p is continuous; the
        permutation p is exact under exchangeability but cannot go below
        ``1 / (n_permutations + 1)``.
    tie_break : {"manova"} or None, default="manova"
        For ``score_pvalue="permutation"``: break ties between equal permutation p-values
        (the floor in particular) by the MANOVA p-value, adding less than a tenth of the gap
        between two attainable permutation p-values to the score (see :meth:`score`).
        ``None`` scores the plain ``-log10`` of the permutation p.
    random_state : None, int, numpy Generator or RandomState, default=None
        Seed of the permutations, drawn by :func:`draw_permutations`; an int makes the
        results deterministic.

    Attributes
    ----------
    manova_ : DataFrame of shape (4, 5)
        statsmodels' table for the group term: rows ``"Wilks' lambda"``, ``"Pillai's
        trace"``, ``"Hotelling-Lawley trace"``, ``"Roy's greatest root"``; columns
        ``"Value"``, ``"Num DF"``, ``"Den DF"``, ``"F Value"``, ``"Pr > F"``.
    statistic_ : float
        Value of the chosen statistic for the observed labels.
    pvalue_ : float
        MANOVA (F-approximation) p-value of the chosen statistic.
    permutation_pvalue_ : float
        ``(1 + #{b : stat_b at least as extreme as the observed}) / (1 + n_permutations)``,
        "at least as extreme" meaning smaller for Wilks and larger otherwise, with relative
        ties within ``TIE_RTOL = 1e-9`` counted as ties.
    permutation_pvalues_ : Series of shape (4,)
        The same for each of the four statistics, on the same permutations.
    null_distribution_ : ndarray of shape (n_permutations,)
        The chosen statistic under each relabeling.
    partial_eta_squared_ : float
        Multivariate partial eta squared of the chosen statistic, ``df1 F / (df1 F + df2)``
        from ``manova_`` (SPSS convention): ``1 - Lambda^(1/t)`` for Wilks, ``V / s`` for
        Pillai, ``sigma / (1 + sigma)`` for Roy.
    mahalanobis_d2_ : float or None
        For two groups, ``(m_1 - m_2)^T S^-1 (m_1 - m_2)`` with the pooled within-group
        covariance ``S = E / (n - 2)``; None for more groups.
    classes_ : ndarray of shape (n_groups,)
        Sorted group labels.
    group_counts_ : ndarray of shape (n_groups,)
    n_groups_ : int
    n_features_in_ : int
    feature_names_in_ : ndarray of shape (``n_features_in_``,)
        Only when X has string column names.

    Notes
    -----
    Requirements on the data, each checked with a ``ValueError``: at least two groups, at
    least two members per group, finite values, no constant feature, full column rank, and
    ``n_features <= n_samples - n_groups`` (otherwise E is singular and Wilks' lambda is 0:
    reduce with ``PCA(n_components <= n_samples - n_groups)`` first).
    """

    _parameter_constraints = {
        "statistic": [StrOptions(set(STATISTICS))],
        "n_permutations": [Interval(Integral, 1, None, closed="left")],
        "score_pvalue": [StrOptions({"manova", "permutation"})],
        "tie_break": [StrOptions({"manova"}), None],
        "random_state": ["random_state", np.random.Generator],
    }

    def __init__(self, statistic="wilks", n_permutations=1000, score_pvalue="manova",
                 tie_break="manova", random_state=None):
        self.statistic = statistic
        self.n_permutations = n_permutations
        self.score_pvalue = score_pvalue
        self.tie_break = tie_break
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        tags.requires_fit = True
        return tags

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Run the MANOVA and the permutation test.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Descriptors, typically PCA scores.
        y : array-like of shape (n_samples,)
            Group labels (any hashable, sortable type).

        Returns
        -------
        self : GroupShapeTest
        """
        X, y = validate_data(self, X, y, dtype=np.float64, ensure_min_samples=2)
        classes, codes, counts = self._check_groups(y)
        self._check_features(X, n_groups=len(classes))
        Z = _whiten(X)
        observed_theta, observed_complement = _between_eigenvalues(
            Z, codes, counts, np.arange(len(codes))[None])
        if observed_complement.min() <= 1e-12:
            raise ValueError("the within-group SSCP matrix E is singular: some direction has no "
                             "within-group variation; reduce the features, e.g. with PCA")
        observed = _statistics_from_eigenvalues(observed_theta, observed_complement)
        permutations = draw_permutations(len(codes), self.n_permutations, self.random_state)
        null = _statistics_from_eigenvalues(*_between_eigenvalues(Z, codes, counts, permutations))

        self.classes_, self.group_counts_, self.n_groups_ = classes, counts, len(classes)
        # MANOVA and D^2 are invariant under invertible affine maps of the features, so
        # statsmodels gets the whitened basis: on raw descriptors whose PCA scores span many
        # orders of magnitude its rank tolerance miscounts the degrees of freedom.
        basis = Z * math.sqrt(len(codes) - 1)
        self.manova_ = _manova_table(basis, codes, len(classes), observed_theta)
        row = self.manova_.loc[MANOVA_ROWS[self.statistic]]
        self.statistic_ = float(row["Value"])
        self.pvalue_ = float(row["Pr > F"])
        self.permutation_pvalues_ = pd.Series(
            {s: (1 + _count_as_extreme(null[s], observed[s][0], s)) / (1 + self.n_permutations)
             for s in STATISTICS}, name="permutation p")
        self.permutation_pvalue_ = float(self.permutation_pvalues_[self.statistic])
        self.null_distribution_ = null[self.statistic]
        self.partial_eta_squared_ = _partial_eta_squared(self.manova_, self.statistic)
        self.mahalanobis_d2_ = _mahalanobis_d2(basis, codes) if len(classes) == 2 else None
        self._fit_data = (X, y)
        return self

    @staticmethod
    def _check_groups(y):
        if pd.isna(pd.Series(y, dtype=object)).any():
            raise ValueError("y contains missing group labels (NaN/None)")
        classes, codes, counts = _encode_groups(y)
        if len(classes) < 2:
            raise ValueError(f"a group test needs at least two groups; y has only "
                             f"{len(classes)}: {list(classes)}")
        singletons = classes[counts < 2]
        if len(singletons):
            raise ValueError(f"every group needs at least two members; group(s) "
                             f"{list(singletons)} have only one")
        return classes, codes, counts

    def _check_features(self, X, n_groups):
        names = getattr(self, "feature_names_in_", None)
        constant = np.flatnonzero(np.ptp(X, axis=0) == 0)
        if len(constant):
            which = list(names[constant]) if names is not None else constant.tolist()
            raise ValueError(f"X has constant feature(s) {which} (zero variance); drop them or "
                             f"reduce X with PCA first")
        n_samples, n_features = X.shape
        if n_features > n_samples - n_groups:
            raise ValueError(
                f"too many features for the sample size: {n_features} features but only "
                f"n_samples - n_groups = {n_samples} - {n_groups} = {n_samples - n_groups} "
                f"residual degrees of freedom, so the within-group SSCP matrix is singular "
                f"(Wilks' lambda = 0); reduce X first, e.g. with "
                f"PCA(n_components<={n_samples - n_groups})"
            )

    def _fitted_on(self, X, y) -> GroupShapeTest:
        """This estimator if it was fitted on (X, y), else a clone fitted on them."""
        check_is_fitted(self)
        X_fit, y_fit = self._fit_data
        X = validate_data(self, X, reset=False, dtype=np.float64)
        y = np.asarray(y)
        if X.shape == X_fit.shape and np.array_equal(X, X_fit) and np.array_equal(y, y_fit):
            return self
        return clone(self).fit(X, y)

    def neg_log10_pvalue(self, X, y, *, pvalue=None, statistic=None, tie_break="default"):
        """``-log10`` of a p-value of the group test on (X, y); higher = stronger difference.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)
            When (X, y) is the data the estimator was fitted on (as with
            :class:`WholeDataSplit`), the fitted results are reused; otherwise the test is
            run afresh on (X, y) with the same parameters.
        pvalue : {"manova", "permutation"} or None
            Defaults to ``score_pvalue``.
        statistic : {"wilks", "pillai", "hotelling-lawley", "roy"} or None
            Defaults to ``statistic``.
        tie_break : {"manova"}, None or "default"
            Defaults to the ``tie_break`` parameter; see :meth:`score`.

        Returns
        -------
        float
        """
        fitted = self._fitted_on(X, y)
        pvalue = self.score_pvalue if pvalue is None else pvalue
        statistic = self.statistic if statistic is None else statistic
        tie_break = self.tie_break if tie_break == "default" else tie_break
        if statistic not in STATISTICS or pvalue not in ("manova", "permutation"):
            raise ValueError(f"unknown statistic {statistic!r} or p-value {pvalue!r}")
        manova_score = _neg_log10_manova_p(fitted.manova_, statistic)
        if pvalue == "manova":
            return manova_score
        score = -math.log10(fitted.permutation_pvalues_[statistic])
        if tie_break == "manova":
            score += _tie_break_weight(fitted.n_permutations) * manova_score / (1 + manova_score)
        return float(score)

    def score(self, X, y):
        """``-log10 p`` of the group test on (X, y): higher means a stronger group difference.

        With ``score_pvalue="manova"`` the p is the F-approximation p of ``statistic``
        (computed through the log survival function, so p-values below 1e-300 still rank).
        With ``score_pvalue="permutation"`` it is the permutation p, which takes the values
        ``k / (B + 1)``, ``k = 1..B+1`` (B = ``n_permutations``): many settings of a sweep can
        sit at the floor ``1 / (B + 1)``. With ``tie_break="manova"`` the score is

            ``-log10 p_perm + delta * q / (1 + q)``, ``q = -log10 p_manova``,
            ``delta = 0.1 * log10(1 + 1 / B)``,

        so equal permutation p-values are ordered by the MANOVA p while distinct permutation
        p-values keep their order (``delta`` is a tenth of the smallest gap between two
        attainable ``-log10 p_perm``).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)

        Returns
        -------
        float
        """
        return self.neg_log10_pvalue(X, y)


def _tie_break_weight(n_permutations: int) -> float:
    return 0.1 * math.log10(1.0 + 1.0 / n_permutations)


# ---------------------------------------------------------------------------------------------
# Whole-cohort model selection
# ---------------------------------------------------------------------------------------------


class WholeDataSplit(BaseCrossValidator):
    """A single "split" whose training and test sets are both all samples.

    For population studies, where ``GridSearchCV`` should rank descriptor settings by the
    group difference measured on the whole cohort (``GridSearchCV(pipe, grid,
    cv=WholeDataSplit(), scoring=group_test_scoring(), refit=...)``). It is not a
    generalization estimate: the chosen setting is the one that separates *this* cohort best,
    and p-values of the best setting are optimistically biased by the selection (correct them,
    e.g. with :func:`correct_pvalues` over all settings, or confirm on new data).
    """

    def get_n_splits(self, X=None, y=None, groups=None):
        """Always 1."""
        return 1

    def split(self, X, y=None, groups=None):
        """Yield ``(indices, indices)`` once, with ``indices = arange(n_samples)``."""
        indices = np.arange(_num_samples(X))
        yield indices, indices

    def _iter_test_indices(self, X=None, y=None, groups=None):
        yield np.arange(_num_samples(X))

    def __repr__(self):
        return "WholeDataSplit()"


class _GroupTestScorer:
    """Callable ``scorer(estimator, X, y) -> -log10 p`` for ``GridSearchCV(scoring=...)``."""

    def __init__(self, pvalue, statistic, tie_break):
        self.pvalue = pvalue
        self.statistic = statistic
        self.tie_break = tie_break

    def __call__(self, estimator, X, y):
        final = estimator
        if hasattr(estimator, "steps"):
            final = estimator.steps[-1][1]
            if len(estimator.steps) > 1:
                X = estimator[:-1].transform(X)
        if not isinstance(final, GroupShapeTest):
            raise TypeError(f"a group-test scorer needs a GroupShapeTest or a Pipeline ending in "
                            f"one, got {type(final).__name__}")
        return final.neg_log10_pvalue(X, y, pvalue=self.pvalue, statistic=self.statistic,
                                      tie_break=self.tie_break)

    def __repr__(self):
        return (f"make_group_test_scorer(pvalue={self.pvalue!r}, statistic={self.statistic!r}, "
                f"tie_break={self.tie_break!r})")


def make_group_test_scorer(pvalue="manova", statistic=None, tie_break="manova"):
    """A scorer returning ``-log10 p`` of the group test, for ``GridSearchCV(scoring=...)``.

    Parameters
    ----------
    pvalue : {"manova", "permutation"}, default="manova"
    statistic : {"wilks", "pillai", "hotelling-lawley", "roy"} or None, default=None
        None uses the estimator's ``statistic``.
    tie_break : {"manova"} or None, default="manova"
        Only for ``pvalue="permutation"``: see :meth:`GroupShapeTest.score`.

    Returns
    -------
    callable
        ``scorer(estimator, X, y)`` where ``estimator`` is a fitted :class:`GroupShapeTest` or a
        Pipeline ending in one. The p-value is recovered as ``10 ** -score`` (exactly for the
        MANOVA p; within a relative ``1 - (1 + 1/B)^-0.1 < 0.1 / B`` with the tie-break).
    """
    if pvalue not in ("manova", "permutation"):
        raise ValueError(f"pvalue must be 'manova' or 'permutation', got {pvalue!r}")
    if statistic is not None and statistic not in STATISTICS:
        raise ValueError(f"statistic must be one of {STATISTICS} or None, got {statistic!r}")
    if tie_break not in ("manova", None):
        raise ValueError(f"tie_break must be 'manova' or None, got {tie_break!r}")
    return _GroupTestScorer(pvalue, statistic, tie_break)


def group_test_scoring(statistic=None, tie_break="manova"):
    """Scorers for multi-metric ``GridSearchCV``: both p-values of every setting in ``cv_results_``.

    Each scorer returns ``-log10 p`` (larger is better, as scikit-learn maximizes)
    of a fitted pipeline ending in :class:`GroupShapeTest`.

    Parameters
    ----------
    statistic : {"wilks", "pillai", "hotelling-lawley", "roy"} or None, default=None
        The MANOVA statistic; None keeps the test's own.
    tie_break : {"manova"} or None, default="manova"
        Passed to :func:`make_group_test_scorer` for both scorers.

    Returns
    -------
    dict
        ``{"neg_log10_p_manova": ..., "neg_log10_p_permutation": ...}``; use with
        ``refit="neg_log10_p_manova"`` (or the other key). ``cv_results_`` then holds
        ``mean_test_neg_log10_p_manova`` etc., and ``10 ** -value`` is the p-value.
    """
    return {
        "neg_log10_p_manova": make_group_test_scorer("manova", statistic, tie_break),
        "neg_log10_p_permutation": make_group_test_scorer("permutation", statistic, tie_break),
    }


# ---------------------------------------------------------------------------------------------
# Multiple comparisons
# ---------------------------------------------------------------------------------------------


def _correct_flat(values: np.ndarray, method: str, alpha: float) -> np.ndarray:
    out = np.full(values.shape, np.nan)
    finite = ~np.isnan(values)
    if finite.any():
        out[finite] = multipletests(values[finite], alpha=alpha, method=method)[1]
    return out


def correct_pvalues(pvalues, method="holm", *, alpha=0.05, axis=None):
    """Adjust a family of p-values for multiple comparisons (statsmodels ``multipletests``).

    Parameters
    ----------
    pvalues : array-like, Series or DataFrame
        p-values in [0, 1]; NaN entries (tests not run) are left out of the family and stay
        NaN.
    method : str, default="holm"
        Any method of ``statsmodels.stats.multitest.multipletests``: "holm" (family-wise
        error), "fdr_bh" (Benjamini-Hochberg false discovery rate), "bonferroni", "sidak",
        "holm-sidak", "simes-hochberg", "hommel", "fdr_by", "fdr_tsbh", "fdr_tsbky".
    alpha : float, default=0.05
        Only used by the two-stage FDR methods.
    axis : None, 0 or 1, default=None
        For 2-D input: None corrects all entries as one family; 0 each column separately;
        1 each row separately.

    Returns
    -------
    Same type and shape as ``pvalues`` (index and columns preserved), adjusted p-values.
    """
    values = np.asarray(pvalues, dtype=np.float64)
    finite = values[~np.isnan(values)]
    if np.any((finite < 0) | (finite > 1)):
        raise ValueError("p-values must lie in [0, 1]")
    if axis is None or values.ndim < 2:
        adjusted = _correct_flat(values.ravel(), method, alpha).reshape(values.shape)
    elif axis in (0, 1) and values.ndim == 2:
        adjusted = np.apply_along_axis(_correct_flat, axis, values, method, alpha)
    else:
        raise ValueError(f"axis must be None, 0 or 1 for 2-D p-values, got {axis!r}")
    if isinstance(pvalues, pd.DataFrame):
        return pd.DataFrame(adjusted, index=pvalues.index, columns=pvalues.columns)
    if isinstance(pvalues, pd.Series):
        return pd.Series(adjusted, index=pvalues.index, name=pvalues.name)
    return adjusted

