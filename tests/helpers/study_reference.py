"""Independent references for a study's numbers: each row's MANOVA p-value and each point
of its sensitivity grid recomputed from the study's own spectra and descriptor matrices with
statsmodels, and PERMANOVA's R^2 written out."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import f_oneway
from statsmodels.multivariate.manova import MANOVA

from sklearn_gsgw.descriptors import GSGWTransformer
from sklearn_gsgw.stats import RankCappedPCA

#: GroupShapeTest's statistic names -> the rows of statsmodels' ``mv_test`` table.
STATSMODELS_ROWS = {"wilks": "Wilks' lambda", "pillai": "Pillai's trace",
                    "hotelling-lawley": "Hotelling-Lawley trace", "roy": "Roy's greatest root"}


def manova_pvalue(Z, y, statistic="wilks"):
    """The F-approximation p-value of statsmodels' one-way MANOVA of the columns of ``Z``
    (shape (n, p)) on the labels ``y``; for one column (statsmodels needs two), scipy's
    one-way ANOVA, which every MANOVA statistic then equals exactly."""
    Z, y = np.asarray(Z), np.asarray(y)
    if Z.shape[1] == 1:
        return float(f_oneway(*(Z[y == g, 0] for g in np.unique(y))).pvalue)
    columns = [f"z{j}" for j in range(Z.shape[1])]
    data = pd.DataFrame(Z, columns=columns).assign(group=y.astype(str))
    table = MANOVA.from_formula(" + ".join(columns) + " ~ C(group)", data).mv_test()
    return float(table.results["C(group)"]["stat"].loc[STATSMODELS_ROWS[statistic], "Pr > F"])


def bone_side_rows(result, side, bone):
    """Positions in ``result.meta`` (and ``result.spectra``) of one bone-side's meshes,
    ordered by subject."""
    meta = result.meta
    rows = np.flatnonzero((meta["side"] == side).to_numpy() & (meta["bone"] == bone).to_numpy())
    return rows[np.argsort(meta["subject"].to_numpy()[rows].astype(str), kind="stable")]


def study_manova_pvalue(result, row, group_column="sex"):
    """The MANOVA p-value of one row of ``result.results`` (a study without covariates):
    the row's descriptor matrix, PCA to the row's ``n_components``, statsmodels' MANOVA."""
    rows = bone_side_rows(result, row["side"], row["bone"])
    X = result.features[row["descriptor"]][rows]
    Z = RankCappedPCA(n_components=int(row["n_components"])).fit_transform(X)
    statistic = result.parameters.get("statistic", "wilks")
    return manova_pvalue(Z, result.meta[group_column].to_numpy()[rows], statistic)


def sensitivity_pvalues(result, side, bone, group_column="sex"):
    """The study's sensitivity grid of one bone-side recomputed point by point: the seed
    GSGW at that resolution and eigenvalue count, PCA of the study's size (``"auto"``
    computed here from its rule) capped at n - g (and at the matrix's rank), statsmodels'
    MANOVA p; a DataFrame laid out as ``result.sensitivity``."""
    rows = bone_side_rows(result, side, bone)
    spectra = [result.spectra[i] for i in rows]
    y = result.meta[group_column].to_numpy()[rows]
    asked, v = result.parameters["n_components"], len(rows) - len(np.unique(y))
    if asked == "auto":  # two groups: the most p <= 10 whose F keeps v - p + 1 >= 5 df
        assert len(np.unique(y)) == 2
        asked = max(1, min(10, v - 4))
    n_components = min(asked, v)
    statistic = result.parameters.get("statistic", "wilks")
    grid = result.sensitivity

    def pvalue(resolution, n_eigs):
        X = GSGWTransformer(resolution=resolution, n_eigs=n_eigs).fit_transform(spectra)
        return manova_pvalue(RankCappedPCA(n_components=n_components).fit_transform(X), y,
                             statistic)

    return pd.DataFrame([[pvalue(r, k) for k in grid.columns] for r in grid.index],
                        index=grid.index, columns=grid.columns)


def permanova_r2(X, y):
    """R^2 of the Euclidean PERMANOVA of ``X`` (shape (n, p)) on ``y``: 1 - SS_within /
    SS_total, the squared distances to the group means and to the grand mean."""
    X, y = np.asarray(X, dtype=np.float64), np.asarray(y)
    total = np.sum((X - X.mean(axis=0)) ** 2)
    within = sum(np.sum((X[y == g] - X[y == g].mean(axis=0)) ** 2) for g in np.unique(y))
    return 1.0 - within / total
