"""Checks of a study's mesh table before any mesh is read, and the notes it gives.

The table is checked as a spreadsheet gives it: required columns present (a misspelt
one named with its closest match), one mesh per subject, side and bone, no missing group
or covariate value, labels that cannot split one group silently, covariates that are
numbers or factors as intended, and mesh files that exist. :func:`run_study
<sklearn_gsgw.study.run_study>` and the ``gsgw study`` command both call these.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from .._filesystem import printable
from .._messages import did_you_mean, listing
from ..datasets._names import bone_key
from ..stats.design import normalize_label
from .names import bone_label, side_label

__all__ = ["MAX_CODE_LEVELS", "REQUIRED_COLUMNS", "check_columns", "check_labels",
           "check_mesh_files", "check_numeric_covariate", "check_table", "cohort_notes",
           "merged_bone_aliases", "normalized_covariates"]

#: Columns every mesh table has (the loaders' and make_carpal_cohort's).
REQUIRED_COLUMNS = ("subject", "side", "bone", "mesh")

#: Distinct integer codes ("01", "02", ...) in a text column up to which it is read as a
#: factor (site, scanner); more, or any non-integer ("24.5"), make it a measurement as text.
MAX_CODE_LEVELS = 5


def normalized_covariates(covariates) -> tuple[str, ...]:
    """Covariate column names as a tuple without repeats (None: none; a comma-separated
    string is split)."""
    if covariates is None:
        return ()
    if isinstance(covariates, str):
        covariates = [c.strip() for c in covariates.split(",") if c.strip()]
    return tuple(dict.fromkeys(str(c) for c in covariates))


def check_columns(table: pd.DataFrame, columns, *, source: str | None = None) -> None:
    """Raise a ValueError if ``table`` lacks some of ``columns``, naming the closest matches.

    ``source`` names where the columns should have come from (a metadata file, a
    manifest); the message then lists the columns present other than ``mesh`` and
    ``path``. Without it the message speaks of the table and lists all its columns.
    """
    missing = [c for c in columns if c not in table.columns]
    if not missing:
        return
    suggestion = did_you_mean(missing, table.columns)
    if source is None:
        raise ValueError(f"table is missing the column(s) {missing}{suggestion}; it has "
                         f"{list(table.columns)}")
    present = [c for c in table.columns if c not in ("mesh", "path")]
    raise ValueError(f"no column(s) {missing} in {source}{suggestion}; the columns present "
                     f"are {present}")


def check_table(table, group_column, covariates=()) -> pd.DataFrame:
    """``table`` with its labels normalized, or a ValueError if it cannot be studied by
    ``group_column`` and ``covariates``.

    Refused: not a DataFrame, a required column missing, no rows, a subject with several
    meshes of one side and bone, the group column among the covariates, a subject without
    a group or covariate value, labels that would split a group (:func:`check_labels`),
    and text covariates that are numbers in disguise (:func:`check_numeric_covariate`).

    Returns
    -------
    DataFrame
        ``table`` itself, or a copy in which the text labels of the subject, side, bone,
        group and covariate columns are normalized (:func:`~sklearn_gsgw.stats.normalize_labels`:
        NFKC, invisible format characters removed, stripped; the undecodable bytes of
        a file name, as lone surrogates, shown as U+FFFD), so that every later stage
        sees one spelling per label and can print it.
    """
    if not isinstance(table, pd.DataFrame):
        raise ValueError(f"table must be a pandas DataFrame, got {type(table).__name__}")
    check_columns(table, [*REQUIRED_COLUMNS, group_column, *covariates])
    if len(table) == 0:
        raise ValueError("table has no rows")
    if group_column in covariates:
        raise ValueError(f"the group column {group_column!r} cannot also be a covariate")
    check_labels(table["subject"], "subject", fold_case=False)
    table = _with_normalized_labels(table, ["subject", "side", "bone"])
    keys = ["subject", "side", "bone"]
    repeated = table[table.duplicated(keys, keep=False)]
    if len(repeated):
        shown = [f"{r.subject}/{r.side}/{r.bone}" for r in
                 repeated.drop_duplicates(keys).itertuples()]
        raise ValueError(f"each subject needs one mesh per side and bone, but {len(shown)} "
                         f"(subject/side/bone) have several rows: {listing(shown)}; select "
                         "one (e.g. one visit) first")
    for column, what in [(group_column, "group column"), *((c, "covariate") for c in covariates)]:
        if table[column].isna().any():
            bad = subjects_missing(table, column)
            raise ValueError(f"{what} {column!r} is missing for {len(bad)} subject(s): "
                             f"{listing(bad)}")
        check_labels(table[column], f"{what} {column!r}", table["subject"])
    table = _with_normalized_labels(table, [group_column, *covariates])
    for column in covariates:
        check_numeric_covariate(table, column)
    return table


def subjects_missing(table: pd.DataFrame, column) -> list[str]:
    """The subjects with a row that has no ``column`` value, as messages name them:
    ``"90003"`` when none of its rows has one, ``"WR007 (only its Right wrist, Scaphoid
    row)"`` when its other rows have one."""
    absent = table[column].isna().to_numpy()
    subjects = table["subject"].astype(str).to_numpy()
    named = []
    for subject in dict.fromkeys(subjects[absent]):
        rows = np.flatnonzero(subjects == subject)
        missing = rows[absent[rows]]
        if len(missing) == len(rows):
            named.append(subject)
            continue
        where = "; ".join(f"{side_label(table['side'].iat[i])}, {bone_label(table['bone'].iat[i])}"
                          for i in missing)
        named.append(f"{subject} (only its {where} row{'s' if len(missing) > 1 else ''})")
    return named


def _normalized(value):
    """A text label as the study compares and shows it: the undecodable bytes of a file
    name (lone surrogates) as U+FFFD, then :func:`~sklearn_gsgw.stats.design.normalize_label`."""
    return normalize_label(printable(value)) if isinstance(value, str) else value


def _with_normalized_labels(table: pd.DataFrame, columns) -> pd.DataFrame:
    """``table``, or a copy with the text cells of ``columns`` normalized
    (:func:`_normalized`) where that changes any."""
    changed = {}
    for column in dict.fromkeys(columns):
        values = table[column]
        if values.dtype.kind in "biufcmM" or isinstance(values.dtype, pd.CategoricalDtype):
            continue
        normalized = values.map(_normalized)
        if not normalized.equals(values):
            changed[column] = normalized
    if not changed:
        return table
    normalized_table = table.assign(**changed)
    normalized_table.attrs = dict(table.attrs)
    return normalized_table


def check_mesh_files(table: pd.DataFrame) -> None:
    """Every ``mesh`` entry that is a path must exist: an absent file is an error of the
    table (as in :func:`~sklearn_gsgw.datasets.load_manifest`), not a mesh to skip. Relative
    paths are read from the current folder, which is rarely the one they were written for."""
    paths = [os.fspath(m) for m in table["mesh"] if isinstance(m, (str, os.PathLike))]
    missing = [p for p in paths if not os.path.exists(p)]
    if not missing:
        return
    hint = ""
    if any(p.startswith("~") for p in missing):
        hint = "; '~' is not expanded: pass os.path.expanduser(path)"
    elif any(not os.path.isabs(p) for p in missing):
        hint = (f"; relative paths are read from the current folder ({os.getcwd()}): make them "
                "absolute, e.g. table['mesh'] = [str(folder / p) for p in table['mesh']] with "
                "folder a pathlib.Path, or list the files in a manifest CSV and read it with "
                "load_manifest, which resolves them against the manifest's folder")
    raise ValueError(f"{len(missing)} of the {len(paths)} mesh file(s) in the table's 'mesh' "
                     f"column do not exist: {listing(missing)}{hint}")


def check_labels(values: pd.Series, what: str, subjects: pd.Series | None = None, *,
                 fold_case: bool = True) -> None:
    """Labels that would split one group silently: numbers mixed with text (``2`` and
    ``"2"``, as a spreadsheet's text cell gives), or text that differs only in case (with
    ``fold_case``), in invisible format characters (a zero-width space, a byte-order
    mark), in Unicode compatibility forms (a fullwidth ``"Ｆ"``) or in surrounding blanks
    (``"F"``, ``"F "``, ``"f"``, ``"F\u200b"``). The message shows each spelling as its
    ``repr`` and, given ``subjects`` (aligned with ``values``), the subjects that use it."""
    # Python's equality, not pandas' hash table (pandas 2.1, the floor, takes lone surrogates that
    # differ, "F\udce8" and "F\udce9", for one label)
    labels = list(dict.fromkeys(values.tolist()))
    kinds = {"number" if isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
             else "text" if isinstance(v, str) else type(v).__name__ for v in labels}
    if {"number", "text"} <= kinds:
        shown = [repr(v) for v in labels]
        raise ValueError(f"{what} mixes numbers and text ({listing(shown)}): the same label "
                         "would count as two groups; make the column one type")
    if kinds != {"text"}:
        return
    variants = {}
    for label in labels:
        key = _normalized(label)
        variants.setdefault(key.casefold() if fold_case else key, []).append(label)
    clashes = [" / ".join(_spelling(v, values, subjects) for v in sorted(group))
               for group in variants.values() if len(group) > 1]
    if clashes:
        case = "case, " if fold_case else ""
        raise ValueError(f"{what} has labels that differ only in {case}invisible characters, "
                         f"Unicode compatibility forms or surrounding blanks "
                         f"({listing(clashes)}): they would count as different "
                         f"{'groups' if fold_case else 'values'}; make them identical in the "
                         "metadata")


def _spelling(label: str, values: pd.Series, subjects: pd.Series | None) -> str:
    """``'F\u200b' (subjects 90002, 90004)``: a spelling and who uses it."""
    if subjects is None:
        return repr(label)
    who = list(dict.fromkeys(subjects[values == label].astype(str)))
    return f"{label!r} (subject{'s' if len(who) > 1 else ''} {listing(who[:5])}" + (
        f" and {len(who) - 5} more)" if len(who) > 5 else ")")


def check_numeric_covariate(table: pd.DataFrame, column: str) -> None:
    """A text column whose values are mostly numbers is a numeric covariate with typos (a
    decimal comma, "n/a") or stored as text, not a factor with a level per value: refuse
    it, naming the cells, or saying how to make it a number or a factor. Text integer
    codes with few levels (at most :data:`MAX_CODE_LEVELS`, or half the subjects) are a
    factor, as written."""
    values = table[column]
    if values.dtype.kind in "biufc" or isinstance(values.dtype, pd.CategoricalDtype):
        return
    present = values.dropna()
    text = pd.to_numeric(present, errors="coerce").isna()
    if len(present) and not text.any() and present.map(type).eq(str).all() and (
            _measurement_like(present, table["subject"].nunique())):
        shown = listing(repr(v) for v in present.unique())
        raise ValueError(f"covariate {column!r} is text that holds only numbers ({shown}), "
                         "which would be encoded as a factor with one level per value; make "
                         "it numeric (pandas.to_numeric) for a numeric covariate, or a pandas "
                         "'category' for a factor")
    if text.any() and (~text).mean() >= 0.5:
        bad = table.loc[present.index[text.to_numpy()], [column, "subject"]]
        cells = [f"{v!r} (subject {s})" for v, s in bad.drop_duplicates().itertuples(index=False)]
        raise ValueError(f"covariate {column!r} holds numbers except for {listing(cells)}; "
                         "correct those cells (a decimal comma? a placeholder?), or it would "
                         "be encoded as a factor with one level per value")


def _measurement_like(numbers_as_text: pd.Series, n_subjects: int) -> bool:
    """Whether numbers written as text are measurements (a non-integer, or more distinct
    values than a coding of sites or scanners has) rather than factor codes."""
    integers = numbers_as_text.str.strip().str.fullmatch(r"[+-]?\d+").all()
    return not integers or numbers_as_text.nunique() > max(MAX_CODE_LEVELS, n_subjects // 2)


def cohort_notes(table: pd.DataFrame, group_column) -> list[str]:
    """What the per-bone-side tables will not say: subjects whose group differs between
    their meshes (allowed, e.g. an injured and a healthy wrist, but often a typo in a
    manifest), and for each side and bone the subjects of that side that have no mesh of it."""
    notes = []
    groups = table.groupby("subject", sort=False)[group_column].unique()
    varying = groups[groups.map(len) > 1]
    if len(varying):
        shown = [f"{s} ({'/'.join(map(str, g))})" for s, g in varying.items()]
        notes.append(f"the group {group_column!r} differs between the meshes of "
                     f"{len(varying)} subject(s): {listing(shown)}; each bone-side test uses "
                     "the label of that mesh")
    for side, rows in table.groupby("side", sort=True):
        subjects = set(rows["subject"])
        for bone, of_bone in rows.groupby("bone", sort=True):
            missing = sorted(subjects - set(of_bone["subject"]), key=str)
            if missing:
                notes.append(f"{side_label(side)}, {bone_label(bone)}: {len(missing)} of the "
                             f"{len(subjects)} subjects of this side have no mesh: "
                             f"{listing(missing)}")
    return notes


def merged_bone_aliases(table: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """``table`` with the spellings of one bone made one, and the note that says so.

    A known bone written both as its code and as its anatomical name, or in two cases
    (``"cap"``, ``"Capitate"``), would make two bone-sides; its rows get the code
    (:data:`~sklearn_gsgw.datasets.ALL_BONES`; another bone its lower-case name). A
    table with one spelling per bone is returned unchanged.
    """
    keys = table["bone"].map(bone_key)
    spellings = table.groupby(keys, sort=False)["bone"].unique()
    mixed = spellings[spellings.map(len) > 1]
    if mixed.empty:
        return table, []
    merged = table.assign(bone=table["bone"].where(~keys.isin(mixed.index), keys))
    merged.attrs = dict(table.attrs)
    shown = [f"{' / '.join(map(repr, sorted(map(str, names))))} as {key!r}"
             for key, names in mixed.items()]
    return merged, [f"bone names that name the same bone are studied as one: {listing(shown)}"]
