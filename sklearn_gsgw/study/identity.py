"""Mesh identity: the same mesh listed in two rows of a study is one scan counted twice.

Two rows whose meshes have the same content (the same file listed under two subject IDs,
``090002`` and ``90002``; one export copied to another bone) make the cohort look larger
than it is: the degrees of freedom grow and the p-values shrink, with nothing to see in
the tables. The study compares content digests twice: those of the files' bytes (or of
in-memory meshes) before any mesh is read (:func:`input_digests`), and those of the
meshes as read, which the solve stage takes in its workers (a re-export with other bytes
but the same vertices and triangles). Rows with one digest are refused, naming them, or
listed in a note with ``allow_duplicate_meshes=True``.
"""

from __future__ import annotations

import os

import pandas as pd

from .._cache import file_digest, mesh_digest
from .._messages import listing
from ..io import as_mesh
from .names import bone_label, row_label, side_label

__all__ = ["duplicate_groups", "duplicate_mesh_notes", "input_digests"]

_GROUPS_SHOWN = 3


def input_digests(meshes) -> list[str | None]:
    """The content digest of each entry of a ``mesh`` column: a file's bytes
    (:func:`~sklearn_gsgw._cache.file_digest`), an in-memory mesh's vertex and face arrays
    (:func:`~sklearn_gsgw._cache.mesh_digest`); None for what cannot be read here (the
    solve stage reports it)."""
    digests = []
    for item in meshes:
        try:
            if isinstance(item, (str, os.PathLike)):
                digests.append("file:" + file_digest(item))
            else:
                mesh = as_mesh(item)
                digests.append("mesh:" + mesh_digest(mesh.vertices, mesh.faces))
        except (OSError, ValueError, TypeError):
            digests.append(None)
    return digests


def duplicate_groups(digests) -> list[list[int]]:
    """Positions that share a digest (None never matches), in order of first position."""
    groups: dict[str, list[int]] = {}
    for position, digest in enumerate(digests):
        if digest is not None:
            groups.setdefault(digest, []).append(position)
    return [rows for rows in groups.values() if len(rows) > 1]


def _row(table: pd.DataFrame, position: int) -> str:
    """``subject 90002, Right wrist, Capitate (path)``: a row as the messages name it."""
    row = table.iloc[position]
    where = f"subject {row['subject']}, {side_label(row['side'])}, {bone_label(row['bone'])}"
    return f"{where} ({row_label(table, position)})"


def _described(table: pd.DataFrame, groups) -> str:
    shown = ["; ".join(_row(table, i) for i in rows) for rows in groups[:_GROUPS_SHOWN]]
    more = (f"; and {len(groups) - _GROUPS_SHOWN} more such group(s)"
            if len(groups) > _GROUPS_SHOWN else "")
    return " | ".join(shown) + more


def duplicate_mesh_notes(table: pd.DataFrame, digests, *, allow: bool, what: str) -> list[str]:
    """Refuse, or with ``allow`` note, the rows of ``table`` whose ``digests`` are equal.

    ``what`` says what was compared (``"file content"``, ``"mesh content"``). Returns the
    note (empty when no two rows share a digest).

    Raises
    ------
    ValueError
        Without ``allow``, naming the rows of each group (subject, side, bone, file),
        what it does to the tests and how to go on.
    """
    groups = duplicate_groups(digests)
    if not groups:
        return []
    n_rows = sum(len(rows) for rows in groups)
    if not allow:
        raise ValueError(
            f"{n_rows} rows list the same mesh ({what} identical) under different subjects, "
            f"sides or bones: {_described(table, groups)}; one scan counted twice inflates "
            "the cohort and its p-values: remove the repeated rows (a subject ID written "
            "twice, e.g. 090002 and 90002?), or pass allow_duplicate_meshes=True (gsgw study "
            "--allow-duplicate-meshes) if these really are distinct identical meshes")
    return [f"{n_rows} rows list the same mesh ({what} identical; allow_duplicate_meshes="
            f"True), in {len(groups)} group(s): "
            + listing(" = ".join(_row(table, i) for i in rows) for rows in groups)]
