"""Write a :class:`~sklearn_gsgw.study.StudyResult` as Markdown, CSV, PNG and one HTML page.

Layout of the output folder::

    report.md          tables (bold = better p, dagger = p > 0.05), methods, notes
    report.html        the same, self-contained: CSS inline, figures as base64 PNG
    results.csv        one row per (side, bone, descriptor) test, all p-values
    table_<side>.csv   the paper's table for one side (bones x descriptor x test)
    corrected_<side>.csv  Holm and Benjamini-Hochberg corrected p-values
    sensitivity.csv    MANOVA p over resolution x number of eigenvalues
    parameters.json    every parameter, the package version and the seed
    figures/*.png      (a) GSGW codes, (b) kernel bank, (c) sensitivity, (d) eigenfunctions
"""

from __future__ import annotations

import base64
import html
import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from .core import BONE_NAMES, DESCRIPTORS, SIDE_NAMES, StudyResult

__all__ = ["format_pvalue", "make_figures", "methods_text", "write_report"]

ALPHA = 0.05
#: Descriptors that the bold "better p" marks compare, as in the paper (GSGW against GPS).
COMPARED = ("GSGW", "GPS")
SIDE_FILES = {"R": "right", "L": "left"}
KERNEL_FORMULAS = {"mexican_hat": " g(x) = x exp(-x)"}

FIGURE_CAPTIONS = {
    "gsgw_codes": "(a) GSGW codes of two bones of different type (top) and of three bones of "
                  "the same type (bottom).",
    "kernel_bank": "(b) Spectrum modulation by the Mexican-hat kernel bank at R = 1, 5, 15 and "
                   "30: scaling function (red), wavelets (blue), their squared sum G (black) and "
                   "its frame bounds A (dotted) and B (dash-dotted).",
    "sensitivity": "(c) Parameter sensitivity: MANOVA p of one bone over the resolution R and "
                   "the number of eigenvalues.",
    "eigenfunctions": "(d) A bone surface coloured by its 2nd to 5th Laplace-Beltrami "
                      "eigenfunctions (blue negative, red positive).",
}


def format_pvalue(p: float) -> str:
    """``0.0123`` style for p >= 0.001, ``6.5e-04`` below, ``-`` for a missing test."""
    if p is None or not np.isfinite(p):
        return "-"
    return f"{p:.3g}" if p >= 1e-3 else f"{p:.1e}"


# --------------------------------------------------------------------------- tables


def _better_mask(table: pd.DataFrame) -> pd.DataFrame:
    """True where a p-value is the smallest of its bone and test among the compared descriptors.

    The paper bolds the better of GSGW and GPS; when one of them is absent, all
    descriptors of the table are compared.
    """
    mask = pd.DataFrame(False, index=table.index, columns=table.columns)
    descriptors = list(dict.fromkeys(table.columns.get_level_values(0)))
    compared = [d for d in COMPARED if d in descriptors]
    compared = compared if len(compared) == 2 else descriptors
    for test in dict.fromkeys(table.columns.get_level_values(1)):
        columns = [(d, test) for d in compared]
        values = table[columns]
        best = values.min(axis=1)
        for column in columns:
            mask[column] = values[column].eq(best) & values[column].notna()
    return mask


def _cells(table, better):
    """Yield (bone, [(text, is_better, is_large)]) per row."""
    for bone, row in table.iterrows():
        yield bone, [(format_pvalue(p), bool(better.loc[bone, c]) if better is not None else False,
                      bool(np.isfinite(p) and p > ALPHA)) for c, p in row.items()]


def _markdown_table(table: pd.DataFrame, better: pd.DataFrame | None) -> str:
    headers = ["Bone"] + [" ".join(map(str, c if isinstance(c, tuple) else (c,)))
                          for c in table.columns]
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    for bone, cells in _cells(table, better):
        texts = []
        for text, is_better, is_large in cells:
            text = f"{text}†" if is_large else text
            texts.append(f"**{text}**" if is_better else text)
        lines.append(f"| {bone} | " + " | ".join(texts) + " |")
    return "\n".join(lines)


def _html_table(table: pd.DataFrame, better: pd.DataFrame | None, caption: str) -> str:
    levels = table.columns.nlevels
    head = []
    for level in range(levels):
        labels = table.columns.get_level_values(level)
        cells, i = [], 0
        while i < len(labels):
            j = i
            prefix = tuple(table.columns[i][: level + 1])
            while j < len(labels) and tuple(table.columns[j][: level + 1]) == prefix:
                j += 1
            cells.append(f'<th colspan="{j - i}">{html.escape(str(labels[i]))}</th>')
            i = j
        first = f'<th rowspan="{levels}">Bone</th>' if level == 0 else ""
        head.append("<tr>" + first + "".join(cells) + "</tr>")
    body = []
    for bone, row in _cells(table, better):
        tds = []
        for text, is_better, is_large in row:
            classes = " ".join(c for c, on in (("better", is_better), ("large", is_large)) if on)
            text = f"<b>{text}</b>" if is_better else text
            tds.append(f'<td class="{classes}">{text}</td>' if classes else f"<td>{text}</td>")
        body.append(f"<tr><th>{html.escape(str(bone))}</th>{''.join(tds)}</tr>")
    return (f"<table><caption>{html.escape(caption)}</caption><thead>{''.join(head)}</thead>"
            f"<tbody>{''.join(body)}</tbody></table>")


def _side_caption(result: StudyResult, side: str, corrected: bool = False,
                  marker: str = "†") -> str:
    group = result.parameters["group_column"]
    name = SIDE_NAMES.get(side, f"Side {side}")
    if corrected:
        return (f"{name}: multiple-comparison corrected p-values (Holm and Benjamini-Hochberg "
                f"across the bones of this side, per descriptor and test).")
    return (f"{name}: comparison of the bones between {group} groups by MANOVA and permutation "
            f"test. Bold: the better (smaller) p of GSGW and GPS; highlighted{marker}: "
            f"p > {ALPHA}.")


# --------------------------------------------------------------------------- methods


def methods_text(result: StudyResult) -> str:
    """A paragraph that records every parameter of the run, the version and the seed.

    Parameters
    ----------
    result : StudyResult

    Returns
    -------
    str
        Markdown text for the report's methods section.
    """
    p = result.parameters
    labels = ", ".join(DESCRIPTORS.get(d, d) for d in p["descriptors"])
    sizes = result.results.drop_duplicates(["side", "bone"])["group_sizes"].unique()
    text = (
        f"Analysis with sklearn-gsgw {p['version']}. For each of the {p['n_meshes']} meshes the "
        f"first {p['n_eigs_solved']} eigenpairs of the Laplace-Beltrami operator "
        f"(W phi = lambda A phi, {p['laplacian']} stiffness W, {p['mass']} lumped mass A) "
        f"were computed "
        f"once; descriptors use the first {p['n_eigs']} (including lambda_1 = 0). "
        f"Descriptors: {labels}. GSGW: resolution R = {p['resolution']} "
        f"({(p['resolution'] + 1) * (p['resolution'] + 2) // 2 - 1} features), "
        f"{p['gsgw_kernel']} kernel{KERNEL_FORMULAS.get(str(p['gsgw_kernel']), '')}, "
        f"lambda_min = lambda_max / {p['gsgw_lpfactor']}, seed "
        f"weighting a_j^2 (the paper's); 'unit area' is the same GSGW of each spectrum "
        f"rescaled to unit surface area (lambda A, phi sqrt(A), a / A), which removes size; "
        f"'normalized weighting' uses (a_j / mean a)^2. GPS embedding: 1 / sqrt(lambda_i A), "
        f"i = 2..{p['n_eigs']}. For every side, bone and descriptor the descriptor matrix was "
        f"reduced by PCA to {p['n_components']} components (whitened; capped at n - g and at "
        f"the numerical rank), then tested for a "
        f"difference between the '{p['group_column']}' groups (sizes per bone: "
        f"{', '.join(map(str, sizes))}) by one-way MANOVA ({p['statistic']} statistic, "
        f"F approximation) and by a label-permutation test with {p['n_permutations']} "
        f"permutations, p = (1 + #{{as extreme}}) / (1 + {p['n_permutations']}), random seed "
        f"{p['random_state']} (one stream per bone-side derived from the seed, the same "
        f"permutations for every descriptor of a bone-side). "
        f"Corrected p-values: Holm and Benjamini-Hochberg, family = {p['correction_family']}."
    )
    if p.get("sensitivity"):
        side, bone = p["sensitivity"]
        text += (
            f" Sensitivity: MANOVA p of the {BONE_NAMES.get(bone, bone).lower()} "
            f"({SIDE_NAMES.get(side, side).lower()}) over R in {p['sensitivity_resolutions']} "
            f"and number of eigenvalues in {p['sensitivity_n_eigs']}, by GridSearchCV "
            f"(GSGWTransformer -> RankCappedPCA -> GroupShapeTest, whole-cohort split) on the "
            f"same spectra."
        )
    return text


# --------------------------------------------------------------------------- figures


def _rows(result: StudyResult, *, side=None, bone=None) -> np.ndarray:
    meta = result.meta
    mask = np.ones(len(meta), dtype=bool)
    if side is not None:
        mask &= (meta["side"] == side).to_numpy()
    if bone is not None:
        mask &= (meta["bone"] == bone).to_numpy()
    return np.flatnonzero(mask)


def _label(result: StudyResult, i: int) -> str:
    row = result.meta.iloc[i]
    group = result.parameters["group_column"]
    return (f"{BONE_NAMES.get(row['bone'], row['bone'])}, subject {row['subject']} "
            f"({row['side']}, {group} {row[group]})")


def _gsgw_codes(result: StudyResult, rows) -> dict:
    """Seed-weighted GSGW codes of the given rows: the study's own features when it has them."""
    if "gsgw" in result.features:
        codes = result.features["gsgw"][rows]
    else:
        from ..descriptors import GSGWTransformer
        from ..descriptors.gsgw import MixedResolutionWarning

        p = result.parameters
        spectra = [result.spectra[i].truncate(p["n_eigs"]) for i in rows]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MixedResolutionWarning)  # see run_study's notes
            codes = GSGWTransformer(resolution=p["resolution"],
                                    n_eigs=p["n_eigs"]).fit_transform(spectra)
    return {_label(result, i): code for i, code in zip(rows, codes, strict=True)}


def make_figures(result: StudyResult) -> dict:
    """The report's figures as ``{name: matplotlib Figure}`` (names as in FIGURE_CAPTIONS).

    Parameters
    ----------
    result : StudyResult
        Its ``example_spectrum`` gives the kernel bank's ``lambda_max`` and the
        eigenfunction panels.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``"gsgw_codes"``, ``"kernel_bank"``, ``"sensitivity"`` (when the grid was
        computed) and ``"eigenfunctions"`` (when the example has its mesh).
    """
    from . import plotting

    figures = {}
    side = result.sides[0]  # the first table's side (right wrist when present)
    present = list(dict.fromkeys(result.meta.loc[_rows(result, side=side), "bone"]))
    pair = ["cap", "lun"] if {"cap", "lun"} <= set(present) else present[:2]
    first = pair[0]
    panels = []
    if len(pair) == 2:
        rows = [_rows(result, side=side, bone=b)[0] for b in pair]
        panels.append(("Two bones of different type", _gsgw_codes(result, rows)))
    candidates = _rows(result, side=side, bone=first)
    same = candidates[np.unique(np.linspace(0, len(candidates) - 1, 3).round().astype(int))]
    panels.append((f"Three bones of the same type ({BONE_NAMES.get(first, first)})",
                   _gsgw_codes(result, same)))
    figures["gsgw_codes"] = plotting.plot_gsgw_codes(panels)

    sens = result.parameters.get("sensitivity")
    shown_row, shown = result.example_row, result.example_spectrum
    lambda_max = float(shown.eigenvalues[result.parameters["n_eigs"] - 1])
    figures["kernel_bank"] = plotting.plot_kernel_bank(lambda_max, (1, 5, 15, 30))
    if result.sensitivity is not None:
        s_side, s_bone = sens
        figures["sensitivity"] = plotting.plot_sensitivity(
            result.sensitivity, title=f"MANOVA p, {BONE_NAMES.get(s_bone, s_bone).lower()} "
                                      f"({SIDE_NAMES.get(s_side, s_side).lower()})")
    if shown.mesh is not None and shown.n_eigs >= 5:
        figures["eigenfunctions"] = plotting.plot_eigenfunctions(
            shown, (1, 2, 3, 4), title=_label(result, shown_row))
    return figures


# --------------------------------------------------------------------------- writers


CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; max-width: 70em;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
table { border-collapse: collapse; margin: 1em 0 2em; font-size: 0.9em; }
caption { caption-side: top; text-align: left; font-style: italic; padding-bottom: 0.4em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
thead th { background: #eef; text-align: center; }
tbody th { text-align: left; font-weight: normal; }
td.large { background: #fff3a0; }
td.better b { font-weight: 700; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-style: italic; font-size: 0.9em; }
.notes li, .methods { font-size: 0.92em; }
"""


def _markdown(result: StudyResult, figure_files: dict) -> str:
    p = result.parameters
    parts = [f"# Population study: {p['group_column']} differences in bone shape", "",
             f"sklearn-gsgw {p['version']}, {p['n_meshes']} meshes.", ""]
    for side in result.sides:
        table = result.tables[side]
        parts += [f"## {SIDE_NAMES.get(side, side)}", "",
                  _side_caption(result, side, marker=" (†)"), "",
                  _markdown_table(table, _better_mask(table)), "",
                  _side_caption(result, side, corrected=True), "",
                  _markdown_table(result.corrected[side], None), ""]
    if result.sensitivity is not None:
        parts += ["## Parameter sensitivity", "",
                  "MANOVA p of one bone over the resolution R (rows) and the number of "
                  "eigenvalues (columns).", "",
                  _markdown_table(result.sensitivity.rename(index=lambda r: f"R = {r}",
                                                            columns=lambda k: f"{k} eigenvalues"),
                                  None), ""]
    if figure_files:
        parts += ["## Figures", ""]
        for name, path in figure_files.items():
            parts += [f"![{FIGURE_CAPTIONS[name]}]({path})", "", FIGURE_CAPTIONS[name], ""]
    parts += ["## Methods", "", methods_text(result), ""]
    if result.notes:
        parts += ["## Notes", ""] + [f"- {n}" for n in result.notes] + [""]
    if result.timings:
        parts += ["## Timings", ""] + [f"- {k}: {v:.1f} s" for k, v in result.timings.items()]
    return "\n".join(parts) + "\n"


def _html(result: StudyResult, pngs: dict) -> str:
    p = result.parameters
    title = f"Population study: {p['group_column']} differences in bone shape"
    parts = [f"<h1>{html.escape(title)}</h1>",
             f"<p>sklearn-gsgw {html.escape(p['version'])}, {p['n_meshes']} meshes.</p>"]
    for side in result.sides:
        table = result.tables[side]
        parts += [f"<h2>{html.escape(SIDE_NAMES.get(side, side))}</h2>",
                  _html_table(table, _better_mask(table),
                              _side_caption(result, side, marker=" (yellow)")),
                  _html_table(result.corrected[side], None,
                              _side_caption(result, side, corrected=True))]
    if pngs:
        parts.append("<h2>Figures</h2>")
        for name, png in pngs.items():
            data = base64.b64encode(png).decode("ascii")
            parts.append(f'<figure id="fig-{name}"><img alt="{html.escape(name)}" '
                         f'src="data:image/png;base64,{data}"><figcaption>'
                         f"{html.escape(FIGURE_CAPTIONS[name])}</figcaption></figure>")
    parts += ["<h2>Methods</h2>", f'<p class="methods">{html.escape(methods_text(result))}</p>']
    if result.notes:
        parts += ['<h2>Notes</h2><ul class="notes">']
        parts += [f"<li>{html.escape(n)}</li>" for n in result.notes] + ["</ul>"]
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
            + "\n".join(parts) + "\n</body></html>\n")


def _flat(table: pd.DataFrame) -> pd.DataFrame:
    flat = table.copy()
    flat.columns = [" ".join(str(x) for x in c) for c in table.columns]
    return flat


def write_report(result: StudyResult, out_dir, *, figures: bool = True, dpi: int = 100) -> dict:
    """Write the report files of ``result`` into ``out_dir`` (created if needed).

    Parameters
    ----------
    result : StudyResult
    out_dir : str or path
    figures : bool, default=True
        Draw and embed the figures (the slowest part of writing).
    dpi : int, default=100

    Returns
    -------
    dict of str to Path
        Every file written, by short name (``"report.md"``, ``"table_right.csv"``,
        ``"figures/kernel_bank.png"``, ...).
    """
    from .plotting import figure_to_png

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {}

    def save(name, text=None, data=None):
        path = out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if data is not None:
            path.write_bytes(data)
        else:
            path.write_text(text, encoding="utf-8")
        written[name] = path

    save("results.csv", result.results.to_csv(index=False))
    for side in result.sides:
        suffix = SIDE_FILES.get(side, side)
        save(f"table_{suffix}.csv", _flat(result.tables[side]).to_csv())
        save(f"corrected_{suffix}.csv", _flat(result.corrected[side]).to_csv())
    if result.sensitivity is not None:
        save("sensitivity.csv", result.sensitivity.to_csv())
    save("parameters.json", json.dumps(dict(result.parameters, timings=result.timings,
                                            notes=result.notes), indent=2, default=str) + "\n")
    pngs, figure_files = {}, {}
    if figures:
        for name, figure in make_figures(result).items():
            pngs[name] = figure_to_png(figure, dpi=dpi)
            figure_files[name] = f"figures/{name}.png"
            save(figure_files[name], data=pngs[name])
    save("report.md", _markdown(result, figure_files))
    save("report.html", _html(result, pngs))
    return written
