"""The study's tables: one row per test, corrected p-values and the paper's per-side layout."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..stats import correct_pvalues
from .group_tests import ALPHA, AUTO_N_COMPONENTS, MIN_DEN_DF
from .names import DESCRIPTORS, bone_label, side_label

__all__ = ["FLAG_TEXTS", "METHODS", "MIN_DEN_DF", "add_corrections", "design_notes",
           "group_sizes_text", "join_notes", "results_table", "side_tables", "test_columns"]

#: p-value columns of ``results`` shown in the tables, by test, with their labels.
TEST_COLUMNS = {
    "manova": {"manova_p": "MANOVA p", "permutation_p": "permutation p"},
    "permanova": {"permutation_p": "PERMANOVA p"},
}
METHODS = {"holm": "Holm", "fdr_bh": "BH"}

#: The text a cohort flag adds to the ``note`` column, by kind.
FLAG_TEXTS = {"units": "units? surface areas span an implausible range (see the notes)",
              "resolution": "vertex counts differ (see the notes)"}


def test_columns(test: str = "manova") -> dict:
    """``{results column: table label}`` of the p-values of ``test``."""
    return TEST_COLUMNS[test]


def add_corrections(results: pd.DataFrame) -> pd.DataFrame:
    """Holm and Benjamini-Hochberg across the bones of one side, per descriptor and test.

    Untested bone-sides (NaN p) are left out of their family and stay NaN.
    """
    results = results.copy()
    for test in ("manova_p", "permutation_p"):
        for method in METHODS:
            column = f"{test}_{method}"
            results[column] = np.nan
            for _, index in results.groupby(["side", "descriptor"], sort=False).groups.items():
                corrected = correct_pvalues(results.loc[index, test].to_numpy(dtype=np.float64),
                                            method=method)
                results.loc[index, column] = np.asarray(corrected, dtype=np.float64)
    return results


def side_tables(results: pd.DataFrame, test: str = "manova"):
    """Wide per-side tables (bones × (descriptor, test)) and their corrected versions."""
    columns = test_columns(test)
    tables, corrected = {}, {}
    for side, part in results.groupby("side", sort=False):
        bones = [bone_label(b) for b in dict.fromkeys(part["bone"])]
        labels = [DESCRIPTORS.get(d, d) for d in dict.fromkeys(part["descriptor"])]
        wide = pd.DataFrame(
            index=pd.Index(bones, name="bone"), dtype=np.float64,
            columns=pd.MultiIndex.from_product([labels, list(columns.values())],
                                               names=["descriptor", "test"]))
        corr = pd.DataFrame(
            index=wide.index, dtype=np.float64,
            columns=pd.MultiIndex.from_product(
                [labels, list(columns.values()), list(METHODS.values())],
                names=["descriptor", "test", "method"]))
        for row in part.itertuples(index=False):
            bone, label = bone_label(row.bone), DESCRIPTORS.get(row.descriptor)
            for column, test_label in columns.items():
                wide.loc[bone, (label, test_label)] = getattr(row, column)
                for method, method_label in METHODS.items():
                    corr.loc[bone, (label, test_label, method_label)] = \
                        getattr(row, f"{column}_{method}")
        tables[side], corrected[side] = wide, corr
    return tables, corrected


def test_cap_notes(results: pd.DataFrame, n_components) -> list[str]:
    """Summarize the tests whose PCA used fewer than ``n_components`` components (for
    ``"auto"``, fewer than :data:`~.group_tests.AUTO_N_COMPONENTS`)."""
    tested = results[results["manova_p"].notna()]
    auto = n_components == "auto"
    asked = AUTO_N_COMPONENTS if auto else n_components
    capped = tested[tested["n_components"] < asked]
    if capped.empty:
        return []
    sizes = "/".join(map(str, sorted(capped["n_components"].unique())))
    why = (f"n_components='auto': the most, up to {asked}, whose MANOVA F keeps "
           f"{MIN_DEN_DF} denominator degrees of freedom, so that few subjects do not "
           "leave the tests without power; " if auto else "")
    return [f"PCA components {'lowered' if auto else 'capped'} to {sizes} instead of {asked} "
            f"in {len(capped)} of {len(tested)} test{'' if len(tested) == 1 else 's'} ({why}"
            "at most n - g - c, and at most the descriptor matrix's numerical rank; see the "
            "note column of results.csv)"]


def group_sizes_text(sizes: str) -> str:
    """``"F 10, M 9"`` for the ``group_sizes`` entry ``"F:10;M:9"``."""
    return ", ".join(" ".join(part.rsplit(":", 1)) for part in str(sizes).split(";"))


def _bone_sides(rows: pd.DataFrame) -> str:
    """``"Right wrist: Capitate, Hamate; Left wrist: Lunate"`` for the rows' bone-sides."""
    parts = []
    for side, part in rows.groupby("side", sort=False):
        bones = ", ".join(bone_label(b) for b in dict.fromkeys(part["bone"]))
        parts.append(f"{side_label(side)}: {bones}")
    return "; ".join(parts)


def design_notes(results: pd.DataFrame) -> list[str]:
    """The report's notes on the designs of the tests: the bone-sides whose permutation
    test cannot reach :data:`ALPHA`, the MANOVAs with few degrees of freedom, and each
    dispersion warning (:class:`~sklearn_gsgw.stats.DispersionTest` imbalance)."""
    notes = []
    tested = results[results["permutation_p"].notna()]
    floors = tested.drop_duplicates(["side", "bone"])
    blocked = floors[floors["min_p"] > ALPHA]
    if len(blocked):
        sizes = ", ".join(dict.fromkeys(
            f"{group_sizes_text(row.group_sizes)}: smallest p "
            f"{row.min_p:.3g}" for row in blocked.itertuples()))
        notes.append(f"{len(blocked)} of {len(floors)} tested bone-side"
                     f"{'s' if len(floors) != 1 else ''} cannot reach p <= {ALPHA} in the "
                     f"permutation test, whatever the data ({sizes}): "
                     f"{_bone_sides(blocked)}. Their p-values can only say that no "
                     f"difference was shown")
    few = tested[tested["few_df"]]
    if len(few):
        dfs = "/".join(f"{d:g}" for d in sorted(few["df_den"].unique()))
        one = len(few) == 1
        notes.append(f"{len(few)} of {len(tested)} MANOVA F test{'' if len(tested) == 1 else 's'} "
                     f"{'has' if one else 'have'} fewer than {MIN_DEN_DF} denominator degrees of "
                     f"freedom ({dfs}): {'its' if one else 'their'} F p "
                     f"{'rests' if one else 'rest'} on multivariate normality; read "
                     f"{'it' if one else 'them'} beside the permutation p ({_bone_sides(few)})")
    for row in tested[tested["dispersion_note"].str.startswith("the group dispersions")
                      ].itertuples():
        notes.append(f"{side_label(row.side)}, {bone_label(row.bone)}, "
                     f"{DESCRIPTORS.get(row.descriptor, row.descriptor)}: "
                     f"{row.dispersion_note}")
    return notes


def join_notes(*notes: str) -> str:
    """The non-empty ``notes`` joined by ``"; "``."""
    return "; ".join(n for n in notes if n)


def _design_notes(record: dict) -> str:
    """The ``note`` of a tested row about its design: an unreachable alpha, few df."""
    notes = []
    if record["min_p"] > ALPHA:
        how = (f"exact over {record['n_relabelings']:,} relabelings" if record["exact"]
               else f"{record['n_relabelings']:,} random relabelings")
        notes.append(f"cannot reach alpha = {ALPHA}: the smallest attainable permutation p is "
                     f"{record['min_p']:.3g} ({how})")
    if record["few_df"]:
        notes.append(f"the MANOVA F has {record['df_den']:g} denominator degree"
                     f"{'' if record['df_den'] == 1 else 's'} of freedom (fewer than "
                     f"{MIN_DEN_DF}): its p rests on normality, read the permutation p")
    return join_notes(*notes)


def result_row(planned, outcome, formula: str, n_skipped: int, flags=(), test="manova"
               ) -> dict:
    """One row of ``results`` for a :class:`~.group_tests.PlannedTest` and its
    :class:`~.group_tests.Outcome` (None: not run, so NaN p-values and the plan's note);
    ``flags`` are the kinds of cohort flag of the row (mixed units or resolutions of the
    bone-side), whose :data:`FLAG_TEXTS` are added to the note."""
    p = planned
    flag = join_notes(*(FLAG_TEXTS[kind] for kind in flags))
    record = dict(side=p.side, bone=p.bone, descriptor=p.descriptor, n_samples=len(p.rows),
                  n_skipped=int(n_skipped), n_groups=p.n_groups, group_sizes=p.group_sizes,
                  n_components=p.n_components, statistic=np.nan, f_value=np.nan,
                  df_num=np.nan, df_den=np.nan, df_resid=np.nan, manova_p=np.nan,
                  permutation_p=np.nan, exact=False, n_relabelings=0, min_p=np.nan,
                  partial_eta2=np.nan, effect_null=np.nan, z=np.nan, r2=np.nan,
                  dispersion_p=np.nan,
                  dispersion_note="", units_flag="units" in flags,
                  resolution_flag="resolution" in flags, few_df=False, formula=formula,
                  note=join_notes(p.note, flag))
    if outcome is None:
        return record
    o = outcome
    capped = o.rank is not None and o.n_components < p.n_components
    record.update(
        n_components=o.n_components, statistic=o.statistic, f_value=o.f_value,
        df_num=o.df_num, df_den=o.df_den, df_resid=o.df_resid, manova_p=o.manova_p,
        permutation_p=o.permutation_p, exact=o.exact, n_relabelings=o.n_relabelings,
        min_p=o.min_p, partial_eta2=o.partial_eta2,
        effect_null=o.df_num / (o.df_num + o.df_den) if o.df_num + o.df_den > 0 else np.nan,
        z=o.z, r2=o.r2,
        dispersion_p=o.dispersion_p,
        dispersion_note=o.dispersion_warning or (f"PERMDISP not run: {o.dispersion_note}"
                                                 if o.dispersion_note else ""),
        few_df=bool(test == "manova" and o.df_den < MIN_DEN_DF))
    record["note"] = join_notes(p.note, f"PCA components capped at {o.n_components}: the "
                                        f"descriptor matrix has numerical rank {o.rank}"
                                if capped else "", _design_notes(record), flag)
    return record


def results_table(plan, outcomes, formula: str, n_skipped: dict, flags: dict,
                  test: str = "manova") -> pd.DataFrame:
    """``StudyResult.results``: a :func:`result_row` per planned test, with the corrected
    p-values of :func:`add_corrections`.

    ``n_skipped`` maps (side, bone) to the meshes left out there, ``flags`` maps (side,
    bone, descriptor) to the kinds of cohort flag of that row.
    """
    records = [result_row(p, o, formula, n_skipped.get((p.side, p.bone), 0),
                          flags.get((p.side, p.bone, p.descriptor), ()), test)
               for p, o in zip(plan, outcomes, strict=True)]
    return add_corrections(pd.DataFrame.from_records(records))
