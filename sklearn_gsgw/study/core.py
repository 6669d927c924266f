"""The population study: one spectrum per mesh, descriptors, and per-bone group tests.

Memory: the study keeps the ``O(k)`` :class:`~sklearn_gsgw.spectrum.SpectrumSummary`
of each mesh's spectrum (streamed from the workers), plus the full spectrum of one
example mesh for the report's figures; only with SIHKS among the descriptors does it
keep every spectrum.

:func:`run_study` is pure: it takes the tidy mesh table of
:func:`~sklearn_gsgw.datasets.make_carpal_cohort` or
:func:`~sklearn_gsgw.datasets.load_wrist_database` and returns a
:class:`StudyResult` of DataFrames and arrays. Writing files is
:mod:`sklearn_gsgw.study.report`'s job, drawing is :mod:`~sklearn_gsgw.study.plotting`'s.
"""

from __future__ import annotations

import time
import warnings
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np
import pandas as pd
from sklearn.base import (
    BaseEstimator,
    ClassNamePrefixFeaturesOutMixin,
    TransformerMixin,
    _fit_context,
)
from sklearn.utils._param_validation import Interval
from sklearn.utils.extmath import svd_flip
from sklearn.utils.validation import check_is_fitted, validate_data

from .._parallel import parallel_map
from .._version import __version__
from ..datasets import ALL_BONES
from ..descriptors.gsgw import MixedResolutionWarning
from ..spectrum import Spectrum, SpectrumSummary

__all__ = [
    "BONE_NAMES",
    "DESCRIPTORS",
    "RankCappedPCA",
    "SIDE_NAMES",
    "StudyResult",
    "run_study",
    "sensitivity_grid",
    "unit_area_spectrum",
]

#: Bone codes of the wrist database, in the order of the paper's tables, with table labels.
BONE_NAMES = {code: name.capitalize() for code, name in ALL_BONES.items()}

#: Wrist sides in the order of the paper's tables (Table 1 right, Table 2 left).
SIDE_NAMES = {"R": "Right wrist", "L": "Left wrist"}

#: Descriptor keys accepted by ``run_study(descriptors=...)`` and their column labels.
DESCRIPTORS = {
    "gsgw": "GSGW",
    "gps": "GPS",
    "gsgw_unit_area": "GSGW (unit area)",
    "gsgw_normalized": "GSGW (normalized weighting)",
    "shapedna": "Shape-DNA",
    "cshapedna": "cShape-DNA",
    "hks": "HKS",
    "wks": "WKS",
    "sihks": "SIHKS",
}

DEFAULT_DESCRIPTORS = ("gsgw", "gps", "gsgw_unit_area", "gsgw_normalized")

#: Default grid of the parameter-sensitivity heatmap (the paper's Fig. 10 axes).
DEFAULT_SENSITIVITY_RESOLUTIONS = (5, 10, 15, 20, 25, 30)
DEFAULT_SENSITIVITY_N_EIGS = None  # five counts ending at n_eigs: 11, 16, 21, 26, 31 for 31


def default_sensitivity_n_eigs(n_eigs: int) -> tuple[int, ...]:
    """Five eigenvalue counts ending at ``n_eigs``, evenly spaced (11, 16, ..., 31 for 31)."""
    step = max(1, (n_eigs - 1) // 6)
    return tuple(sorted(k for k in (n_eigs - step * i for i in range(5)) if k >= 3))


@dataclass(frozen=True, eq=False)
class StudyResult:
    """Everything :func:`run_study` computed, as plain tables and arrays.

    Attributes
    ----------
    results : DataFrame
        One row per (side, bone, descriptor) test, with columns ``side``, ``bone``,
        ``descriptor``, ``n_samples``, ``n_groups``, ``group_sizes``,
        ``n_components``, ``statistic`` (the value of the chosen MANOVA statistic),
        ``manova_p``, ``permutation_p``, the corrected p-values ``manova_p_holm``,
        ``manova_p_fdr_bh``, ``permutation_p_holm``, ``permutation_p_fdr_bh``, and
        ``note``.
    tables : dict of str to DataFrame
        Per side (``"R"``, ``"L"``): bones (full names) × (descriptor label, test)
        with test in ``{"MANOVA p", "permutation p"}``, as in the paper's tables.
    corrected : dict of str to DataFrame
        Per side: the same layout with columns (descriptor, test, method),
        method in ``{"Holm", "BH"}``. The family of one correction is the bones of
        one side for one descriptor and one test.
    meta : DataFrame
        The input table without the ``mesh`` column, one row per mesh, in the
        order of the rows of ``features`` and ``spectra``.
    features : dict of str to ndarray of shape (n_meshes, p)
        The descriptor matrix of each descriptor, rows aligned with ``meta``.
    feature_names : dict of str to ndarray of str
    spectra : list of SpectrumSummary, or list of Spectrum
        The one Laplace-Beltrami spectrum computed per mesh, kept as its ``O(k)``
        summary (eigenvalues, area, vertex count, eigenvector moments), which every
        descriptor but SIHKS accepts; full spectra when SIHKS is among the descriptors.
    sensitivity : DataFrame or None
        MANOVA p of one bone-side over resolution (rows) × number of eigenvalues
        (columns), or None when it was not computed.
    sensitivity_cv : dict or None
        ``cv_results_`` of the GridSearchCV that computed ``sensitivity``.
    parameters : dict
        Every parameter of the run, the package version and the seed.
    notes : list of str
        What was adjusted on the way (e.g. PCA components capped at n - g).
    timings : dict of str to float
        Wall time in seconds of each stage.
    example_row : int or None
        Row of ``meta`` whose full spectrum is kept: the first mesh of the
        sensitivity bone-side, else the first mesh.
    example_spectrum : Spectrum or None
        Its full spectrum (eigenvectors and mesh), for the report's figures.
    """

    results: pd.DataFrame
    tables: dict
    corrected: dict
    meta: pd.DataFrame
    features: dict
    feature_names: dict
    spectra: list
    sensitivity: pd.DataFrame | None
    sensitivity_cv: dict | None
    parameters: dict
    notes: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    example_row: int | None = None
    example_spectrum: Spectrum | None = None

    @property
    def sides(self) -> list[str]:
        """Wrist sides present, in table order."""
        return list(self.tables)


# --------------------------------------------------------------------------- spectra


def unit_area_spectrum(spectrum: Spectrum | SpectrumSummary) -> Spectrum | SpectrumSummary:
    """The spectrum of the same mesh rescaled to unit total area, without a new eigen-solve.

    A uniform scaling of the surface by ``s`` maps the eigenpairs and areas as
    ``lambda -> lambda / s**2``, ``phi -> phi / s`` (to stay A-orthonormal) and
    ``a -> a * s**2``. Unit area means ``s**2 = 1 / A`` with ``A`` the total area,
    so ``lambda' = lambda * A``, ``phi' = phi * sqrt(A)``, ``a' = a / A``.

    Parameters
    ----------
    spectrum : Spectrum or SpectrumSummary
        A summary is rescaled by :meth:`SpectrumSummary.unit_area
        <sklearn_gsgw.spectrum.SpectrumSummary.unit_area>`.

    Returns
    -------
    Spectrum or SpectrumSummary
        With ``total_area == 1`` (to round-off); the mesh, if present, is scaled too.
    """
    if isinstance(spectrum, SpectrumSummary):
        return spectrum.unit_area()
    area = spectrum.total_area
    scale = 1.0 / np.sqrt(area)
    mesh = spectrum.mesh.with_vertices(spectrum.mesh.vertices * scale) if spectrum.mesh else None
    return Spectrum(
        spectrum.eigenvalues * area,
        spectrum.eigenvectors * np.sqrt(area),
        spectrum.vertex_areas / area,
        spectrum.name,
        mesh,
    )


def _spectrum_estimator(n_eigs, *, n_jobs, cache, verbose):
    """The study's LBOSpectrum (cotangent Laplacian, Voronoi mass: the package defaults)."""
    from ..spectrum import LBOSpectrum

    return LBOSpectrum(n_eigs=n_eigs, n_jobs=n_jobs, verbose=verbose, memory=cache)


def _study_spectra(lbo, meshes, example_row, *, keep_all):
    """Per mesh its summary (streamed: the workers drop the eigenvectors), or its whole
    spectrum when ``keep_all``; and the full spectrum of ``meshes[example_row]``.

    Streaming costs the example mesh a second solve (a cache hit with ``cache``).
    """
    lbo.fit(meshes)
    if keep_all:
        spectra = lbo.transform(meshes)
        return spectra, spectra[example_row]
    summaries = lbo.map_spectra(meshes, Spectrum.summarize)
    return summaries, lbo.transform([meshes[example_row]])[0]


# --------------------------------------------------------------------------- descriptors


def _descriptor_estimator(key: str, resolution: int, n_eigs: int):
    """A fresh descriptor transformer for ``key`` (all work on given spectra)."""
    from .. import descriptors as d

    if key in ("gsgw", "gsgw_unit_area"):
        return d.GSGWTransformer(resolution=resolution, n_eigs=n_eigs, weighting="seed")
    if key == "gsgw_normalized":
        return d.GSGWTransformer(resolution=resolution, n_eigs=n_eigs, weighting="normalized")
    classes = {"gps": "GPSEmbedding", "shapedna": "ShapeDNA", "cshapedna": "CShapeDNA",
               "hks": "HKS", "wks": "WKS", "sihks": "SIHKS"}
    estimator = getattr(d, classes[key])()
    if "n_eigs" in estimator.get_params():
        estimator.set_params(n_eigs=n_eigs)
    return estimator


def _descriptor_matrices(spectra, descriptors, resolution, n_eigs):
    """Descriptor matrix and feature names for every descriptor key, from the same spectra."""
    unit = None
    features, names = {}, {}
    for key in descriptors:
        inputs = spectra
        if key == "gsgw_unit_area":
            unit = unit if unit is not None else [unit_area_spectrum(s) for s in spectra]
            inputs = unit
        estimator = _descriptor_estimator(key, resolution, n_eigs)
        with warnings.catch_warnings():
            # fitted on all bones at once, the seed weighting warns that their vertex densities
            # differ; the tests compare one bone-side at a time, and a spread within one of
            # them gets a note in run_study
            warnings.simplefilter("ignore", MixedResolutionWarning)
            X = np.asarray(estimator.fit_transform(inputs), dtype=np.float64)
        if not np.all(np.isfinite(X)):
            raise ValueError(f"descriptor {key!r} produced non-finite values")
        features[key] = X
        names[key] = np.asarray(estimator.get_feature_names_out(), dtype=object)
    return features, names


# --------------------------------------------------------------------------- tests


class RankCappedPCA(ClassNamePrefixFeaturesOutMixin, TransformerMixin, BaseEstimator):
    """Whitened PCA to ``n_components`` that keeps no more components than the numerical rank.

    Two things about descriptor matrices that matter before a MANOVA:

    - **Rank.** Descriptor matrices can have a lower rank than their width: at R = 5 the
      20 GSGW features of any cohort span only 8 dimensions (levels share their end
      scales and repeat the scaling coefficient). Components past the rank are
      round-off, and a MANOVA on them is meaningless (its within-group SSCP matrix is
      singular), so they are dropped. The rank is numerical, as in
      ``numpy.linalg.matrix_rank``: singular values of the centred data above
      ``rtol * s_max``, with ``rtol = max(n, p) * eps`` by default (the threshold of
      :class:`~sklearn_gsgw.stats.GroupShapeTest`'s own rank check).
    - **Scale.** The singular values of a GSGW matrix decay over 13 orders of magnitude
      within 18 components. MANOVA is affine invariant, so this does not change any
      statistic, and :class:`~sklearn_gsgw.stats.GroupShapeTest` hands statsmodels a
      whitened basis for that reason. The scores here are whitened too
      (``whiten=True``, as ``PCA(whiten=True)``), so the study's PCA tables are on one
      scale.

    The scores are ``(X - mean_) @ components_.T / scale_``, with ``components_`` the
    leading right singular vectors of the centred training data (signs fixed by
    ``sklearn.utils.extmath.svd_flip``, as in scikit-learn's PCA) and ``scale_`` the
    component standard deviations ``s / sqrt(n - 1)`` (ones when ``whiten=False``).

    Parameters
    ----------
    n_components : int, default=10
        Upper bound on the number of components.
    rtol : float or None, default=None
        Singular values of the centred data up to ``rtol * s_max`` count as zero;
        None means ``max(n_samples, n_features) * numpy.finfo(float).eps``.
    whiten : bool, default=True
        Scale the scores to unit variance per component.

    Attributes
    ----------
    n_components_ : int
        ``min(n_components, numerical rank)``, at least 1.
    rank_ : int
    mean_ : ndarray of shape (n_features,)
    components_ : ndarray of shape (``n_components_``, n_features)
    singular_values_ : ndarray of shape (``n_components_``,)
    scale_ : ndarray of shape (``n_components_``,)
    n_features_in_ : int
    feature_names_in_ : ndarray of shape (``n_features_in_``,)
        Only when X has string column names.
    """

    _parameter_constraints = {
        "n_components": [Interval(Integral, 1, None, closed="left")],
        "rtol": [Interval(Real, 0, None, closed="left"), None],
        "whiten": ["boolean"],
    }

    def __init__(self, n_components=10, rtol=None, whiten=True):
        self.n_components = n_components
        self.rtol = rtol
        self.whiten = whiten

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Fit on X of shape (n_samples, n_features); returns self."""
        X = validate_data(self, X, dtype=np.float64)
        self.mean_ = X.mean(axis=0)
        U, s, Vt = np.linalg.svd(X - self.mean_, full_matrices=False)
        U, Vt = svd_flip(U, Vt, u_based_decision=False)
        rtol = max(X.shape) * np.finfo(np.float64).eps if self.rtol is None else self.rtol
        self.rank_ = int(np.count_nonzero(s > rtol * s.max(initial=0.0)))
        self.n_components_ = int(max(1, min(self.n_components, self.rank_)))
        self.components_ = Vt[: self.n_components_]
        self.singular_values_ = s[: self.n_components_]
        scale = self.singular_values_ / np.sqrt(max(X.shape[0] - 1, 1))
        self.scale_ = np.where(scale > 0, scale, 1.0) if self.whiten else np.ones_like(scale)
        return self

    def transform(self, X):
        """PCA scores, ndarray of shape (n_samples, ``n_components_``)."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        return (X - self.mean_) @ self.components_.T / self.scale_

    @property
    def _n_features_out(self):
        return self.n_components_


def _n_components_cap(n_components, n_samples, n_groups, n_features=None):
    """PCA size allowed by the test: Wilks needs p <= n - g (< n); PCA needs p <= features."""
    cap = min(n_components, n_samples - n_groups)
    return int(cap if n_features is None else min(cap, n_features))


def _group_test(X, y, *, n_components, statistic, n_permutations, random_state):
    """PCA(n_components, capped at the rank) then GroupShapeTest; returns (pca, test)."""
    from ..stats import GroupShapeTest

    pca = RankCappedPCA(n_components=n_components)
    Z = pca.fit_transform(X)
    test = GroupShapeTest(statistic=statistic, n_permutations=n_permutations,
                          random_state=random_state)
    return pca, test.fit(Z, y)


def _test_task(task):
    X, y, params = task
    pca, test = _group_test(X, y, **params)
    return (pca.n_components_, pca.rank_, float(test.statistic_), float(test.pvalue_),
            float(test.permutation_pvalue_))


def _ordered(values, order):
    present = list(dict.fromkeys(values))
    return [v for v in order if v in present] + sorted(v for v in present if v not in order)


def _subject_rows(meta, side, bone) -> np.ndarray:
    """Row positions of one bone-side, ordered by subject (so results ignore the table order)."""
    rows = np.flatnonzero((meta["side"] == side).to_numpy() & (meta["bone"] == bone).to_numpy())
    order = np.argsort(meta["subject"].to_numpy()[rows].astype(str), kind="stable")
    return rows[order]


def _bone_side_seed(entropy: int, side: str, bone: str) -> int:
    """Integer seed of one bone-side's permutations, independent of the other bone-sides."""
    key = zlib.crc32(f"{side}/{bone}".encode())
    return int(np.random.SeedSequence(entropy, spawn_key=(key,)).generate_state(1)[0])


def _plan_tests(meta, features, group_column, n_components, notes):
    """One task per (side, bone, descriptor) that has enough samples in two or more groups."""
    plan = []
    for side in _ordered(meta["side"], list(SIDE_NAMES)):
        for bone in _ordered(meta["bone"], list(BONE_NAMES)):
            rows = _subject_rows(meta, side, bone)
            y = meta[group_column].to_numpy()[rows]
            labels, counts = np.unique(y, return_counts=True)
            where = f"{SIDE_NAMES.get(side, side)}, {BONE_NAMES.get(bone, bone)}"
            if len(labels) < 2 or counts.min() < 2 or len(rows) - len(labels) < 1:
                sizes = dict(zip(labels.tolist(), counts.tolist(), strict=True))
                notes.append(f"{where}: skipped, groups {sizes} need two or more groups of "
                             "at least 2 meshes")
                continue
            for key, X in features.items():
                k = _n_components_cap(n_components, len(rows), len(labels), X.shape[1])
                note = ""
                if k < n_components:
                    note = (f"PCA components capped at {k} (n - g = {len(rows) - len(labels)}, "
                            f"{X.shape[1]} features)")
                plan.append(dict(side=side, bone=bone, descriptor=key, rows=rows, y=y,
                                 n_components=k, n_groups=len(labels),
                                 group_sizes=";".join(f"{a}:{c}" for a, c in
                                                      zip(labels, counts, strict=True)),
                                 note=note))
    return plan


def _test_cap_notes(results: pd.DataFrame, n_components: int) -> list[str]:
    """Summarize the tests whose PCA used fewer than ``n_components`` components."""
    capped = results[results["n_components"] < n_components]
    if capped.empty:
        return []
    sizes = "/".join(map(str, sorted(capped["n_components"].unique())))
    return [f"PCA components capped at {sizes} instead of {n_components} in {len(capped)} of "
            f"{len(results)} tests (at most n - g, and at most the descriptor matrix's "
            f"numerical rank; see the note column of results.csv)"]


def _join(*notes: str) -> str:
    return "; ".join(n for n in notes if n)


def _add_corrections(results: pd.DataFrame) -> pd.DataFrame:
    """Holm and Benjamini-Hochberg across the bones of one side, per descriptor and test."""
    from ..stats import correct_pvalues

    results = results.copy()
    for test in ("manova_p", "permutation_p"):
        for method, suffix in (("holm", "holm"), ("fdr_bh", "fdr_bh")):
            column = f"{test}_{suffix}"
            results[column] = np.nan
            for _, index in results.groupby(["side", "descriptor"], sort=False).groups.items():
                corrected = correct_pvalues(results.loc[index, test].to_numpy(), method=method)
                results.loc[index, column] = np.asarray(corrected, dtype=np.float64)
    return results


TESTS = {"manova_p": "MANOVA p", "permutation_p": "permutation p"}
METHODS = {"holm": "Holm", "fdr_bh": "BH"}


def _side_tables(results: pd.DataFrame):
    """Wide per-side tables (bones × (descriptor, test)) and their corrected versions."""
    tables, corrected = {}, {}
    for side, part in results.groupby("side", sort=False):
        bones = [BONE_NAMES.get(b, b) for b in dict.fromkeys(part["bone"])]
        labels = [DESCRIPTORS.get(d, d) for d in dict.fromkeys(part["descriptor"])]
        wide = pd.DataFrame(
            index=pd.Index(bones, name="bone"), dtype=np.float64,
            columns=pd.MultiIndex.from_product([labels, list(TESTS.values())],
                                               names=["descriptor", "test"]))
        corr = pd.DataFrame(
            index=wide.index, dtype=np.float64,
            columns=pd.MultiIndex.from_product(
                [labels, list(TESTS.values()), list(METHODS.values())],
                names=["descriptor", "test", "method"]))
        for row in part.itertuples(index=False):
            bone, label = BONE_NAMES.get(row.bone, row.bone), DESCRIPTORS.get(row.descriptor)
            for test, test_label in TESTS.items():
                wide.loc[bone, (label, test_label)] = getattr(row, test)
                for method, method_label in METHODS.items():
                    corr.loc[bone, (label, test_label, method_label)] = \
                        getattr(row, f"{test}_{method}")
        tables[side], corrected[side] = wide, corr
    return tables, corrected


# --------------------------------------------------------------------------- sensitivity


def sensitivity_grid(spectra, y, *, resolutions=DEFAULT_SENSITIVITY_RESOLUTIONS,
                     n_eigs=DEFAULT_SENSITIVITY_N_EIGS, n_components=10, statistic="wilks",
                     weighting="seed", n_jobs=None):
    """MANOVA p over resolution × number of eigenvalues, by ``GridSearchCV`` on given spectra.

    The pipeline ``GSGWTransformer -> PCA -> GroupShapeTest`` is evaluated on the
    whole cohort (:class:`~sklearn_gsgw.stats.WholeDataSplit`: train = test = all
    samples), so each grid point is exactly the study's test. The spectra are
    truncated per grid point (``GSGWTransformer(n_eigs=k)``), so the whole grid
    needs no eigen-solve beyond the one already done per mesh.

    Parameters
    ----------
    spectra : list of Spectrum
        With at least ``max(n_eigs)`` eigenpairs each.
    y : array-like of shape (n,)
        Group labels.
    resolutions : sequence of int, default=(5, 10, 15, 20, 25, 30)
    n_eigs : sequence of int or None, default=None
        The grid axes; None means five counts ending at the spectra's eigenpair count.
    n_components : int, default=10
        PCA size, capped at n - g, and per grid point at the numerical rank of the
        GSGW matrix (:class:`RankCappedPCA`; few eigenvalues give a low rank).
    statistic : str, default="wilks"
    weighting : {"seed", "normalized"}, default="seed"
    n_jobs : int or None
        ``GridSearchCV`` workers. In this process the grid runs with one BLAS thread.

    Returns
    -------
    table : DataFrame
        MANOVA p, index ``resolution`` (rows) × columns ``n_eigs``.
    cv_results : dict
        ``GridSearchCV.cv_results_`` (metrics ``manova``, -log10 p, and ``n_components``).
    n_components : DataFrame
        The PCA size used at each grid point, same layout as ``table``.
    """
    from sklearn.model_selection import GridSearchCV
    from sklearn.pipeline import Pipeline
    from threadpoolctl import threadpool_limits

    from ..descriptors import GSGWTransformer
    from ..stats import GroupShapeTest, WholeDataSplit, make_group_test_scorer

    y = np.asarray(y)
    available = min(s.n_eigs for s in spectra)
    n_eigs = default_sensitivity_n_eigs(available) if n_eigs is None else tuple(n_eigs)
    if max(n_eigs) > available:
        raise ValueError(f"sensitivity grid asks for {max(n_eigs)} eigenvalues, "
                         f"but the spectra have only {available}")
    n_groups = len(np.unique(y))
    k = _n_components_cap(n_components, len(y), n_groups)  # RankCappedPCA caps at the rank
    pipeline = Pipeline([
        ("gsgw", GSGWTransformer(weighting=weighting)),
        ("pca", RankCappedPCA(n_components=k)),
        # the grid reads the MANOVA p only; one permutation keeps the test's cost negligible
        ("test", GroupShapeTest(statistic=statistic, n_permutations=1, random_state=0)),
    ])
    search = GridSearchCV(
        pipeline,
        {"gsgw__resolution": list(resolutions), "gsgw__n_eigs": list(n_eigs)},
        scoring={"manova": make_group_test_scorer(pvalue="manova"),
                 "n_components": _pca_size},
        cv=WholeDataSplit(),
        refit=False,
        n_jobs=n_jobs,
        error_score="raise",
    )
    # 20 x 500 matrices: one BLAS thread beats a thread pool (0.33 s vs 0.5 s on 2 busy cores)
    with warnings.catch_warnings(), threadpool_limits(limits=1):
        warnings.simplefilter("ignore", MixedResolutionWarning)
        search.fit(list(spectra), y)
    cv = search.cv_results_
    grid = pd.DataFrame({"resolution": cv["param_gsgw__resolution"].astype(int),
                         "n_eigs": cv["param_gsgw__n_eigs"].astype(int),
                         # the scorer returns -log10 p (exactly invertible for the MANOVA p)
                         "p": 10.0 ** -cv["mean_test_manova"].astype(np.float64),
                         "n_components": cv["mean_test_n_components"].astype(int)})
    table = grid.pivot(index="resolution", columns="n_eigs", values="p")
    sizes = grid.pivot(index="resolution", columns="n_eigs", values="n_components")
    return (table.sort_index().sort_index(axis=1), dict(cv),
            sizes.sort_index().sort_index(axis=1))


def _grid_cap_notes(sizes: pd.DataFrame, cap: int) -> list[str]:
    """One note listing, per resolution, the grid's PCA sizes below ``cap`` (rank-limited)."""
    capped = {}
    for (resolution, _), size in sizes.stack().items():
        if size < cap:
            capped.setdefault(int(resolution), set()).add(int(size))
    if not capped:
        return []
    parts = [f"R = {r}: {'/'.join(map(str, sorted(v)))}" for r, v in sorted(capped.items())]
    return [f"sensitivity grid: PCA components capped at the GSGW's numerical rank "
            f"({'; '.join(parts)})"]


def _pca_size(estimator, X, y):
    """Pseudo-score for cv_results_: the number of PCA components used at a grid point."""
    return estimator.named_steps["pca"].n_components_


# --------------------------------------------------------------------------- the study


def _vertex_count_spread(meta, spectra) -> float:
    """Largest max/min ratio of the vertex count within one (side, bone) group."""
    counts = pd.Series([s.n_vertices for s in spectra], index=meta.index, dtype=np.float64)
    by_group = counts.groupby([meta["side"], meta["bone"]])
    return float((by_group.max() / by_group.min()).max())


def _validate_table(table, group_column):
    if not isinstance(table, pd.DataFrame):
        raise ValueError(f"table must be a pandas DataFrame, got {type(table).__name__}")
    missing = [c for c in ("subject", "side", "bone", "mesh", group_column)
               if c not in table.columns]
    if missing:
        raise ValueError(f"table is missing the column(s) {missing}; it has {list(table.columns)}")
    if len(table) == 0:
        raise ValueError("table has no rows")
    if table[group_column].isna().any():
        bad = table.loc[table[group_column].isna(), "subject"].unique().tolist()
        raise ValueError(f"group column {group_column!r} is missing for subjects {bad}")


def _check_descriptors(descriptors) -> tuple[str, ...]:
    if isinstance(descriptors, str):
        descriptors = [d.strip() for d in descriptors.split(",") if d.strip()]
    descriptors = tuple(dict.fromkeys(descriptors))
    unknown = [d for d in descriptors if d not in DESCRIPTORS]
    if not descriptors or unknown:
        raise ValueError(f"unknown descriptor(s) {unknown or descriptors!r}; "
                         f"choose from {', '.join(DESCRIPTORS)}")
    return descriptors


def _check_positive_int(name, value, minimum=1):
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def run_study(
    table: pd.DataFrame,
    group_column: str = "sex",
    *,
    descriptors: Sequence[str] = DEFAULT_DESCRIPTORS,
    n_eigs: int = 31,
    resolution: int = 30,
    n_components: int = 10,
    n_permutations: int = 1000,
    statistic: str = "wilks",
    random_state: int = 0,
    sensitivity: tuple[str, str] | None = ("R", "ham"),
    sensitivity_resolutions: Sequence[int] = DEFAULT_SENSITIVITY_RESOLUTIONS,
    sensitivity_n_eigs: Sequence[int] | None = DEFAULT_SENSITIVITY_N_EIGS,
    n_jobs: int | None = None,
    cache=None,
    verbose: int = 0,
) -> StudyResult:
    """Run the paper's population study: per side and bone, do the groups differ in shape?

    For every mesh the first ``n_eigs`` Laplace-Beltrami eigenpairs are computed
    once (:class:`~sklearn_gsgw.spectrum.LBOSpectrum`, cached in ``cache``); every
    descriptor and the sensitivity grid derive from those spectra. Then, for each
    wrist side, bone and descriptor, the descriptor matrix of the n meshes goes
    through ``PCA(n_components)`` (capped at ``n - g`` for g groups, with a note)
    and :class:`~sklearn_gsgw.stats.GroupShapeTest`, which gives the MANOVA p-value
    and the label-permutation p-value.

    Parameters
    ----------
    table : DataFrame
        One row per mesh with columns ``subject``, ``side``, ``bone``, ``mesh`` and
        ``group_column`` (as returned by ``make_carpal_cohort`` or
        ``load_wrist_database``).
    group_column : str, default="sex"
    descriptors : sequence of str or comma-separated str
        Keys of :data:`DESCRIPTORS`: ``"gsgw"`` (seed weighting, the paper's),
        ``"gps"`` (GPS embedding, the paper's baseline), ``"gsgw_unit_area"`` (seed
        GSGW of the unit-area spectrum: size removed), ``"gsgw_normalized"``
        (normalized weighting), and the other descriptors of the package.
    n_eigs : int, default=31
        Eigenpairs per mesh for the descriptors (including lambda_1 = 0).
    resolution : int, default=30
        GSGW resolution R; p = (R+1)(R+2)/2 - 1 features.
    n_components : int, default=10
        PCA components per test, capped at ``n - g`` and at the numerical rank. The
        paper uses 18 with 20 subjects, which leaves the MANOVA one residual degree of
        freedom (n - g - p + 1 = 1) and little power: on the synthetic cohort with its
        default sex effects the seed GSGW reaches p < 0.05 for 7 of 18 bone-sides with
        18 components and for all 18 with 10, with both tests calibrated either way
        (docs/study.md). Pass 18 to reproduce the paper's setting.
    n_permutations : int, default=1000
    statistic : {"wilks", "pillai", "hotelling-lawley", "roy"}, default="wilks"
    random_state : int or None, default=0
        Seed of the permutation tests. Each bone-side gets its own stream, derived
        from the seed and the side and bone codes (``numpy.random.SeedSequence``), so a
        bone's p-values do not depend on which other bones are in the table; all
        descriptors of one bone-side are tested on the same permutations. None draws
        fresh entropy (not reproducible).
    sensitivity : (side, bone) or None, default=("R", "ham")
        Bone-side of the parameter-sensitivity grid (the paper shows the hamate);
        None skips the grid.
    sensitivity_resolutions : sequence of int, default=(5, 10, 15, 20, 25, 30)
    sensitivity_n_eigs : sequence of int or None, default=None
        Grid axes. None means five counts ending at ``n_eigs`` (11, 16, 21, 26, 31 for
        the paper's 31). The spectra are computed once, with
        ``max(n_eigs, max(sensitivity_n_eigs))`` eigenpairs, so that the grid needs no
        further eigen-solve.
    n_jobs : int or None
        Worker processes for the spectra (joblib; -1 = all cores). The group tests and
        the grid take milliseconds each and run in this process, with one BLAS thread.
    cache : str, path or joblib.Memory, optional
        Cache of the spectra across runs.
    verbose : int, default=0
        ``> 0`` shows progress bars.

    Returns
    -------
    StudyResult
    """
    started = time.perf_counter()
    notes: list[str] = []
    timings: dict[str, float] = {}
    _validate_table(table, group_column)
    if random_state is not None:
        random_state = _check_positive_int("random_state", random_state, 0)
    descriptors = _check_descriptors(descriptors)
    n_eigs = _check_positive_int("n_eigs", n_eigs, 2)
    resolution = _check_positive_int("resolution", resolution)
    n_components = _check_positive_int("n_components", n_components)
    n_permutations = _check_positive_int("n_permutations", n_permutations)
    if sensitivity is not None:
        sensitivity = (str(sensitivity[0]), str(sensitivity[1]))
        sensitivity_resolutions = [_check_positive_int("sensitivity resolution", r)
                                   for r in sensitivity_resolutions]
        if sensitivity_n_eigs is None:
            sensitivity_n_eigs = default_sensitivity_n_eigs(n_eigs)
        sensitivity_n_eigs = [_check_positive_int("sensitivity n_eigs", k, 2)
                              for k in sensitivity_n_eigs]
        if not ((table["side"] == sensitivity[0]) & (table["bone"] == sensitivity[1])).any():
            notes.append(f"sensitivity grid skipped: no meshes for side {sensitivity[0]!r}, "
                         f"bone {sensitivity[1]!r}")
            sensitivity = None
    table = table.reset_index(drop=True)
    meta = table.drop(columns=["mesh"])

    def lap(stage, t0):
        timings[stage] = time.perf_counter() - t0
        return time.perf_counter()

    t0 = time.perf_counter()
    n_solve = max(n_eigs, max(sensitivity_n_eigs) if sensitivity else 0)
    lbo = _spectrum_estimator(n_solve, n_jobs=n_jobs, cache=cache, verbose=verbose)
    example_row = int(_subject_rows(meta, *sensitivity)[0]) if sensitivity else 0
    spectra, example = _study_spectra(lbo, table["mesh"].tolist(), example_row,
                                      keep_all="sihks" in descriptors)
    t0 = lap("spectra", t0)

    used = [s.truncate(n_eigs) for s in spectra]
    features, names = _descriptor_matrices(used, descriptors, resolution, n_eigs)
    spread = _vertex_count_spread(meta, spectra)
    if "gsgw" in descriptors and spread > 1.2:
        notes.append(f"within a bone-side, vertex counts differ up to {spread:.2f}x: the "
                     "seed-weighted GSGW scales as (area / vertex count)^2, so it mixes mesh "
                     "resolution into shape (compare the normalized-weighting column)")
    t0 = lap("descriptors", t0)

    plan = _plan_tests(meta, features, group_column, n_components, notes)
    entropy = np.random.SeedSequence(random_state).entropy
    tasks = [(features[p["descriptor"]][p["rows"]], p["y"],
              dict(statistic=statistic, n_permutations=n_permutations,
                   n_components=p["n_components"],
                   random_state=_bone_side_seed(entropy, p["side"], p["bone"])))
             for p in plan]
    # in-process: a test takes milliseconds, less than shipping it to a worker
    outcomes = parallel_map(_test_task, tasks, n_jobs=1, verbose=verbose, desc="group tests")
    records = [
        dict(side=p["side"], bone=p["bone"], descriptor=p["descriptor"],
             n_samples=len(p["rows"]), n_groups=p["n_groups"], group_sizes=p["group_sizes"],
             n_components=k, statistic=stat, manova_p=pm, permutation_p=pp,
             note=_join(p["note"], f"PCA components capped at {k}: the descriptor matrix has "
                                   f"numerical rank {rank}" if k < p["n_components"] else ""))
        for p, (k, rank, stat, pm, pp) in zip(plan, outcomes, strict=True)
    ]
    if not records:
        raise ValueError(f"no bone-side has two or more {group_column!r} groups of at least "
                         "2 meshes: nothing to test")
    results = _add_corrections(pd.DataFrame.from_records(records))
    notes.extend(_test_cap_notes(results, n_components))
    tables, corrected = _side_tables(results)
    t0 = lap("group tests", t0)

    sens_table = sens_cv = None
    if sensitivity is not None:
        rows = _subject_rows(meta, *sensitivity)
        sens_table, sens_cv, sizes = sensitivity_grid(
            [spectra[i] for i in rows], meta[group_column].to_numpy()[rows],
            resolutions=sensitivity_resolutions, n_eigs=sensitivity_n_eigs,
            n_components=n_components, statistic=statistic)
        cap = _n_components_cap(n_components, len(rows),
                                len(np.unique(meta[group_column].to_numpy()[rows])))
        notes.extend(_grid_cap_notes(sizes, cap))
        lap("sensitivity grid", t0)

    timings["total"] = time.perf_counter() - started
    gsgw = _descriptor_estimator("gsgw", resolution, n_eigs)
    parameters = dict(
        group_column=group_column, descriptors=list(descriptors), n_eigs=n_eigs,
        n_eigs_solved=n_solve, resolution=resolution, n_components=n_components,
        n_permutations=n_permutations, statistic=statistic, random_state=random_state,
        laplacian=lbo.laplacian, mass=lbo.mass, gsgw_kernel=gsgw.kernel,
        gsgw_lpfactor=gsgw.lpfactor,
        sensitivity=list(sensitivity) if sensitivity else None,
        sensitivity_resolutions=list(sensitivity_resolutions) if sensitivity else None,
        sensitivity_n_eigs=list(sensitivity_n_eigs) if sensitivity else None,
        correction_family="the bones of one side, per descriptor and per test",
        n_meshes=len(table), version=__version__,
    )
    return StudyResult(results=results, tables=tables, corrected=corrected, meta=meta,
                       features=features, feature_names=names, spectra=spectra,
                       sensitivity=sens_table, sensitivity_cv=sens_cv, parameters=parameters,
                       notes=notes, timings=timings, example_row=example_row,
                       example_spectrum=example)
