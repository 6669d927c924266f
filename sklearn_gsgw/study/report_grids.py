"""What the report's tables show, and which cells they mark, from ``StudyResult.results``.

Per side, :func:`group_test_grid` is the table for a paper: per bone the subjects per
group, the permutation scheme and the smallest p it can give, and per descriptor the
p-values beside the effect sizes; :func:`details_grid` holds the rest of each test (PCA
size, statistic, F and its degrees of freedom, the dispersion test). The marks:

- **bold**: the smaller p of the two compared descriptors (:func:`compared_descriptors`)
  for a bone and test, only where it is at most :data:`ALPHA`, strictly smaller than the
  other's, and neither of the two cells carries a tag;
- ``†`` (green in HTML): at most :data:`ALPHA` after Holm's correction across the tested
  bones of the side (per descriptor and test);
- tags, explained below the table: ``[u]`` units, ``[r]`` resolution, ``[d]`` dispersions
  differ with unbalanced groups, ``[df]`` a MANOVA F with few degrees of freedom.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .names import DESCRIPTORS, bone_label, side_label
from .report_tables import ALPHA, SIGNIFICANT, Cell, Grid, format_pvalue, frame_grid
from .result import StudyResult
from .tables import FLAG_TEXTS, MIN_DEN_DF

__all__ = ["COMPARED", "compared_descriptors", "corrected_grid", "details_grid",
           "group_test_grid", "pairwise_grid", "sensitivity_grid_table"]

#: Descriptor keys that the bold "better p" compares, as in the paper (GSGW against GPS).
COMPARED = ("gsgw", "gps")

#: Short names of the MANOVA statistics in the table headers.
STATISTIC_NAMES = {"wilks": "Wilks' Λ", "pillai": "Pillai's trace",
                   "hotelling-lawley": "Hotelling-Lawley trace", "roy": "Roy's root"}

TAG_LEGENDS = {
    "u": "[u] units? the surface areas of this bone-side span an implausible range, so this "
         "scale-dependent column mostly measures the unit (see the notes); not compared",
    "r": "[r] the vertex counts of this bone-side differ: this column mixes resolution into "
         "shape (see the notes); not compared",
    "d": f"[d] the group dispersions differ (PERMDISP p <= {ALPHA}) and the groups are "
         "unbalanced: this p is too small or too large (the notes say which)",
    "df": f"[df] the MANOVA F has fewer than {MIN_DEN_DF} denominator degrees of freedom: its "
          "p rests on multivariate normality; read it beside the permutation p",
}


def compared_descriptors(descriptors) -> tuple[str, ...]:
    """The pair that bold compares: GSGW and GPS when both are tested, else the two
    descriptors of a two-descriptor study, else none."""
    descriptors = list(descriptors)
    if all(d in descriptors for d in COMPARED):
        return COMPARED
    return tuple(descriptors) if len(descriptors) == 2 else ()


def _label(key: str) -> str:
    return DESCRIPTORS.get(key, key)


def _groups(result: StudyResult, side, bone) -> str:
    """``"F 10, M 9"``: the subjects of each group in the bone-side's test."""
    meta, group = result.meta, result.parameters["group_column"]
    y = meta.loc[(meta["side"] == side) & (meta["bone"] == bone), group].to_numpy()
    labels, counts = np.unique(y, return_counts=True)
    return ", ".join(f"{a} {c}" for a, c in zip(labels, counts, strict=True))


def _reason(note: str) -> str:
    """The plan's note of an untested row, without the cohort flags."""
    for text in FLAG_TEXTS.values():
        note = note.replace(f"; {text}", "").replace(text, "")
    return note or "not tested"


def _tags(row, *, column: str = "") -> tuple[str, ...]:
    tags = [t for t, on in (("u", row.units_flag), ("r", row.resolution_flag),
                            ("d", row.dispersion_note.startswith("the group dispersions")))
            if on]
    if column == "manova_p" and row.few_df:
        tags.append("df")
    return tuple(tags)


def _winners(rows: dict, column: str, compared) -> set:
    """The compared descriptor whose p in ``column`` is bold for this bone (or none)."""
    if len(compared) != 2 or any(key not in rows for key in compared):
        return set()
    pair = [rows[key] for key in compared]
    values = [getattr(row, column) for row in pair]
    if not all(np.isfinite(values)) or any(_tags(r, column=column) for r in pair):
        return set()
    best = min(values)
    if best > ALPHA or values.count(best) > 1:
        return set()
    return {compared[values.index(best)]}


def _scheme(row) -> str:
    if row.exact:
        return f"exact, {row.n_relabelings:,}"
    return f"Monte Carlo, {row.n_relabelings:,}"


def _smallest(row) -> str:
    text = format_pvalue(row.min_p)
    return f"{text}: cannot reach α = {ALPHA}" if row.min_p > ALPHA else text


def _number(x: float, digits: int = 2) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _test_columns(test: str) -> list[tuple[str, str]]:
    """(results column, header) of the per-descriptor columns of the group-test table."""
    if test == "permanova":
        return [("permutation_p", "PERMANOVA p"), ("r2", "R²"), ("z", "Z")]
    return [("manova_p", "MANOVA p"), ("permutation_p", "perm. p"), ("partial_eta2", "η²p"),
            ("z", "Z")]


def _side_rows(result: StudyResult, side):
    """Per bone of ``side`` (in table order): the bone and its rows of ``results`` (named
    tuples) by descriptor."""
    part = result.results[result.results["side"] == side]
    bones: dict = {}
    for row in part.itertuples(index=False):
        bones.setdefault(row.bone, {})[row.descriptor] = row
    yield from bones.items()


def _group_cells(rows: dict, descriptors, columns, compared) -> list[Cell]:
    winners = {c: _winners(rows, c, compared) for c, _ in columns if c.endswith("_p")}
    cells = []
    for key in descriptors:
        row = rows[key]
        for column, _ in columns:
            value = getattr(row, column)
            if column in ("partial_eta2", "r2") and np.isfinite(value):
                cells.append(Cell(f"{_number(value)} ({_number(row.effect_null)})"))
                continue
            if not column.endswith("_p"):
                cells.append(Cell(_number(value)))
                continue
            holm = getattr(row, f"{column}_holm")
            cells.append(Cell(format_pvalue(value), bold=key in winners[column],
                              significant=bool(np.isfinite(holm) and holm <= ALPHA),
                              tags=_tags(row, column=column) if np.isfinite(value) else ()))
    return cells


def _caption(result: StudyResult, side) -> str:
    p = result.parameters
    labels = ", ".join(map(str, np.unique(result.meta.loc[result.meta["side"] == side,
                                                         p["group_column"]].to_numpy())))
    if p.get("test") == "permanova":
        how = "PERMANOVA of the Euclidean distances of each descriptor (permutation test)"
    else:
        how = (f"{'MANCOVA' if p.get('covariates') else 'MANOVA'} of the whitened PCA scores "
               f"of each descriptor ({STATISTIC_NAMES[p['statistic']]}, F approximation) and "
               "its permutation test")
    return (f"{side_label(side)}: group tests of each bone between the groups of "
            f"{p['group_column']!r} ({labels}): {how}.")


def _group_legend(result: StudyResult, grid_rows, compared) -> list[str]:
    test = result.parameters.get("test", "manova")
    effect = ("R²: the share of the sum of squared distances between the groups" if test ==
              "permanova" else "η²p: partial eta squared of the F, df1 F / (df1 F + df2)")
    effect += ("; in parentheses its expectation without any group difference, df1 / (df1 + "
               + ("df2) = (g - 1) / (n - 1) without covariates: compare with it"
                  if test == "permanova" else
                  "df2), which is large when the components approach the subjects (0.53 for "
                  "10 components of 20 subjects): compare with it"))
    lines = ["n: subjects per group. permutations: exact = every distinct relabeling "
             "enumerated (p = k / N), Monte Carlo = N random relabelings (p = (1 + k) / "
             "(N + 1)). smallest p: the smallest permutation p the design can give, whatever "
             "the data.",
             f"{effect}. Z: the standardized effect size of the permutation test, the "
             "standard deviate of log F among the relabelings (about 0 without a difference; "
             "larger is stronger)."]
    if compared:
        lines.append(f"Bold: the smaller p of {_label(compared[0])} and {_label(compared[1])} "
                     f"for a bone and test, where it is at most {ALPHA}, strictly smaller and "
                     "neither of the two carries a tag ([u], [r], [d], [df]).")
    lines.append(f"{SIGNIFICANT} (green): p <= {ALPHA} after Holm's correction across the "
                 "tested bones of this side (per descriptor and test).")
    used = {tag for row in grid_rows for cell in row for tag in cell.tags}
    lines += [TAG_LEGENDS[tag] for tag in TAG_LEGENDS if tag in used]
    return lines


def group_test_grid(result: StudyResult, side) -> Grid:
    """The table of one side: per bone n, permutations, smallest p, then per descriptor
    the p-values and effect sizes, with the marks of the module docstring."""
    test = result.parameters.get("test", "manova")
    descriptors = list(result.parameters["descriptors"])
    columns = _test_columns(test)
    compared = compared_descriptors(descriptors)
    index, rows = [], []
    for bone, part in _side_rows(result, side):
        first = next(iter(part.values()))
        tested = np.isfinite(first.permutation_p)
        head = [Cell(_groups(result, side, bone)),
                Cell(_scheme(first) if tested else _reason(first.note)),
                Cell(_smallest(first) if tested else "-")]
        index.append(bone_label(bone))
        rows.append(head + _group_cells(part, descriptors, columns, compared))
    headers = [("", "n"), ("", "permutations"), ("", "smallest p")]
    headers += [(_label(d), label) for d in descriptors for _, label in columns]
    return Grid("Bone", index, headers, rows, _caption(result, side),
                _group_legend(result, rows, compared))


def _details_cells(row, test) -> list[Cell]:
    if not np.isfinite(row.permutation_p):
        return [Cell("-")] * (2 if test == "permanova" else 4)
    f_text = f"{row.f_value:.3g} ({row.df_num:g}, {row.df_den:g})"
    if np.isfinite(row.dispersion_p):
        dispersion = Cell(format_pvalue(row.dispersion_p),
                          tags=("d",) if _tags(row).count("d") else ())
    else:
        dispersion = Cell("not run")
    if test == "permanova":
        return [Cell(f_text), dispersion]
    return [Cell(str(row.n_components)), Cell(f"{row.statistic:.3g}"),
            Cell(f_text, tags=("df",) if row.few_df else ()), dispersion]


def details_grid(result: StudyResult, side) -> Grid:
    """Per bone and descriptor: PCA size, the statistic, its F with the degrees of
    freedom, and the dispersion test's p."""
    p = result.parameters
    test = p.get("test", "manova")
    descriptors = list(p["descriptors"])
    labels = (["pseudo-F (df)", "PERMDISP p"] if test == "permanova" else
              ["PCs", STATISTIC_NAMES[p["statistic"]], "F (df)", "PERMDISP p"])
    index, rows, reasons = [], [], {}
    for bone, part in _side_rows(result, side):
        row_cells = []
        for key in descriptors:
            row = part[key]
            row_cells += _details_cells(row, test)
            if row.dispersion_note.startswith("PERMDISP not run"):
                reasons.setdefault(row.dispersion_note.removeprefix("PERMDISP not run: "), 0)
        index.append(bone_label(bone))
        rows.append(row_cells)
    features = "the descriptor matrix" if test == "permanova" else "the same PCA scores"
    legend = ["PCs: whitened principal components tested (at most n - g - c and the rank)."
              if test != "permanova" else "pseudo-F (df): Anderson's pseudo-F and its degrees "
              "of freedom (g - 1, n - g - c).",
              f"PERMDISP p: the dispersion test (DispersionTest: Euclidean distances of {features} "
              "to the group spatial medians, permutation p). The group tests assume equal "
              "dispersions: with unbalanced groups unequal ones bias their p ([d]); with "
              "balanced groups they bias it little, but a significant group test may then "
              "be a difference in spread rather than in mean shape."]
    if test != "permanova":
        legend.insert(1, "F (df): the F approximation of the statistic, (numerator, "
                         "denominator) degrees of freedom.")
    legend += [f"not run: {reason}" for reason in reasons]
    used = {tag for row in rows for cell in row for tag in cell.tags}
    legend += [TAG_LEGENDS[tag] for tag in ("d", "df") if tag in used]
    headers = [(_label(d), label) for d in descriptors for label in labels]
    return Grid("Bone", index, headers, rows, f"{side_label(side)}: details of the tests.",
                legend)


def corrected_grid(result: StudyResult, side) -> Grid:
    """Holm and Benjamini-Hochberg corrected p-values of one side, ``†`` at most ALPHA."""
    table = result.corrected[side]
    return frame_grid(
        table, f"{side_label(side)}: multiple-comparison corrected p-values (Holm and "
               f"Benjamini-Hochberg across the tested bones of this side, per descriptor and "
               "test).", significant=table <= ALPHA,
        legend=[f"{SIGNIFICANT} (green): corrected p <= {ALPHA}."])


def pairwise_grid(pairs: pd.DataFrame, caption: str) -> Grid:
    """A bone's pairwise table (pairs of groups x (descriptor, p)), Holm p marked."""
    significant = pd.DataFrame(
        [[c[-1] == "Holm p" and v <= ALPHA for c, v in row.items()]
         for _, row in pairs.iterrows()], index=pairs.index, columns=pairs.columns)
    return frame_grid(pairs, caption, index_label="Groups (n)", significant=significant,
                      legend=[f"{SIGNIFICANT} (green): Holm p <= {ALPHA} across the pairs "
                              "of one test."])


def sensitivity_grid_table(result: StudyResult) -> Grid:
    """The grid's MANOVA p over resolution (rows) x number of eigenvalues (columns)."""
    side, bone = result.parameters["sensitivity"]
    table = result.sensitivity.rename(index=lambda r: f"R = {r}",
                                      columns=lambda k: f"{k} eigenvalues")
    return frame_grid(table, f"MANOVA p of the {bone_label(bone).lower()} "
                             f"({side_label(side).lower()}) over the resolution R (rows) and "
                             "the number of eigenvalues (columns); not corrected.",
                      index_label="Resolution")
