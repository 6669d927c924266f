"""The stages of :func:`~sklearn_gsgw.study.run_study`, in the order it runs them.

Each stage is a function of the :class:`~.parameters.StudySettings` and of what the
stages before it returned, and appends what it adjusted or left out to ``notes``:

1. :func:`prepare` -- the table's notes, sides and files, whether it can be tested and
   whether the grid can run, the identity of its meshes (:class:`Prepared`);
2. :func:`solve` -- one spectrum per mesh, a bad mesh failing, skipped or repaired, and the
   QC table of the meshes (:class:`Solved`);
3. :func:`describe` -- the descriptor matrices and the cohort flags (:class:`Described`);
4. :func:`run_group_tests` -- the plan, the tests and their tables (:class:`Tested`);
5. :func:`run_sensitivity` -- the grid on one bone-side;
6. :func:`parameter_record` -- every parameter of the run, for the report.

The table itself and the parameters are checked before the first stage
(:mod:`.table_checks`, :mod:`.parameters`). A new stage is a function here that takes
the results of the stages it needs, and a field of :class:`~.result.StudyResult` for
what it gives.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .._filesystem import check_writable_folder
from .._messages import listing
from .._parallel import parallel_map
from .._version import __version__
from ..spectrum import LBOSpectrum, Spectrum
from ..stats.design import covariate_encodings
from .aborts import StudyAbortedError, check_testable, pooling_notes
from .cohort_checks import cohort_flags
from .coordinate_systems import coordinate_system_notes
from .features import descriptor_estimator, descriptor_matrices
from .group_tests import (
    PlannedTest,
    bone_side_seed,
    n_components_cap,
    pairwise_table,
    plan_tests,
    requested_n_components,
    run_test,
    subject_rows,
)
from .identity import duplicate_mesh_notes, input_digests
from .maps import check_map_choice
from .mesh_qc import mesh_qc_table
from .names import row_label, row_labels
from .parameters import StudySettings
from .result import SKIPPED_COLUMNS
from .sensitivity import (
    MIN_GRID_N_EIGS,
    choose_sensitivity,
    grid_cap_notes,
    grid_groups_problem,
    sensitivity_grid,
)
from .sides import (
    MIRRORED,
    ORIGINAL_SIDE,
    POOLED,
    check_side_covariate,
    pool_sides,
    pooled_covariates,
)
from .spectra import MeshTask, example_spectrum, spectrum_estimator, study_spectra
from .table_checks import check_mesh_files, cohort_notes, merged_bone_aliases
from .tables import design_notes, results_table, side_tables, test_cap_notes

__all__ = ["Described", "Prepared", "Solved", "Tested", "describe", "parameter_record",
           "prepare", "run_group_tests", "run_sensitivity", "solve"]


# --------------------------------------------------------------------------- 1. prepare


def _grid_problem(settings: StudySettings, meta: pd.DataFrame) -> str:
    """Why the sensitivity grid cannot run on this study, or ``""``."""
    if settings.test != "manova" or settings.covariates:
        return (f"it is a one-way MANOVA grid, and this study's model is {settings.formula} "
                f"({settings.test})")
    if not settings.sensitivity_n_eigs:
        return f"it needs at least {MIN_GRID_N_EIGS} eigenvalues (n_eigs = {settings.n_eigs})"
    return grid_groups_problem(meta, *settings.sensitivity, settings.group_column)


@dataclass(frozen=True, eq=False)
class Prepared:
    """The table of the meshes to solve (index 0..n-1), the settings, the first notes,
    and the input meshes the study leaves out before solving (``left_out``, with a
    ``reason``: the left bones of subjects with both sides, when the sides are pooled)."""

    table: pd.DataFrame
    settings: StudySettings
    notes: list
    left_out: pd.DataFrame | None


def _sides(table: pd.DataFrame, settings: StudySettings):
    """The table, settings, rows left out and notes of the study's choice of sides: as
    they are, or pooled (left meshes to be mirrored; the covariate ``side`` and the grid's
    side follow)."""
    check_side_covariate(settings.covariates, settings.pooled)
    if not settings.pooled:
        return table, settings, None, []
    table, left_out, notes = pool_sides(table)
    grid = settings.sensitivity
    if isinstance(grid, tuple):  # a chosen bone-side; "auto" is chosen after the pooling
        grid = (POOLED, grid[1])
    maps = settings.maps
    if isinstance(maps, tuple):  # chosen bone-sides: the pooled side of each bone
        maps = tuple(dict.fromkeys((POOLED, bone) for _, bone in maps))
    settings = dataclasses.replace(settings, covariates=pooled_covariates(settings.covariates),
                                   sensitivity=grid or None, maps=maps)
    return table, settings, left_out, notes


def prepare(table: pd.DataFrame, settings: StudySettings) -> Prepared:
    """The checked table, the settings and the first notes.

    The notes are the loader's (``table.attrs["notes"]``), the bone names merged
    (:func:`merged_bone_aliases`), the pooling of the sides and :func:`cohort_notes`;
    the grid is dropped, with a note, when it cannot run. Then the mesh files, the
    coordinate systems they declare (:func:`~.coordinate_systems.coordinate_system_notes`:
    RAS next to LPS is refused for a bone-side that may be mapped), the testability of the
    cohort (:func:`check_testable`, before any mesh is read), the ``memory`` folder and
    the identity of the meshes (:mod:`.identity`) are checked.
    """
    notes = list(table.attrs.get("notes", []))
    table, merged = merged_bone_aliases(table)
    table, settings, left_out, pooled = _sides(table, settings)
    check_map_choice(table, settings.maps)
    settings, chosen = choose_sensitivity(table, settings)
    notes += [*merged, *pooled, *chosen, *cohort_notes(table, settings.group_column)]
    table = table.reset_index(drop=True)
    if settings.sensitivity is not None:
        why = _grid_problem(settings, table)
        if why:
            notes.append(f"sensitivity grid skipped: {why}")
            settings = dataclasses.replace(settings, sensitivity=None)
    check_mesh_files(table)
    notes += coordinate_system_notes(table, settings.maps)
    check_testable(table, settings)
    if isinstance(settings.memory, (str, os.PathLike)):  # else every mesh fails on it
        check_writable_folder(settings.memory, what="the spectrum cache",
                              hint="pass another memory= folder")
    # refused here by the files' bytes; allowed ones are noted by solve, by mesh content
    duplicate_mesh_notes(table, input_digests(table["mesh"]),
                         allow=settings.allow_duplicate_meshes, what="file content")
    return Prepared(table=table, settings=settings, notes=notes, left_out=left_out)


# --------------------------------------------------------------------------- 2. solve


@dataclass(frozen=True, eq=False)
class Solved:
    """The meshes that could be read and solved.

    ``meta`` is the table without its ``mesh`` column, one row per solved mesh (index
    0..n-1), aligned with ``spectra`` (summaries, or full spectra with SIHKS) and
    ``mesh_names`` (file or row, for messages; ``" (mirrored)"`` added to a mirrored
    one). ``skipped`` lists the meshes left out, ``meshes`` is the QC table of every
    input mesh (:func:`~.mesh_qc.mesh_qc_table`); ``example_row`` /
    ``example_spectrum`` is the one mesh kept in full; ``tasks`` are the
    :class:`~.spectra.MeshTask` of ``meta``'s rows (read again for the maps).
    """

    meta: pd.DataFrame
    spectra: list
    mesh_names: list
    skipped: pd.DataFrame
    meshes: pd.DataFrame
    lbo: LBOSpectrum
    example_row: int
    example_spectrum: Spectrum
    tasks: list = dataclasses.field(default_factory=list)


def _tasks(table: pd.DataFrame) -> list[MeshTask]:
    labels = row_labels(table)
    mirror = (table[MIRRORED].to_numpy(dtype=bool) if MIRRORED in table.columns
              else np.zeros(len(table), dtype=bool))
    return [MeshTask(i, item, label, bool(m)) for i, (item, label, m)
            in enumerate(zip(table["mesh"], labels, mirror, strict=True))]


def _skipped_table(table: pd.DataFrame, errors) -> pd.DataFrame:
    rows = [i for i, error in enumerate(errors) if error is not None]
    side = table[ORIGINAL_SIDE] if ORIGINAL_SIDE in table.columns else table["side"]
    return pd.DataFrame({"path": [row_label(table, i) for i in rows],
                         "subject": table["subject"].iloc[rows].astype(str).to_list(),
                         "bone": table["bone"].iloc[rows].to_list(),
                         "side": side.iloc[rows].to_list(),
                         "reason": [errors[i] for i in rows]}, columns=list(SKIPPED_COLUMNS))


def _skipped_notes(skipped: pd.DataFrame) -> list[str]:
    if skipped.empty:
        return []
    names = [f"{row.path} ({row.reason})" for row in skipped.itertuples(index=False)]
    return [f"{len(skipped)} mesh(es) could not be read or solved and were left out "
            f"(on_error='skip'; listed in skipped.csv): {listing(names)}"]


def _none_solved(skipped: pd.DataFrame, meshes: pd.DataFrame) -> StudyAbortedError:
    first = skipped["reason"].iloc[0]
    return StudyAbortedError(f"none of the {len(skipped)} meshes could be read or solved "
                             f"(the first: {first})", skipped=skipped, meshes=meshes)


def _repair_notes(meshes: pd.DataFrame) -> list[str]:
    repaired = meshes[meshes["repairs"] != ""]
    if repaired.empty:
        return []
    shown = [f"{row.path} ({row.repairs})" for row in repaired.itertuples(index=False)]
    return [f"{len(repaired)} mesh(es) were repaired before their spectra were computed "
            f"(on_invalid='repair'; listed in meshes.csv): {listing(shown)}"]


def _identity_notes(table, facts, settings, skipped, meshes) -> list[str]:
    """The check of :mod:`.identity` on the meshes as read (their vertices and faces)."""
    try:
        return duplicate_mesh_notes(table, [None if f is None else f.digest for f in facts],
                                    allow=settings.allow_duplicate_meshes, what="mesh content")
    except ValueError as exc:
        raise StudyAbortedError(str(exc), skipped=skipped, meshes=meshes) from None


def solve(prepared: Prepared, notes: list):
    """One spectrum per mesh, with ``settings.n_solve`` eigenpairs (:func:`study_spectra`).

    Each mesh is read, mirrored where the sides are pooled, checked or repaired
    (``settings.on_invalid``) and solved. Under ``on_error="skip"`` the meshes that
    cannot be read or solved are left out and noted; every repair is noted; meshes
    identical as read are refused (or noted). The grid is dropped, with a note, when
    skipping leaves its bone-side untestable. The example mesh is the first of the grid's
    bone-side, else the first mesh.

    Returns
    -------
    solved : Solved
    settings : StudySettings
        Without the grid when skipping left it untestable.

    Raises
    ------
    StudyAbortedError
        When no mesh could be read or solved, or two are identical.
    """
    table, settings = prepared.table, prepared.settings
    lbo = spectrum_estimator(settings.n_solve, n_jobs=settings.n_jobs, cache=settings.memory,
                             verbose=settings.verbose, on_invalid=settings.on_invalid)
    tasks = _tasks(table)
    spectra, facts, errors = study_spectra(lbo, tasks, keep_all=settings.keep_all,
                                           on_error=settings.on_error)
    skipped = _skipped_table(table, errors)
    meshes = mesh_qc_table(table, facts, errors, prepared.left_out)
    if len(skipped) == len(table):
        raise _none_solved(skipped, meshes)
    notes.extend(_skipped_notes(skipped))
    notes.extend(_repair_notes(meshes))
    notes.extend(_identity_notes(table, facts, settings, skipped, meshes))
    used = [i for i, error in enumerate(errors) if error is None]
    meta = table.iloc[used].reset_index(drop=True).drop(columns=["mesh"])
    if settings.sensitivity is not None and len(skipped):
        why = grid_groups_problem(meta, *settings.sensitivity, settings.group_column)
        if why:
            notes.append(f"sensitivity grid skipped: after leaving out the meshes that could "
                         f"not be read or solved, {why}")
            settings = dataclasses.replace(settings, sensitivity=None)
    spectra = [spectra[i] for i in used]
    row = int(subject_rows(meta, *settings.sensitivity)[0]) if settings.sensitivity else 0
    example = example_spectrum(lbo, spectra, tasks[used[row]], row, keep_all=settings.keep_all)
    names = [tasks[i].label + (" (mirrored)" if tasks[i].mirror else "") for i in used]
    return Solved(meta=meta, spectra=spectra, mesh_names=names, skipped=skipped, meshes=meshes,
                  lbo=lbo, example_row=row, example_spectrum=example,
                  tasks=[tasks[i] for i in used]), settings


# --------------------------------------------------------------------------- 3. describe


@dataclass(frozen=True, eq=False)
class Described:
    """The descriptor matrices (rows aligned with ``Solved.meta``), their feature names,
    and the flag kinds (``"units"``, ``"resolution"``) of each (side, bone, descriptor)
    concerned by a cohort note (:func:`~.cohort_checks.cohort_flags`)."""

    features: dict
    feature_names: dict
    flags: dict


def describe(solved: Solved, settings: StudySettings, notes: list) -> Described:
    """Every descriptor of the first ``settings.n_eigs`` eigenpairs of each spectrum."""
    spectra = [s.truncate(settings.n_eigs) for s in solved.spectra]
    features, names = descriptor_matrices(spectra, settings.descriptors, settings.resolution,
                                          settings.n_eigs, mesh_names=solved.mesh_names)
    checks, flags = cohort_flags(solved.meta, solved.spectra, settings.group_column,
                                 settings.descriptors)
    notes.extend(checks)
    return Described(features=features, feature_names=names, flags=flags)


# --------------------------------------------------------------------------- 4. group tests


@dataclass(frozen=True, eq=False)
class Tested:
    """The planned tests and their outcomes (None where not run), ``results`` (one row per
    test), the per-side ``tables`` and ``corrected`` tables, and ``pairwise``."""

    plan: list
    outcomes: list
    results: pd.DataFrame
    tables: dict
    corrected: dict
    pairwise: pd.DataFrame | None


def _task(planned: PlannedTest, features, meta, settings: StudySettings):
    """The arguments of :func:`run_test` for one planned test."""
    covariates = (meta.iloc[planned.rows][list(settings.covariates)].reset_index(drop=True)
                  if settings.covariates else None)
    seed = bone_side_seed(settings.entropy, planned.side, planned.bone)
    return (features[planned.descriptor][planned.rows], planned.y, covariates,
            dict(statistic=settings.statistic, n_permutations=settings.n_permutations,
                 n_components=planned.n_components, test=settings.test, metric="euclidean",
                 random_state=seed))


def run_group_tests(solved: Solved, described: Described, settings: StudySettings,
                    notes: list) -> Tested:
    """Plan and run the (side, bone, descriptor) tests; a ValueError when none can run.

    The tests run in this process (a test takes milliseconds, less than shipping it to a
    worker); every descriptor of a bone-side gets that bone-side's seed.
    """
    meta, features = solved.meta, described.features
    plan = plan_tests(meta, features, settings.group_column, settings.n_components,
                      covariates=settings.covariates, test=settings.test,
                      statistic=settings.statistic)
    untested = list(dict.fromkeys(f"{p.where}: {p.note}" for p in plan if not p.testable))
    if not any(p.testable for p in plan):
        raise ValueError("no bone-side can be tested: " + "; ".join(untested))
    tasks = [_task(p, features, meta, settings) for p in plan if p.testable]
    done = iter(parallel_map(run_test, tasks, n_jobs=1, verbose=settings.verbose,
                             desc="group tests", unit="test"))
    outcomes = [next(done) if p.testable else None for p in plan]
    n_skipped = solved.skipped.groupby(["side", "bone"]).size().to_dict()
    results = results_table(plan, outcomes, settings.formula, n_skipped, described.flags,
                            settings.test)
    notes.extend(untested)
    notes.extend(pooling_notes(meta, settings))
    if settings.test == "manova":
        notes.extend(test_cap_notes(results, settings.n_components))
    notes.extend(design_notes(results))
    tables, corrected = side_tables(results, settings.test)
    return Tested(plan=plan, outcomes=outcomes, results=results, tables=tables,
                  corrected=corrected, pairwise=pairwise_table(plan, outcomes))


# --------------------------------------------------------------------------- 5. sensitivity


def run_sensitivity(solved: Solved, settings: StudySettings, notes: list):
    """The grid's MANOVA p table and ``cv_results_`` for ``settings.sensitivity``."""
    meta = solved.meta
    rows = subject_rows(meta, *settings.sensitivity)
    y = meta[settings.group_column].to_numpy()[rows]
    n_groups = len(np.unique(y))
    n_components = requested_n_components(settings.n_components, len(rows), n_groups,
                                          statistic=settings.statistic)
    table, cv, sizes = sensitivity_grid(
        [solved.spectra[i] for i in rows], y, resolutions=settings.sensitivity_resolutions,
        n_eigs=settings.sensitivity_n_eigs, n_components=n_components,
        statistic=settings.statistic)
    notes.extend(grid_cap_notes(sizes, n_components_cap(n_components, len(rows), n_groups,
                                                        statistic=settings.statistic)))
    return table, cv


# --------------------------------------------------------------------------- 6. record


def parameter_record(solved: Solved, tested: Tested, settings: StudySettings) -> dict:
    """``StudyResult.parameters``: every parameter of the run, the version and the seed."""
    s, grid = settings, settings.sensitivity is not None
    gsgw = descriptor_estimator("gsgw", s.resolution, s.n_eigs)
    return dict(
        group_column=s.group_column, descriptors=list(s.descriptors), n_eigs=s.n_eigs,
        n_eigs_solved=s.n_solve, resolution=s.resolution, n_components=s.n_components,
        n_permutations=s.n_permutations, statistic=s.statistic, random_state=s.seed,
        test=s.test, covariates=list(s.covariates), formula=s.formula,
        covariate_encodings=covariate_encodings(solved.meta[list(s.covariates)]),
        laplacian=solved.lbo.laplacian, mass=solved.lbo.mass, gsgw_kernel=gsgw.kernel,
        gsgw_lpfactor=gsgw.lpfactor,
        sensitivity=list(s.sensitivity) if grid else None,
        sensitivity_choice=(("chosen by sensitivity='auto': the right hamate when testable, "
                             "else the first testable bone-side" if s.sensitivity_auto
                             else "given") if grid else None),
        sensitivity_resolutions=list(s.sensitivity_resolutions) if grid else None,
        sensitivity_n_eigs=list(s.sensitivity_n_eigs) if grid else None,
        correction_family="the tested bones of one side, per descriptor and per test",
        on_error=s.on_error, n_meshes=len(solved.meta), n_skipped=len(solved.skipped),
        sides=list(tested.tables), version=__version__,
    )
