"""The per-mesh QC table of a study: what each input mesh was, what was done to it, and
whether it was used.

:func:`mesh_qc_table` builds :attr:`StudyResult.meshes
<sklearn_gsgw.study.StudyResult.meshes>` from what the solve stage already has (the
facts its workers return with each spectrum: no mesh is read or solved again);
:func:`mesh_qc_markdown` and :func:`mesh_qc_html` are its section of the report, and the
report writes it as ``meshes.csv``.
"""

from __future__ import annotations

import html
import os

import numpy as np
import pandas as pd

from ..correspondence.qc import relative_sizes
from .names import bone_label, row_labels
from .sides import MIRRORED, ORIGINAL_SIDE, POOLED

__all__ = ["QC_COLUMNS", "inputs_methods", "mesh_qc_csv", "mesh_qc_html", "mesh_qc_markdown",
           "mesh_qc_table"]

#: Columns of :attr:`StudyResult.meshes` and of ``meshes.csv``.
QC_COLUMNS = ("subject", "side", "bone", "path", "mirrored", "n_vertices", "n_faces", "area",
              "min_angle", "relative_size", "repairs", "status", "reason", "digest")

#: A mesh is shown in the report's QC section (not only in meshes.csv) when it was not
#: used, was repaired, has a triangle angle below this (degrees) ...
FLAG_MIN_ANGLE = 1.0
#: ... or is this much larger or smaller in length than its bone-side's median.
FLAG_RELATIVE_SIZE = 1.5


def _relative_sizes(table: pd.DataFrame, area: np.ndarray, used: np.ndarray) -> np.ndarray:
    """``sqrt(area / median area)`` of each used mesh against the used meshes of its
    (study) side and bone: a length ratio, 1 for a typical mesh."""
    sizes = np.full(len(table), np.nan)
    keys = list(zip(table["side"].astype(str), table["bone"].astype(str), strict=True))
    for key in dict.fromkeys(keys):
        rows = np.flatnonzero(np.array([k == key for k in keys]) & used)
        sizes[rows] = relative_sizes(area[rows])
    return sizes


def mesh_qc_table(table: pd.DataFrame, facts, errors, left_out=None) -> pd.DataFrame:
    """One row per input mesh: its identity, size, quality, repairs and status.

    Parameters
    ----------
    table : DataFrame
        The meshes the study solved (its prepared table: ``subject``, ``side``,
        ``bone``, ``mesh``, optionally ``path``, and for pooled sides
        ``original_side`` and ``mirrored``).
    facts : list of (MeshFacts or None), length len(table)
        What the solve stage found of each mesh (None where it failed).
    errors : list of (str or None), length len(table)
        Why a mesh failed, else None.
    left_out : DataFrame, optional
        Meshes of the input that the study did not solve, with a ``reason`` column
        (the left bones of subjects with both sides, when the sides are pooled).

    Returns
    -------
    DataFrame
        Columns :data:`QC_COLUMNS`: ``side`` is the side scanned, ``mirrored`` whether
        the mesh was mirrored onto the other side before its spectrum was computed;
        ``n_vertices``, ``n_faces``, ``area`` and ``min_angle`` (smallest triangle angle,
        degrees) are those of the mesh solved (after any repair), ``relative_size`` is
        ``sqrt(area / median area)`` over the used meshes of its bone-side (a length
        ratio); ``repairs`` says what was repaired (``""``: nothing); ``status`` is
        ``"used"``, ``"skipped"`` (could not be read or solved; ``reason`` says why) or
        ``"not used"`` (``reason`` says why); ``digest`` is the content digest of the
        mesh as read. Numbers are NaN where the mesh was not solved.
    """
    used = np.array([f is not None for f in facts], dtype=bool)
    area = np.array([np.nan if f is None else f.area for f in facts], dtype=float)
    side = table[ORIGINAL_SIDE] if ORIGINAL_SIDE in table.columns else table["side"]
    mirrored = (table[MIRRORED].to_numpy(dtype=bool) if MIRRORED in table.columns
                else np.zeros(len(table), dtype=bool))

    def fact(name, missing=np.nan):
        return [missing if f is None else getattr(f, name) for f in facts]

    qc = pd.DataFrame({
        "subject": table["subject"].to_numpy(), "side": side.to_numpy(),
        "bone": table["bone"].to_numpy(), "path": row_labels(table), "mirrored": mirrored,
        "n_vertices": pd.array(fact("n_vertices", None), dtype="Int64"),
        "n_faces": pd.array(fact("n_faces", None), dtype="Int64"),
        "area": area, "min_angle": np.array(fact("min_angle"), dtype=float),
        "relative_size": _relative_sizes(table, area, used), "repairs": fact("repairs", ""),
        "status": np.where(used, "used", "skipped"),
        "reason": ["" if e is None else e for e in errors],
        "digest": fact("digest", ""),
    }, columns=list(QC_COLUMNS))
    if left_out is not None and len(left_out):
        rest = pd.DataFrame({"subject": left_out["subject"].to_numpy(),
                             "side": left_out["side"].to_numpy(),
                             "bone": left_out["bone"].to_numpy(), "path": row_labels(left_out),
                             "mirrored": False, "repairs": "", "status": "not used",
                             "reason": left_out["reason"].to_numpy(), "digest": ""})
        qc = pd.concat([qc, rest.reindex(columns=list(QC_COLUMNS))], ignore_index=True)
        qc = qc.astype({"mirrored": bool, "n_vertices": "Int64", "n_faces": "Int64"})
    return qc


def mesh_qc_csv(result) -> str:
    """``meshes.csv``: the QC table of ``result`` (only the header when it has none)."""
    qc = getattr(result, "meshes", None)
    return (pd.DataFrame(columns=list(QC_COLUMNS)) if qc is None else qc).to_csv(index=False)


def _flagged(qc: pd.DataFrame) -> pd.DataFrame:
    """The meshes the report shows: not used, repaired, with needle triangles, or of an
    unusual size for their bone-side."""
    size = qc["relative_size"]
    odd = (size > FLAG_RELATIVE_SIZE) | (size < 1 / FLAG_RELATIVE_SIZE)
    return qc[(qc["status"] != "used") | (qc["repairs"] != "")
              | (qc["min_angle"] < FLAG_MIN_ANGLE) | odd]


def _summary(qc: pd.DataFrame) -> str:
    counts = qc["status"].value_counts()
    parts = [f"{counts.get('used', 0)} used"]
    parts += [f"{counts[s]} {s}" for s in ("skipped", "not used") if counts.get(s, 0)]
    repaired, mirrored = int((qc["repairs"] != "").sum()), int(qc["mirrored"].sum())
    if repaired:
        parts.append(f"{repaired} repaired")
    if mirrored:
        parts.append(f"{mirrored} mirrored (left onto right)")
    return (f"{len(qc)} input meshes: {', '.join(parts)}. Every mesh, with its vertices, "
            "triangles, area, smallest angle, size relative to its bone-side's median "
            "(sqrt(area / median area)), repairs and status, is in meshes.csv.")


def _cells(row) -> list[str]:
    def number(value, digits):
        return "" if pd.isna(value) else f"{value:.{digits}g}"

    size = "" if pd.isna(row.relative_size) else f"{row.relative_size:.2f}"
    what = row.status if not row.reason else f"{row.status}: {row.reason}"
    return [str(row.subject), str(row.side) + (" (mirrored)" if row.mirrored else ""),
            bone_label(row.bone), os.path.basename(str(row.path)),
            "" if pd.isna(row.n_vertices) else str(row.n_vertices), number(row.area, 4),
            number(row.min_angle, 3), size, row.repairs or "", what]


_HEADER = ["subject", "side", "bone", "file", "vertices", "area", "min angle (deg)",
           "relative size", "repairs", "status"]


def _flag_text(flagged: pd.DataFrame) -> str:
    return (f"{len(flagged)} mesh(es) need a look (not used, repaired, a triangle angle below "
            f"{FLAG_MIN_ANGLE:g} degree, or more than {FLAG_RELATIVE_SIZE:g}x larger or smaller "
            "in length than their bone-side's median):")


def mesh_qc_markdown(result) -> list[str]:
    """The report's QC section in Markdown: a summary and the meshes that need a look."""
    qc = getattr(result, "meshes", None)
    if qc is None or qc.empty:
        return []
    lines = ["## Meshes", "", _summary(qc), ""]
    flagged = _flagged(qc)
    if len(flagged):
        lines += [_flag_text(flagged), "", "| " + " | ".join(_HEADER) + " |",
                  "|" + "---|" * len(_HEADER)]
        for row in flagged.itertuples(index=False):
            cells = [c.replace("|", "\\|").replace("\n", " ") for c in _cells(row)]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _html_rows(rows: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in _HEADER)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in _cells(row))
                   + "</tr>" for row in rows.itertuples(index=False))
    return f'<table class="meshes"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def mesh_qc_html(result) -> list[str]:
    """The report's QC section in HTML: a summary, the meshes that need a look, and every
    mesh in a collapsed table."""
    qc = getattr(result, "meshes", None)
    if qc is None or qc.empty:
        return []
    parts = ["<h2>Meshes</h2>", f"<p>{html.escape(_summary(qc))}</p>"]
    flagged = _flagged(qc)
    if len(flagged):
        parts += [f"<p>{html.escape(_flag_text(flagged))}</p>", _html_rows(flagged)]
    parts.append(f"<details><summary>All {len(qc)} meshes</summary>{_html_rows(qc)}</details>")
    return parts


def inputs_methods(parameters: dict) -> str:
    """The methods paragraph's sentences on the inputs: the sides (pooled: left bones
    mirrored onto the right), the repair of mesh defects and identical meshes."""
    p = parameters
    if "sides" not in p:
        return ""
    if p["sides"] == POOLED:
        sides = (" Sides pooled (sides = pooled): left bones mirrored onto the right (x → −x, "
                 "triangle order reversed) and tested with the right ones, one mesh per "
                 "subject and bone (the right one where a subject has both).")
    else:
        sides = f" Sides tested separately (sides = {p['sides']!s})."
    repair = ("repaired before the spectra (repair_mesh; every repair listed in meshes.csv)"
              if p.get("on_invalid") == "repair" else "a bad mesh")
    return (sides + f" Mesh defects: on_invalid = {p.get('on_invalid')!s} ({repair}). Rows with "
            f"identical meshes: allow_duplicate_meshes = {p.get('allow_duplicate_meshes')!s}.")
