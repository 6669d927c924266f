"""The population study: one spectrum per mesh, descriptors, and per-bone-side group tests.

:func:`run_study` is pure: it takes a tidy mesh table (of
:func:`~sklearn_gsgw.datasets.make_carpal_cohort`,
:func:`~sklearn_gsgw.datasets.load_wrist_database`,
:func:`~sklearn_gsgw.datasets.load_mesh_folder` or
:func:`~sklearn_gsgw.datasets.load_manifest`) and returns a :class:`StudyResult` of
DataFrames and arrays. It checks the table (:mod:`.table_checks`) and the parameters
(:mod:`.parameters`), then runs the stages of :mod:`.stages` in order, and with
``maps=`` the maps of :mod:`.maps` after them. Writing files is
:mod:`sklearn_gsgw.study.report`'s job, drawing is :mod:`~sklearn_gsgw.study.plotting`'s.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from contextlib import contextmanager

import pandas as pd

from .._warnings import warn
from .aborts import StudyAbortedError, check_testable
from .figure_data import collect_figure_data
from .maps import maps_record, run_maps
from .names import DEFAULT_DESCRIPTORS
from .parameters import ON_ERROR, study_settings
from .result import StudyResult
from .sensitivity import DEFAULT_SENSITIVITY_N_EIGS, DEFAULT_SENSITIVITY_RESOLUTIONS
from .stages import describe, parameter_record, prepare, run_group_tests, run_sensitivity, solve
from .table_checks import check_table, normalized_covariates

__all__ = ["ON_ERROR", "StudyAbortedError", "run_study"]


class _Clock:
    """Wall time of each stage, and of the whole run as ``"total"``.

    ``before`` are the stages that ran before :func:`run_study` (``table.attrs["timings"]``,
    e.g. the command line's start-up and loading): they come first and count in the total.
    """

    def __init__(self, before=None):
        self.started = time.perf_counter()
        self.before = {str(k): float(v) for k, v in dict(before or {}).items()
                       if str(k) != "total"}
        self.timings: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str):
        start = time.perf_counter()
        yield
        self.timings[name] = time.perf_counter() - start

    def total(self) -> dict[str, float]:
        elapsed = time.perf_counter() - self.started
        return {**self.before, **self.timings, "total": sum(self.before.values()) + elapsed}


def _memory(memory, cache):
    """``memory``, or the deprecated ``cache`` (with a FutureWarning) when it is given."""
    if isinstance(cache, str) and cache == "deprecated":
        return memory
    if memory is not None:
        raise ValueError("run_study got both memory= and its deprecated alias cache=; "
                         "pass memory= only")
    warn("run_study(cache=...) is deprecated: pass the same value as memory=... (the joblib "
         "disk cache of the spectra); cache= will be removed in a future version",
         FutureWarning)
    return cache


def run_study(
    table: pd.DataFrame,
    group_column: str = "sex",
    *,
    descriptors: Sequence[str] = DEFAULT_DESCRIPTORS,
    n_eigs: int = 31,
    resolution: int = 30,
    n_components: int | str = "auto",
    n_permutations: int = 1000,
    statistic: str = "wilks",
    random_state=0,
    sensitivity: tuple[str, str] | str | None = "auto",
    sensitivity_resolutions: Sequence[int] = DEFAULT_SENSITIVITY_RESOLUTIONS,
    sensitivity_n_eigs: Sequence[int] | None = DEFAULT_SENSITIVITY_N_EIGS,
    on_error: str = "fail",
    on_invalid: str = "raise",
    sides: str = "separate",
    allow_duplicate_meshes: bool = False,
    covariates: Sequence[str] | None = None,
    test: str = "manova",
    n_jobs: int | None = None,
    memory=None,
    verbose: int = 0,
    cache="deprecated",
    maps=None,
) -> StudyResult:
    """Run the paper's population study: per side and bone, do the groups differ in shape?

    The study of Masoumi & Hamza [1]_, for any bones, groups and covariates. For every
    mesh the first ``n_eigs`` Laplace-Beltrami eigenpairs are computed once
    (:class:`~sklearn_gsgw.spectrum.LBOSpectrum`, cached in ``memory``); every
    descriptor and the sensitivity grid derive from those spectra. Then, for each
    side, bone and descriptor, the descriptor matrix of the n meshes (one per subject)
    is tested for a difference between the groups of ``group_column`` by
    :class:`~sklearn_gsgw.stats.GroupShapeTest`:

    - ``test="manova"``: the matrix goes through ``RankCappedPCA(n_components)`` (for
      ``"auto"`` the size below; capped at ``n - g - c`` for g groups and c encoded
      covariate columns, and at the numerical rank, with a note), then the MANOVA
      (MANCOVA with covariates) p-value and the permutation p-value (label permutation;
      Freedman-Lane with covariates);
    - ``test="permanova"``: PERMANOVA on the Euclidean distances of the descriptor
      matrix itself, without PCA (p may exceed n), with its permutation p-value
      (``manova_p`` is NaN).

    Bones may have any name and sides any code: rows are ordered with the known carpals
    first (the paper's order), then alphabetically. A bone-side where a group has
    fewer than 2 subjects, or with a single group, gets rows with NaN p-values and a
    note, and the study goes on.

    Parameters
    ----------
    table : DataFrame
        One row per mesh with columns ``subject``, ``side``, ``bone``, ``mesh``,
        ``group_column`` and the ``covariates`` (as returned by the loaders of
        :mod:`sklearn_gsgw.datasets`; a ``path`` column names the meshes in messages).
        Notes in ``table.attrs["notes"]`` (a loader's, e.g. absent side folders) are
        copied into the result's notes; ``table.attrs["timings"]`` (seconds of the stages
        that made the table, e.g. ``{"loading": 2.1}``) come first in the result's
        timings and count in their total.
    group_column : str, default="sex"
        Two or more groups, of any type (strings, integers, booleans).
    descriptors : sequence of str or comma-separated str
        Keys of :data:`DESCRIPTORS`: ``"gsgw"`` (seed weighting, the paper's),
        ``"gps"`` (GPS embedding, the paper's baseline), ``"gsgw_unit_area"`` (seed
        GSGW of the unit-area spectrum: size removed), ``"gsgw_normalized"``
        (normalized weighting), and the other descriptors of the package.
    n_eigs : int, default=31
        Eigenpairs per mesh for the descriptors (including lambda_1 = 0), at least 2.
    resolution : int, default=30
        GSGW resolution R; p = (R+1)(R+2)/2 - 1 features.
    n_components : int or "auto", default="auto"
        PCA components per MANOVA, capped at ``n - g - c`` and at the numerical rank.
        ``"auto"`` takes the most components, at most 10, whose MANOVA F keeps at least
        5 denominator degrees of freedom (``v - p + 1 >= 5`` for two groups, ``v = n - g
        - c``: 10 components for 20 subjects in two groups, 4 for 5 + 5), with a note
        where that is fewer than 10: near ``p = v`` the F and the permutation test have
        almost no power. The paper uses 18 with 20 subjects, which leaves the MANOVA one
        residual degree of freedom (n - g - p + 1 = 1); pass 18 to reproduce its setting
        (docs/study.md compares the two).
    n_permutations : int, default=1000
        Permutations B of each test; the permutation p-value is
        ``(1 + #{as extreme}) / (1 + B)``, so it is at least ``1 / (1 + B)``.
    statistic : {"wilks", "pillai", "hotelling-lawley", "roy"}, default="wilks"
        The MANOVA statistic, used by the MANOVA p-value, by the permutation test after
        PCA and by the sensitivity grid (PERMANOVA uses its pseudo-F).
    random_state : None, int, numpy Generator or RandomState, default=0
        Seed of the permutation tests (the values ``GroupShapeTest`` accepts). Each
        bone-side gets its own stream, derived from the seed and the side and bone codes
        (``numpy.random.SeedSequence``), so a bone's p-values do not depend on which
        other bones are in the table; all descriptors of one bone-side are tested on the
        same permutations. A Generator or RandomState gives one seed (a draw that
        advances it), recorded in ``parameters["random_state"]``: passing that int
        repeats the run. None draws fresh entropy (not reproducible).
    sensitivity : (side, bone), "auto" or None, default="auto"
        Bone-side of the parameter-sensitivity grid; None skips the grid. ``"auto"`` is
        the right hamate when its groups can be tested (the paper's Fig. 10), else the
        first bone-side whose groups can (two or more of at least 2 subjects), in the
        order of the tables. A given bone-side that the table does not hold is refused
        (ValueError). The grid is skipped with a note when the bone-side is untestable,
        with fewer than 3 eigenvalues, and with covariates or PERMANOVA (the grid is the
        one-way MANOVA).
    sensitivity_resolutions : sequence of int, default=(5, 10, 15, 20, 25, 30)
        The grid's resolutions R (rows).
    sensitivity_n_eigs : sequence of int or None, default=None
        The grid's numbers of eigenvalues (columns), each at least 3. None means five
        counts ending at ``n_eigs`` (11, 16, 21, 26, 31 for the paper's 31). The spectra
        are computed once, with ``max(n_eigs, max(sensitivity_n_eigs))`` eigenpairs, so
        that the grid needs no further eigen-solve.
    on_error : {"fail", "skip"}, default="fail"
        A mesh that cannot be read or solved (``ValueError`` or ``OSError``, e.g. a
        truncated file): ``"fail"`` raises its error, naming the file; ``"skip"``
        leaves it out, lists it in :attr:`StudyResult.skipped` and the notes, and counts
        it in the ``n_skipped`` column of ``results``.
    on_invalid : {"raise", "repair"}, default="raise"
        A mesh with defects (duplicate vertices or triangles, zero-area triangles, fins
        on a non-manifold edge, several components, ...): ``"raise"`` makes it a bad
        mesh (``on_error`` decides); ``"repair"`` repairs it first
        (:func:`~sklearn_gsgw.mesh.repair_mesh`: never a change of topology), and every
        repair is listed in :attr:`StudyResult.meshes` and the notes. Defects that
        cannot be repaired stay bad meshes.
    sides : {"separate", "pooled"}, default="separate"
        ``"separate"``: one table per side. ``"pooled"``: each bone is tested across all
        subjects, whatever side was scanned: the left meshes are mirrored onto the right
        (``x -> -x``, triangles reversed; ``mirrored`` in :attr:`StudyResult.meshes`
        and ``meta``) and the tables have the one side ``"pooled"``. A subject with both
        sides of a bone contributes its right one (the left is listed as not used).
        The table's sides must be L and R; the side scanned is kept in ``meta`` as
        ``original_side``, and ``covariates=["side"]`` tests the group after it.
    allow_duplicate_meshes : bool, default=False
        Two rows whose meshes have the same content (the file's bytes, or the vertices
        and triangles as read) are one scan counted twice (a subject listed under two
        IDs) and are refused, naming both. True lets them run and lists them in the
        notes.
    covariates : sequence of str, comma-separated str or None, default=None
        Columns of ``table`` tested before the group (the group term is tested after
        them, ``shape ~ covariates + group``); numeric or categorical, encoded by
        :class:`~sklearn_gsgw.stats.GroupShapeTest`. With ``sides="pooled"``,
        ``"side"`` is the side scanned.
    test : {"manova", "permanova"}, default="manova"
        MANOVA on the PCA scores of each descriptor matrix, or PERMANOVA on its
        Euclidean distances (no PCA; the tables then show one "PERMANOVA p" column per
        descriptor).
    n_jobs : int or None
        Worker processes for the spectra (joblib; -1 = all cores). The group tests and
        the grid take milliseconds each and run in this process, with one BLAS thread.
    memory : str, path or joblib.Memory, optional
        Disk cache of the spectra across runs (``LBOSpectrum(memory=...)``); a folder is
        checked to be writable before any mesh is read.
    verbose : int, default=0
        ``> 0`` shows progress bars.
    cache : str, path or joblib.Memory, optional
        Deprecated alias of ``memory`` (a FutureWarning says so); it will be removed in
        a future version.
    maps : None, "significant", "all", sequence of (side, bone) or str, default=None
        Vertex-wise maps of where the groups differ (:mod:`~sklearn_gsgw.study.maps`):
        for the bone-sides whose group test of the first descriptor rejects at 0.05
        after the Holm correction (``"significant"``), every testable bone-side
        (``"all"``), or those given (``[("R", "cap")]`` or ``"cap:R,lun:L"``). Each map
        costs a correspondence of every mesh, so none are made by default.

    Returns
    -------
    StudyResult
        Text labels of the subject, group and covariate columns are normalized (Unicode
        NFKC, invisible format characters removed, stripped) in ``meta`` and the tables.

    Raises
    ------
    ValueError
        For a bad parameter, a table without a required column, a subject with several
        meshes of one side and bone, subjects without a group (or covariate) value
        (listed), group or covariate labels that differ only in case, invisible
        characters or Unicode compatibility forms (both spellings shown), a ``maps`` or
        ``sensitivity`` bone-side that the table does not hold, the same mesh in two
        rows, or a bad mesh under ``on_error="fail"``.
    StudyAbortedError
        A ValueError, when the study stops after it has checked or solved the meshes:
        every mesh failing under ``"skip"``, no testable bone-side at all (before any
        mesh is read, or after skipping; when pooling the sides would help, the message
        says so), or the same mesh in two rows as read. Its ``skipped``, ``meshes`` and
        ``untested`` attributes hold what it had found by then (``gsgw study`` writes
        them as ``skipped.csv``, ``meshes.csv`` and ``not_tested.csv``).
    OSError
        If the ``memory`` folder cannot be written to, naming it.

    See Also
    --------
    write_report : The result as a report (Markdown, HTML, CSV, figures).
    sklearn_gsgw.datasets.make_carpal_cohort : A synthetic cohort of this table's form.
    sklearn_gsgw.datasets.load_wrist_database : The table of a wrist-database folder.
    sklearn_gsgw.stats.GroupShapeTest : The test of one bone-side.
    sensitivity_grid : The sensitivity grid alone.

    References
    ----------
    .. [1] M. Masoumi and A. Ben Hamza, "Global spectral graph wavelet signature for
       surface analysis of carpal bones", arXiv:1709.02782, 2017.

    Examples
    --------
    Three women and three men, two bones of both wrists, the GPS descriptor only (small
    ``n_eigs``, ``n_components`` and ``n_permutations`` keep the example fast):

    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> from sklearn_gsgw.study import run_study
    >>> cohort = make_carpal_cohort(n_female=3, n_male=3, n_vertices=102,
    ...                             bones=["ham", "cap"])
    >>> result = run_study(cohort, "sex", descriptors=("gps",), n_eigs=11,
    ...                    n_components=3, n_permutations=99, sensitivity=None)
    >>> result.sides, result.parameters["formula"]
    (['R', 'L'], 'shape ~ sex')
    >>> result.tables["R"].round(2)
    descriptor       GPS
    test        MANOVA p permutation p
    bone
    Capitate        0.03           0.1
    Hamate          0.11           0.1

    With 3 + 3 subjects the 20 distinct relabelings are all enumerated, and no
    permutation p can be below 0.1 (the notes say so):

    >>> result.results[["side", "bone", "n_samples", "group_sizes", "exact",
    ...                 "n_relabelings", "min_p"]]
      side bone  n_samples group_sizes  exact  n_relabelings  min_p
    0    R  cap          6     F:3;M:3   True             20    0.1
    1    R  ham          6     F:3;M:3   True             20    0.1
    2    L  cap          6     F:3;M:3   True             20    0.1
    3    L  ham          6     F:3;M:3   True             20    0.1
    >>> print(result.notes[0])
    4 of 4 tested bone-sides cannot reach p <= 0.05 in the permutation test, whatever the
    data (F 3, M 3: smallest p 0.1): Right wrist: Capitate, Hamate; Left wrist: Capitate,
    Hamate. Their p-values can only say that no difference was shown
    """
    clock = _Clock(before=table.attrs.get("timings") if hasattr(table, "attrs") else None)
    with clock.stage("checks"):
        memory = _memory(memory, cache)
        covariates = normalized_covariates(covariates)
        table = check_table(table, group_column, covariates)
        settings = study_settings(
            group_column=group_column, covariates=covariates, descriptors=descriptors,
            n_eigs=n_eigs, resolution=resolution, n_components=n_components,
            n_permutations=n_permutations, statistic=statistic, random_state=random_state,
            sensitivity=sensitivity, sensitivity_resolutions=sensitivity_resolutions,
            sensitivity_n_eigs=sensitivity_n_eigs, on_error=on_error, test=test,
            n_jobs=n_jobs, memory=memory, verbose=verbose, on_invalid=on_invalid,
            sides=sides, allow_duplicate_meshes=allow_duplicate_meshes, maps=maps)
        prepared = prepare(table, settings)
        notes, settings = prepared.notes, prepared.settings
    with clock.stage("spectra"):
        solved, settings = solve(prepared, notes)
    try:
        check_testable(solved.meta, settings, after=_AFTER_SKIPPING if len(solved.skipped)
                       else "")
        return _tested(solved, settings, notes, clock)
    except StudyAbortedError as exc:
        exc.with_outputs(skipped=solved.skipped, meshes=solved.meshes)
        raise
    except ValueError as exc:
        raise StudyAbortedError(str(exc), skipped=solved.skipped,
                                meshes=solved.meshes) from exc


_AFTER_SKIPPING = " after leaving out the meshes that could not be read or solved"


def _input_parameters(settings) -> dict:
    """The parameters of the inputs, for :attr:`StudyResult.parameters`."""
    return dict(on_invalid=settings.on_invalid, sides=settings.sides,
                allow_duplicate_meshes=settings.allow_duplicate_meshes)


def _tested(solved, settings, notes, clock) -> StudyResult:
    """The stages after the spectra, and the result."""
    with clock.stage("descriptors"):
        described = describe(solved, settings, notes)
    with clock.stage("group tests"):
        tested = run_group_tests(solved, described, settings, notes)
    grid, grid_cv = None, None
    if settings.sensitivity is not None:
        with clock.stage("sensitivity grid"):
            grid, grid_cv = run_sensitivity(solved, settings, notes)
    bone_maps = None
    if settings.maps is not None:
        with clock.stage("maps"):
            bone_maps = run_maps(solved, tested, settings, notes)
    with clock.stage("figure data"):
        figure_data = collect_figure_data(solved.meta, described.features, solved.spectra,
                                          tested.results, list(tested.tables), settings)
        parameters = parameter_record(solved, tested, settings)
        if bone_maps is not None:
            parameters["maps"] = maps_record(settings, bone_maps)
    return StudyResult(
        results=tested.results, tables=tested.tables, corrected=tested.corrected,
        meta=solved.meta, features=described.features, feature_names=described.feature_names,
        spectra=solved.spectra, sensitivity=grid, sensitivity_cv=grid_cv,
        parameters={**parameters, **_input_parameters(settings)},
        notes=notes, timings=clock.total(), meshes=solved.meshes,
        example_row=solved.example_row, example_spectrum=solved.example_spectrum,
        skipped=solved.skipped, pairwise=tested.pairwise, figure_data=figure_data,
        maps=bone_maps)
