"""The parameter-sensitivity grid: MANOVA p over resolution x number of eigenvalues."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import Pipeline

from .._parallel import one_blas_thread_in_caller
from ..descriptors import GSGWTransformer
from ..stats import GroupShapeTest, WholeDataSplit, make_group_test_scorer
from ..stats.rank_capped_pca import RankCappedPCA
from .group_tests import n_components_cap
from .names import bone_label, bone_sides_as_written, ordered_bones, ordered_sides, side_label

__all__ = ["DEFAULT_SENSITIVITY_N_EIGS", "DEFAULT_SENSITIVITY_RESOLUTIONS", "PAPERS_BONE_SIDE",
           "choose_sensitivity", "default_sensitivity_n_eigs", "grid_cap_notes",
           "grid_groups_problem", "sensitivity_grid"]

#: Default grid of the parameter-sensitivity heatmap (the paper's Fig. 10 axes).
DEFAULT_SENSITIVITY_RESOLUTIONS = (5, 10, 15, 20, 25, 30)
DEFAULT_SENSITIVITY_N_EIGS = None  # five counts ending at n_eigs: 11, 16, 21, 26, 31 for 31

#: Fewest eigenvalues of a grid column: the GSGW needs lambda_2 and lambda_3 beyond 0.
MIN_GRID_N_EIGS = 3

#: The bone-side of the paper's sensitivity figure (Fig. 10), chosen first by "auto".
PAPERS_BONE_SIDE = ("R", "ham")


def default_sensitivity_n_eigs(n_eigs: int) -> tuple[int, ...]:
    """Five eigenvalue counts ending at ``n_eigs``, evenly spaced (11, 16, ..., 31 for 31);
    empty when ``n_eigs < 3`` (no grid)."""
    step = max(1, (n_eigs - 1) // 6)
    return tuple(sorted(k for k in (n_eigs - step * i for i in range(5))
                        if k >= MIN_GRID_N_EIGS))


def sensitivity_grid(spectra, y, *, resolutions=DEFAULT_SENSITIVITY_RESOLUTIONS,
                     n_eigs=DEFAULT_SENSITIVITY_N_EIGS, n_components=10, statistic="wilks",
                     weighting="seed", n_jobs=None):
    """MANOVA p over resolution × number of eigenvalues, by ``GridSearchCV`` on given spectra.

    The pipeline ``GSGWTransformer -> PCA -> GroupShapeTest`` is evaluated on the
    whole cohort (:class:`~sklearn_gsgw.stats.WholeDataSplit`: train = test = all
    samples), so each grid point is exactly the study's test. The spectra are
    truncated per grid point (``GSGWTransformer(n_eigs=k)``), so the whole grid
    needs no eigen-solve beyond the one already done per mesh. The seed-weighted GSGW
    does not warn of mixed resolutions here (the study notes them per bone-side).

    Parameters
    ----------
    spectra : list of Spectrum or SpectrumSummary
        With at least ``max(n_eigs)`` eigenpairs each (the study passes summaries).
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

    See Also
    --------
    sklearn_gsgw.study.plotting.plot_sensitivity : The heatmap of ``table``.
    sklearn_gsgw.stats.group_test_scoring : The scorers of such a search.
    sklearn_gsgw.stats.correct_pvalues : For the p-values of all the grid points.

    Examples
    --------
    The right hamates of six female and six male synthetic subjects (the males larger and
    differently shaped):

    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> from sklearn_gsgw.spectrum import LBOSpectrum
    >>> from sklearn_gsgw.study import sensitivity_grid
    >>> cohort = make_carpal_cohort(6, 6, n_vertices=200, bones=["ham"])
    >>> cohort = cohort[cohort["side"] == "R"]
    >>> spectra = LBOSpectrum(n_eigs=16).fit_transform(cohort["mesh"].tolist())
    >>> table, cv_results, sizes = sensitivity_grid(
    ...     spectra, cohort["sex"], resolutions=(5, 10), n_eigs=(11, 16), n_components=4)
    >>> table.map("{:.2g}".format)
    n_eigs           11       16
    resolution
    5           0.00034  0.00017
    10          0.00036  0.00015
    >>> sizes
    n_eigs      11  16
    resolution
    5            4   4
    10           4   4
    """
    y = np.asarray(y)
    available = min(s.n_eigs for s in spectra)
    n_eigs = default_sensitivity_n_eigs(available) if n_eigs is None else tuple(n_eigs)
    if not n_eigs:
        raise ValueError(f"sensitivity grid needs spectra of at least {MIN_GRID_N_EIGS} "
                         f"eigenvalues, these have {available}")
    if max(n_eigs) > available:
        raise ValueError(f"sensitivity grid asks for {max(n_eigs)} eigenvalues, "
                         f"but the spectra have only {available}")
    n_groups = len(np.unique(y))
    # RankCappedPCA caps at the rank
    k = n_components_cap(n_components, len(y), n_groups, statistic=statistic)
    pipeline = Pipeline([
        ("gsgw", GSGWTransformer(weighting=weighting, warn_mixed_resolution=False)),
        ("pca", RankCappedPCA(n_components=k)),
        # the grid reads the MANOVA p only; one permutation keeps the test's cost negligible
        ("test", GroupShapeTest(statistic=statistic, n_permutations=1, random_state=0,
                                pairwise=False)),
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
    # n x p matrices of a few dozen rows: a BLAS thread pool costs more than it gives; the
    # caller's limits are restored by the last concurrent call to return
    with one_blas_thread_in_caller():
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


def _present(meta: pd.DataFrame) -> str:
    """``"cap:R, ham:R"``: the bone-sides of ``meta`` as ``--sensitivity`` names them."""
    pairs = [f"{bone}:{side}" for side in ordered_sides(meta["side"])
             for bone in ordered_bones(meta.loc[meta["side"] == side, "bone"])]
    shown = ", ".join(pairs[:12])
    return shown + (f", ... ({len(pairs) - 12} more)" if len(pairs) > 12 else "")


def grid_groups_problem(meta: pd.DataFrame, side, bone, group_column) -> str:
    """Why the groups of the bone-side (``side``, ``bone``) of ``meta`` cannot be tested by
    the grid, or ``""``: it needs two or more groups of at least 2 meshes."""
    y = meta.loc[(meta["side"] == side) & (meta["bone"] == bone), group_column]
    counts = y.value_counts()
    if y.empty:
        return (f"no meshes for side {side!r}, bone {bone!r} (bone:side pairs present: "
                f"{_present(meta)})")
    if len(counts) < 2 or counts.min() < 2:
        return (f"{side_label(side)}, {bone_label(bone)} has group sizes "
                f"{counts.to_dict()}, not two or more groups of at least 2")
    return ""


def choose_sensitivity(table: pd.DataFrame, settings):
    """``settings`` with ``sensitivity="auto"`` replaced by a bone-side of ``table``, and a
    given bone-side written as the table writes it.

    "auto" is the paper's right hamate (:data:`PAPERS_BONE_SIDE`; the pooled hamate when
    the sides are pooled) when its groups can be tested, else the first bone-side whose
    groups can (sides R, L, then others; the known carpals first, then alphabetically),
    else no grid, with a note. A given (side, bone) is matched by
    :func:`~.names.bone_sides_as_written` (``("right", "cap")`` selects the table's
    ``("R", "capitate")``); one the table does not hold is refused, before any mesh is
    read. A given bone-side that the table holds but whose groups turn out untestable
    skips the grid later, with a note.

    Returns
    -------
    settings : StudySettings
    notes : list of str

    Raises
    ------
    ValueError
        For a given bone-side that the table does not hold, naming those it holds.
    """
    if isinstance(settings.sensitivity, tuple):
        present = list(zip(table["side"].astype(str), table["bone"].astype(str), strict=True))
        (pair,) = bone_sides_as_written([settings.sensitivity], present)
        if pair not in set(present):
            side, bone = pair
            raise ValueError(f"sensitivity: bone-side {bone}:{side} not in the table "
                             f"(BONE:SIDE of the meshes: {_present(table)})")
        return dataclasses.replace(settings, sensitivity=pair), []
    if settings.sensitivity != "auto":
        return settings, []
    group = settings.group_column
    candidates = [PAPERS_BONE_SIDE, ("pooled", PAPERS_BONE_SIDE[1])] + [
        (side, bone) for side in ordered_sides(table["side"])
        for bone in ordered_bones(table.loc[table["side"] == side, "bone"])]
    for side, bone in candidates:
        if not grid_groups_problem(table, side, bone, group):
            return dataclasses.replace(settings, sensitivity=(side, bone)), []
    return dataclasses.replace(settings, sensitivity=None), [
        "sensitivity grid skipped: no bone-side has two or more groups of at least 2 "
        "subjects"]


def grid_cap_notes(sizes: pd.DataFrame, cap: int) -> list[str]:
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
