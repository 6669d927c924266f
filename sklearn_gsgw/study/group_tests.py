"""The per-bone-side group tests of the study: plan, PCA, GroupShapeTest, seeds.

:func:`plan_tests` turns the descriptor matrices into one :class:`PlannedTest` per
(side, bone, descriptor); :func:`run_test` runs one of them, with the dispersion test
beside it, and returns its :class:`Outcome`; :func:`pairwise_table` stacks the pairwise
tests of three or more groups.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..stats import MANOVA_ROWS, DispersionTest, GroupShapeTest, max_manova_features
from ..stats.design import encode_covariates
from ..stats.design import model_formula as _formula
from ..stats.manova import f_approximation
from ..stats.rank_capped_pca import RankCappedPCA
from .names import bone_label, ordered_bones, ordered_sides, side_label

__all__ = ["ALPHA", "AUTO_N_COMPONENTS", "MIN_DEN_DF", "TESTS", "Outcome", "PlannedTest",
           "auto_n_components", "dispersion_check", "model_formula", "n_components_cap",
           "plan_tests", "run_test", "testability"]

#: ``run_study(test=...)``: the MANOVA after PCA, or PERMANOVA on the descriptor matrix.
TESTS = ("manova", "permanova")

#: Fewest subjects per group for a test.
MIN_GROUP_SIZE = 2

#: Significance level of the report's marks and of the dispersion warning.
ALPHA = 0.05

#: A MANOVA whose F has fewer denominator degrees of freedom than this is flagged
#: (``few_df``, ``[df]``): its p then rests on multivariate normality with almost nothing
#: left to estimate the within-group covariance (one outlying subject can decide it), and
#: its critical value is large (F(0.95; 4, 4) = 6.4, F(0.95; 4, 1) = 225, against 2.4 in
#: the limit). ``n_components="auto"`` keeps at least this many.
MIN_DEN_DF = 5

#: ``n_components="auto"`` takes at most this many PCA components.
AUTO_N_COMPONENTS = 10

#: The dispersion warning's imbalance: the largest group has at least this many times the
#: members of the smallest (:meth:`~sklearn_gsgw.stats.DispersionTest.imbalance_warning`).
IMBALANCE_RATIO = 1.5


@dataclass(frozen=True, eq=False)
class PlannedTest:
    """One (side, bone, descriptor) test of the study, as planned before it runs.

    Attributes
    ----------
    side, bone, descriptor : str
    rows : ndarray of int, shape (n,)
        Positions of the bone-side's meshes in the study's ``meta``, ordered by subject.
    y : ndarray of shape (n,)
        Their group labels.
    n_groups : int
    group_sizes : str
        ``"F:10;M:10"``: each label and its count.
    n_components : int
        The PCA size after the ``n - g - c`` cap; 0 for PERMANOVA and for an untestable
        bone-side.
    note : str
        Why the bone-side cannot be tested, or the PCA cap; ``""`` when neither.
    testable : bool
        False: the test is not run and its row of ``results`` has NaN p-values.
    """

    side: str
    bone: str
    descriptor: str
    rows: np.ndarray
    y: np.ndarray
    n_groups: int
    group_sizes: str
    n_components: int
    note: str
    testable: bool

    @property
    def where(self) -> str:
        """``"Right wrist, Capitate"``: the bone-side as the notes name it."""
        return f"{side_label(self.side)}, {bone_label(self.bone)}"


@dataclass(frozen=True, eq=False)
class Outcome:
    """What one test gave (see ``StudyResult.results`` for the columns).

    ``n_components`` is the PCA size used (0 without PCA) and ``rank`` the numerical rank
    of the descriptor matrix (None without PCA); ``manova_p`` and ``r2`` are NaN where the
    test has none; ``pairwise`` is the test's ``pairwise_`` table (three or more groups).
    ``exact``, ``n_relabelings`` and ``min_p`` describe the permutation test
    (``GroupShapeTest.exact_``, ``n_permutations_``, ``min_permutation_pvalue_``);
    ``f_value``, ``df_num``, ``df_den`` are the F of the test (the chosen statistic's F
    approximation, or the pseudo-F) and its degrees of freedom, ``df_resid`` is
    ``n - g - c``. ``dispersion_p`` is the PERMDISP p on the same features (NaN when it
    could not run), ``dispersion_note`` why it could not run, and ``dispersion_warning``
    the imbalance warning of :class:`~sklearn_gsgw.stats.DispersionTest` (``""`` when none).
    """

    n_components: int
    rank: int | None
    statistic: float
    manova_p: float
    permutation_p: float
    z: float
    r2: float
    pairwise: object = None
    exact: bool = False
    n_relabelings: int = 0
    min_p: float = np.nan
    f_value: float = np.nan
    df_num: float = np.nan
    df_den: float = np.nan
    df_resid: int = 0
    partial_eta2: float = np.nan
    dispersion_p: float = np.nan
    dispersion_note: str = ""
    dispersion_warning: str = ""


def model_formula(group_column: str, covariates=()) -> str:
    """The model of every test, ``"shape ~ age + height + sex"``, with the study's group
    column as the group term."""
    return _formula(covariates, group=group_column)


def _covariate_columns(meta, rows, covariates) -> tuple[int, str]:
    """Encoded covariate columns of one bone-side (a categorical covariate of L levels
    takes L - 1), or 0 and the reason it cannot be tested (e.g. constant there)."""
    if not covariates:
        return 0, ""
    try:
        encoded = encode_covariates(meta.iloc[rows][list(covariates)].reset_index(drop=True),
                                    len(rows))
    except ValueError as exc:
        return 0, f"not tested: {exc}"
    return encoded.n_columns, ""


def n_components_cap(n_components, n_samples, n_groups, n_features=None, n_covariates=0,
                     group_counts=None, statistic="wilks"):
    """PCA size allowed by the test and its statistic; PCA needs p <= features too.

    The MANOVA needs ``p <= n - g - c`` and the F approximation of ``statistic`` must be
    defined (Hotelling-Lawley with three or more groups needs one component fewer):
    :func:`~sklearn_gsgw.stats.max_manova_features`. ``c`` counts encoded covariate
    columns: a categorical covariate of L levels takes L - 1.

    With three or more groups the pairwise tests (two groups each) need
    ``p <= n_i + n_j - 2 - c`` too, for the smallest pair of ``group_counts``.
    """
    cap = min(n_components, max_manova_features(n_samples, n_groups, n_covariates, statistic))
    if group_counts is not None and len(group_counts) >= 3:
        smallest = np.sort(np.asarray(group_counts))[:2].sum()
        cap = min(cap, int(smallest) - 2 - n_covariates)
    return int(cap if n_features is None else min(cap, n_features))


def auto_n_components(n_samples: int, n_groups: int, n_covariates: int = 0,
                      statistic: str = "wilks") -> int:
    """The PCA size of ``n_components="auto"``: the most components ``p``, at most
    :data:`AUTO_N_COMPONENTS`, whose F approximation of ``statistic`` keeps at least
    :data:`MIN_DEN_DF` denominator degrees of freedom (at least 1 component).

    The F of ``p`` components has ``v - p + 1`` denominator degrees of freedom for two
    groups (``v = n - g - c``; Rao's approximation of Wilks' lambda, and the other
    statistics, for more: :func:`~sklearn_gsgw.stats.manova.f_approximation`). As ``p``
    nears ``v`` the critical F grows without bound and both the F and the permutation
    test lose their power, so a cohort of a few subjects gets fewer components than
    :data:`AUTO_N_COMPONENTS` (5 + 5 subjects: 4).

    Examples
    --------
    >>> from sklearn_gsgw.study.group_tests import auto_n_components
    >>> auto_n_components(20, 2), auto_n_components(10, 2), auto_n_components(10, 2, 1)
    (10, 4, 3)
    """
    v = n_samples - n_groups - n_covariates
    sizes = [p for p in range(1, min(AUTO_N_COMPONENTS, v) + 1)
             if f_approximation(statistic, p, n_groups - 1, v)[1] >= MIN_DEN_DF]
    return max(sizes, default=1)


def requested_n_components(n_components, n_samples: int, n_groups: int,
                           n_covariates: int = 0, statistic: str = "wilks") -> int:
    """``n_components`` itself, or :func:`auto_n_components` for ``"auto"``."""
    if n_components == "auto":
        return auto_n_components(n_samples, n_groups, n_covariates, statistic)
    return int(n_components)


def subject_rows(meta, side, bone) -> np.ndarray:
    """Row positions of one bone-side, ordered by subject (so results ignore the table order)."""
    rows = np.flatnonzero((meta["side"] == side).to_numpy() & (meta["bone"] == bone).to_numpy())
    order = np.argsort(meta["subject"].to_numpy()[rows].astype(str), kind="stable")
    return rows[order]


def bone_side_seed(entropy: int, side: str, bone: str) -> int:
    """Integer seed of one bone-side's permutations, independent of the other bone-sides."""
    key = zlib.crc32(f"{side}/{bone}".encode())
    return int(np.random.SeedSequence(entropy, spawn_key=(key,)).generate_state(1)[0])


def _untestable(labels, counts, n_samples, n_covariates) -> str:
    """Why a bone-side cannot be tested, or "" when it can."""
    sizes = ", ".join(f"{label}: {count}" for label, count in zip(labels, counts, strict=True))
    if len(labels) < 2:
        return (f"not tested: one group only ({sizes or 'no subjects'}); two or more groups "
                "are needed")
    small = [str(label) for label, count in zip(labels, counts, strict=True)
             if count < MIN_GROUP_SIZE]
    if small:
        return (f"not tested: group{'s' if len(small) > 1 else ''} {', '.join(small)} with "
                f"fewer than {MIN_GROUP_SIZE} subjects (group sizes {sizes})")
    covariates = f"{n_covariates} covariate column{'' if n_covariates == 1 else 's'}"
    if n_samples - len(labels) - n_covariates < 1:
        return (f"not tested: {n_samples} subjects leave no residual degree of freedom for "
                f"{len(labels)} groups and {covariates}")
    pair = int(np.sort(counts)[:2].sum())
    if len(labels) >= 3 and pair - 2 - n_covariates < 1:
        return (f"not tested: the smallest pair of groups ({pair} subjects) leaves its "
                f"pairwise test no residual degree of freedom with {covariates}")
    return ""


def _pca_note(k, requested, n_components, n_features, n_samples, counts, n_covariates,
              statistic) -> str:
    """The note of a test whose PCA takes fewer components than asked (or than "auto"'s
    :data:`AUTO_N_COMPONENTS`), saying why; "" otherwise."""
    n_groups = len(counts)
    df_resid = n_samples - n_groups - n_covariates
    if k and k < requested:
        pair = (f", smallest pair of groups {np.sort(counts)[:2].sum()}" if n_groups >= 3
                else "")
        defined = ("" if max_manova_features(n_samples, n_groups, n_covariates, statistic)
                   == df_resid else f", {statistic}'s F defined up to {df_resid - 1}")
        return (f"PCA components capped at {k} (n - g - c = {df_resid}{defined}{pair}, "
                f"{n_features} features)")
    if k and n_components == "auto" and k < AUTO_N_COMPONENTS:
        return (f"PCA components: {k} (auto: the most, up to {AUTO_N_COMPONENTS}, whose F "
                f"keeps {MIN_DEN_DF} denominator degrees of freedom; n - g - c = {df_resid})")
    return ""


def testability(meta, rows, y, covariates=()) -> tuple[int, str]:
    """``(n_covariates, why)`` of the subjects ``rows`` of ``meta`` in groups ``y``: the
    encoded covariate columns, and why they cannot be tested (``"not tested: ..."``: one
    group, a group of fewer than :data:`MIN_GROUP_SIZE`, no residual degree of freedom, a
    covariate that cannot be encoded there), or ``""`` when they can."""
    labels, counts = np.unique(y, return_counts=True)
    n_covariates, why = _covariate_columns(meta, rows, covariates)
    return n_covariates, why or _untestable(labels, counts, len(rows), n_covariates)


def plan_tests(meta, features, group_column, n_components, *, covariates=(),
               test="manova", statistic="wilks") -> list[PlannedTest]:
    """One :class:`PlannedTest` per (side, bone, descriptor), sides and bones in table order.

    A bone-side that cannot be tested (one group, a group of fewer than
    :data:`MIN_GROUP_SIZE`, no residual degree of freedom, a covariate that cannot be
    encoded there) gets ``testable=False`` and the reason in its note.
    """
    plan = []
    for side in ordered_sides(meta["side"]):
        for bone in ordered_bones(meta.loc[meta["side"] == side, "bone"]):
            rows = subject_rows(meta, side, bone)
            y = meta[group_column].to_numpy()[rows]
            labels, counts = np.unique(y, return_counts=True)
            n_covariates, why = testability(meta, rows, y, covariates)
            sizes = ";".join(f"{a}:{c}" for a, c in zip(labels, counts, strict=True))
            requested = (0 if why or test != "manova" else requested_n_components(
                n_components, len(rows), len(labels), n_covariates, statistic))
            for key, X in features.items():
                k = (n_components_cap(requested, len(rows), len(labels), X.shape[1],
                                      n_covariates, counts, statistic) if requested else 0)
                note = why or _pca_note(k, requested, n_components, X.shape[1], len(rows),
                                        counts, n_covariates, statistic)
                plan.append(PlannedTest(side=side, bone=bone, descriptor=key, rows=rows, y=y,
                                        n_groups=len(labels), group_sizes=sizes,
                                        n_components=k, note=note, testable=not why))
    return plan


def _f_row(test: GroupShapeTest, statistic: str) -> tuple[float, float, float]:
    """(F, numerator df, denominator df) of the fitted test: the chosen statistic's F
    approximation (MANOVA) or the pseudo-F with ``(g - 1, n - g - c)`` (PERMANOVA)."""
    if test.manova_ is not None:
        row = test.manova_.loc[MANOVA_ROWS[statistic]]
        return float(row["F Value"]), float(row["Num DF"]), float(row["Den DF"])
    n = int(test.group_counts_.sum())
    return (float(test.statistic_), float(test.n_groups_ - 1),
            float(n - test.n_groups_ - len(test.covariate_columns_)))


def dispersion_check(X, y, *, n_permutations, random_state) -> tuple[float, str, str]:
    """PERMDISP of the features a group test was run on: ``(p, note, warning)``.

    ``DispersionTest`` (spatial medians, Euclidean distances) on ``X``; the note says why
    it could not run (every group of two members, say: both are equally far from their
    centre), the warning is its :meth:`~sklearn_gsgw.stats.DispersionTest.imbalance_warning`
    at :data:`ALPHA` and :data:`IMBALANCE_RATIO`, or ``""``.
    """
    try:
        dispersion = DispersionTest(n_permutations=n_permutations,
                                    random_state=random_state).fit(X, y)
    except ValueError as exc:
        return np.nan, str(exc).removeprefix("DispersionTest: "), ""
    warning = dispersion.imbalance_warning(alpha=ALPHA, ratio=IMBALANCE_RATIO)
    return float(dispersion.pvalue_), "", warning or ""


def run_test(task) -> Outcome:
    """Run one planned test, and the dispersion test on the same features.

    ``task`` is ``(X, y, covariates, params)``: the descriptor rows of the bone-side
    (shape (n, p)), their labels, their covariate columns (a DataFrame, or None) and the
    keyword arguments ``test``, ``metric``, ``statistic``, ``n_permutations``,
    ``random_state`` of :class:`~sklearn_gsgw.stats.GroupShapeTest` plus
    ``n_components`` of the PCA before a MANOVA. The dispersion test
    (:func:`dispersion_check`) sees what the group test sees: the whitened PCA scores
    before a MANOVA, the descriptor matrix itself before a PERMANOVA; it is one-way (the
    covariates are not in it) and uses the same seed.
    """
    X, y, covariates, params = task
    test = GroupShapeTest(test=params["test"], metric=params["metric"],
                          statistic=params["statistic"], n_permutations=params["n_permutations"],
                          random_state=params["random_state"])
    n_components, rank = 0, None
    if params["test"] == "manova":
        pca = RankCappedPCA(n_components=params["n_components"])
        X = pca.fit_transform(X)
        n_components, rank = pca.n_components_, pca.rank_
    test.fit(X, y, covariates=covariates)
    f_value, df_num, df_den = _f_row(test, params["statistic"])
    dispersion_p, dispersion_note, warning = dispersion_check(
        X, y, n_permutations=params["n_permutations"], random_state=params["random_state"])
    return Outcome(
        n_components=n_components, rank=rank,
        statistic=float(test.statistic_),
        manova_p=np.nan if test.manova_ is None else float(test.pvalue_),  # PERMANOVA: none
        permutation_p=float(test.permutation_pvalue_),
        z=float(test.z_),
        r2=np.nan if test.r2_ is None else float(test.r2_),
        pairwise=test.pairwise_, exact=test.exact_, n_relabelings=test.n_permutations_,
        min_p=test.min_permutation_pvalue_, f_value=f_value, df_num=df_num, df_den=df_den,
        df_resid=int(len(y) - test.n_groups_ - len(test.covariate_columns_)),
        partial_eta2=float(test.partial_eta_squared_), dispersion_p=dispersion_p,
        dispersion_note=dispersion_note, dispersion_warning=warning)


def pairwise_table(plan, outcomes) -> pd.DataFrame | None:
    """The tests' ``pairwise_`` tables stacked, with side, bone and descriptor columns."""
    parts = []
    for p, outcome in zip(plan, outcomes, strict=True):
        pairs = outcome.pairwise if outcome is not None else None
        if pairs is not None and len(pairs):
            parts.append(pd.DataFrame(pairs).assign(
                side=p.side, bone=p.bone, descriptor=p.descriptor))
    if not parts:
        return None
    table = pd.concat(parts, ignore_index=True)
    first = ["side", "bone", "descriptor"]
    return table[first + [c for c in table.columns if c not in first]]
