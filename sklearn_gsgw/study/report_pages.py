"""The two pages of the report, ``report.md`` and ``report.html``, as text.

Both hold, in order: the title and a summary line, per side the model line, the group-test
table, the details table and the corrected table (and the pairwise tables with three or
more groups), the sensitivity table, the figures, the methods paragraph, the skipped
meshes, the QC section of the meshes (:mod:`.mesh_qc`), the notes and the stage timings.
The tables are :class:`~.report_tables.Grid` objects of :mod:`.report_grids`.
"""

from __future__ import annotations

import html

import numpy as np
import pandas as pd

from .mesh_qc import mesh_qc_html, mesh_qc_markdown
from .names import DESCRIPTORS, bone_label, ordered_bones, side_label
from .report_figures import figure_captions
from .report_grids import (
    corrected_grid,
    details_grid,
    group_test_grid,
    pairwise_grid,
    sensitivity_grid_table,
)
from .report_maps import maps_html, maps_markdown, maps_methods
from .report_methods import methods_text
from .report_style import html_document, html_figure
from .report_tables import html_grid, markdown_grid
from .result import StudyResult

__all__ = ["html_page", "html_sections", "markdown_page"]


def _model_line(result: StudyResult) -> str:
    p = result.parameters
    test = "PERMANOVA" if p.get("test") == "permanova" else (
        "MANCOVA" if p.get("covariates") else "MANOVA")
    encodings = "".join(f"; {e}" for e in p.get("covariate_encodings") or [])
    return f"Model: {p.get('formula') or 'shape ~ ' + p['group_column']} ({test}{encodings})."


def _pairwise_tables(result: StudyResult, side: str) -> dict:
    """Per bone of ``side``: pairs of groups × (descriptor, permutation p / Holm p)."""
    pairs = result.pairwise
    if pairs is None or pairs.empty:
        return {}
    tables = {}
    part = pairs[pairs["side"] == side]
    for bone in ordered_bones(part["bone"]):
        rows = part[part["bone"] == bone]
        index = [f"{a} vs {b} ({n1}, {n2})" for a, b, n1, n2 in
                 zip(rows.group_1, rows.group_2, rows.n_1, rows.n_2, strict=True)]
        wide = {}
        for descriptor, group in rows.assign(pair=index).groupby("descriptor", sort=False):
            label = DESCRIPTORS.get(descriptor, descriptor)
            wide[(label, "permutation p")] = group.set_index("pair")["permutation_pvalue"]
            wide[(label, "Holm p")] = group.set_index("pair")["holm_pvalue"]
        table = pd.DataFrame(wide).reindex(list(dict.fromkeys(index)))
        table.columns = pd.MultiIndex.from_tuples(table.columns, names=["descriptor", "test"])
        tables[bone] = table.astype(np.float64)
    return tables


def _meshes(n: int) -> str:
    return f"{n} mesh{'' if n == 1 else 'es'}"


def _skipped_sentence(n: int) -> str:
    return (f"{_meshes(n)} could not be read or solved and {'was' if n == 1 else 'were'} left "
            "out (also in skipped.csv).")


def _skipped_lines(result: StudyResult) -> list[str]:
    skipped = result.skipped
    if skipped is None or skipped.empty:
        return []
    lines = ["## Skipped meshes", "", _skipped_sentence(len(skipped)), "",
             "| path | subject | bone | side | reason |", "|---|---|---|---|---|"]
    for row in skipped.itertuples(index=False):
        cells = [str(v).replace("|", "\\|").replace("\n", " ") for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def _skipped_html(result: StudyResult) -> list[str]:
    skipped = result.skipped
    if skipped is None or skipped.empty:
        return []
    head = "".join(f"<th>{html.escape(c)}</th>" for c in skipped.columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row) + "</tr>"
                   for row in skipped.itertuples(index=False))
    return ["<h2>Skipped meshes</h2>",
            f"<p>{html.escape(_skipped_sentence(len(skipped)))}</p>",
            f'<table class="skipped"><thead><tr>{head}</tr></thead><tbody>{body}</tbody>'
            "</table>"]


def _title(result: StudyResult) -> str:
    return f"Population study: {result.parameters['group_column']} differences in bone shape"


def _summary_line(result: StudyResult) -> str:
    p = result.parameters
    skipped = f", {p['n_skipped']} skipped" if p.get("n_skipped") else ""
    return f"sklearn-gsgw {p['version']}, {_meshes(p['n_meshes'])}{skipped}."


def _pairwise_heading(bone, side) -> str:
    return f"Pairwise comparisons: {bone_label(bone)} ({side_label(side)})"


def _markdown_sides(result: StudyResult) -> list[str]:
    """Per side: the model, the group tests, the details, the corrected p-values and the
    pairwise tables."""
    parts = []
    for side in result.sides:
        parts += [f"## {side_label(side)}", "", _model_line(result), "",
                  markdown_grid(group_test_grid(result, side)), "",
                  markdown_grid(details_grid(result, side)), "",
                  markdown_grid(corrected_grid(result, side)), ""]
        for bone, pairs in _pairwise_tables(result, side).items():
            heading = _pairwise_heading(bone, side)
            parts += [f"### {heading}", "", _model_line(result), "",
                      markdown_grid(pairwise_grid(pairs, f"{heading}.")), ""]
    return parts


def _timing_lines(timings: dict) -> list[str]:
    return [f"- {k}: {v:.1f} s" for k, v in timings.items()]


def markdown_page(result: StudyResult, figure_files: dict, timings: dict | None = None) -> str:
    """``report.md``; ``figure_files`` maps figure names to their paths in the folder,
    ``timings`` (default ``result.timings``) are the stage timings shown."""
    timings = result.timings if timings is None else timings
    parts = [f"# {_title(result)}", "", _summary_line(result), "", *_markdown_sides(result)]
    if result.sensitivity is not None:
        parts += ["## Parameter sensitivity", "",
                  markdown_grid(sensitivity_grid_table(result)), ""]
    if figure_files:
        captions = figure_captions(result)
        parts += ["## Figures", ""]
        for name, path in figure_files.items():
            if name in captions:
                parts += [f"![{captions[name]}]({path})", "", captions[name], ""]
    parts += maps_markdown(result, figure_files)
    parts += ["## Methods", "", methods_text(result), ""]
    if result.maps:
        parts += [maps_methods(result), ""]
    parts += _skipped_lines(result)
    parts += mesh_qc_markdown(result)
    if result.notes:
        parts += ["## Notes", ""] + [f"- {n}" for n in result.notes] + [""]
    if timings:
        parts += ["## Timings", ""] + _timing_lines(timings)
    return "\n".join(parts) + "\n"


def _html_sides(result: StudyResult) -> list[str]:
    """Per side: the model, the group tests, the details, the corrected p-values and the
    pairwise tables."""
    model = f"<p class=\"model\">{html.escape(_model_line(result))}</p>"
    parts = []
    for side in result.sides:
        parts += [f"<h2>{html.escape(side_label(side))}</h2>", model,
                  html_grid(group_test_grid(result, side)),
                  html_grid(details_grid(result, side)),
                  html_grid(corrected_grid(result, side))]
        for bone, pairs in _pairwise_tables(result, side).items():
            heading = _pairwise_heading(bone, side)
            parts += [f"<h3>{html.escape(heading)}</h3>", model,
                      html_grid(pairwise_grid(pairs, f"{heading}."))]
    return parts


def html_sections(result: StudyResult, images: dict) -> list[str]:
    """The sections of ``report.html`` before its timings (the tables, the figures, the
    maps with their 3-D view, methods, QC and notes): HTML fragments. ``images`` maps
    figure names to their ``data:`` URIs (:func:`~.report_style.embedded_image`)."""
    parts = [f"<h1>{html.escape(_title(result))}</h1>",
             f"<p>{html.escape(_summary_line(result))}</p>", *_html_sides(result)]
    if result.sensitivity is not None:
        parts += ["<h2>Parameter sensitivity</h2>", html_grid(sensitivity_grid_table(result))]
    if images:
        captions = figure_captions(result)
        parts.append("<h2>Figures</h2>")
        parts += [html_figure(name, image, captions[name]) for name, image in images.items()
                  if name in captions]
    parts += maps_html(result, images)
    parts += ["<h2>Methods</h2>", f'<p class="methods">{html.escape(methods_text(result))}</p>']
    if result.maps:
        parts.append(f'<p class="methods">{html.escape(maps_methods(result))}</p>')
    parts += _skipped_html(result)
    parts += mesh_qc_html(result)
    if result.notes:
        parts += ['<h2>Notes</h2><ul class="notes">']
        parts += [f"<li>{html.escape(n)}</li>" for n in result.notes] + ["</ul>"]
    return parts


def html_page(result: StudyResult, images: dict, timings: dict | None = None, *,
              sections: list[str] | None = None) -> str:
    """``report.html``, self-contained: :func:`html_sections` (or ``sections``, built
    before the timings were taken, so that they count their time) and the stage
    ``timings`` (default ``result.timings``)."""
    timings = result.timings if timings is None else timings
    parts = list(html_sections(result, images) if sections is None else sections)
    if timings:
        parts += ['<h2>Timings</h2><ul class="notes">']
        parts += [f"<li>{html.escape(line[2:])}</li>" for line in _timing_lines(timings)]
        parts += ["</ul>"]
    return html_document(_title(result), parts)
