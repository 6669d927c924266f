"""The anatomical coordinate system of a study's meshes, as their files declare it.

3D Slicer writes ``SPACE=LPS`` or ``SPACE=RAS`` into its model files
(:func:`~sklearn_gsgw.io.read_coordinate_system`). The two systems differ by ``(x, y, z)
-> (-x, -y, z)``, a half turn about the superior axis, so two meshes of one bone-side
whose files declare different systems lie in frames a half turn apart. The descriptors do
not change under a rotation, so the group tests are the same either way; the maps are
not: the correspondence would take the turn for a difference of pose, and the map files
could declare only one of the two. Hence, per bone-side of the study (before any mesh is
read, from the files' headers):

- files declaring both RAS and LPS: refused when the bone-side may be mapped
  (``maps="all"``, ``"significant"``, or a choice naming it), else a note;
- some files declaring a system and others none: a note naming the silent ones (3D
  Slicer reads those as LPS; the map files declare the system the others declare).

The map files of a bone-side declare the system its files declare
(:func:`map_coordinate_system`), and none when none of them does (in-memory meshes
declare none): the map then lies where 3D Slicer puts its untagged inputs, whatever that
reader assumes.
"""

from __future__ import annotations

import os

import pandas as pd

from .._messages import listing
from ..io import read_coordinate_system
from .names import bone_label, row_label, side_label

__all__ = ["coordinate_system_notes", "declared_systems", "map_coordinate_system"]


def declared_systems(meshes) -> list[str | None]:
    """The coordinate system each entry of a ``mesh`` column declares: ``"LPS"``,
    ``"RAS"`` or None (a file without a tag, an in-memory mesh, or a file that cannot be
    read here, which the solve stage reports)."""
    systems = []
    for item in meshes:
        try:
            systems.append(read_coordinate_system(item)
                           if isinstance(item, (str, os.PathLike)) else None)
        except (OSError, ValueError):
            systems.append(None)
    return systems


def map_coordinate_system(items) -> str | None:
    """The one system the files among ``items`` (paths or meshes) declare, or None when
    none declares one (or, which the checks refuse for a mapped bone-side, two do)."""
    declared = set(declared_systems(items)) - {None}
    return declared.pop() if len(declared) == 1 else None


def _may_be_mapped(side, bone, maps) -> bool:
    if maps is None:
        return False
    return not isinstance(maps, tuple) or (str(side), str(bone)) in maps


def _mixed(where: str, named: dict, mapped: bool) -> str:
    """The note, or the error, of a bone-side whose files declare RAS and LPS."""
    shown = "; ".join(f"{system}: {listing(files)}" for system, files in named.items())
    text = (f"{where}: the mesh files declare different coordinate systems (3D Slicer's "
            f"SPACE= tag; {shown}): these meshes lie a half turn apart about the superior "
            "axis ((x, y, z) -> (-x, -y, z))")
    fix = ("convert them to one system: load them in 3D Slicer and save them again (it "
           "writes LPS), or rewrite each RAS file as save_mesh(mesh.with_vertices("
           "mesh.vertices * [-1, -1, 1]), path, coordinate_system='LPS')")
    if mapped:
        return (f"{text}, which the correspondence of the maps would take for a difference "
                f"of pose; {fix}, or leave this bone-side out of maps=")
    return (f"{text}; the descriptors do not change under that turn, so the group tests do "
            f"not, but a map of this bone-side would: {fix}")


def _partly(where: str, system: str, silent: list[str], n_files: int) -> str:
    return (f"{where}: {n_files - len(silent)} of the {n_files} mesh files declare the "
            f"coordinate system {system} (3D Slicer's SPACE= tag) and {len(silent)} declare "
            f"none: {listing(silent)}; 3D Slicer reads those as LPS. If they are not in "
            f"{system}, convert them (their maps would mix two frames); the map files "
            f"declare {system}")


def coordinate_system_notes(table: pd.DataFrame, maps=None) -> list[str]:
    """The notes of the coordinate systems the files of each bone-side declare.

    Parameters
    ----------
    table : DataFrame
        The study's table (``side``, ``bone``, ``mesh``, optionally ``path``), in the
        order its messages list the files.
    maps : None, "all", "significant" or tuple of (side, bone)
        The study's map choice (:func:`~.maps.check_maps`).

    Returns
    -------
    list of str
        One note per bone-side whose files declare two systems (and is not mapped), or
        a system for some files and none for others.

    Raises
    ------
    ValueError
        For a bone-side that may be mapped whose files declare RAS and LPS, naming the
        files of each and the fix.
    """
    systems = declared_systems(table["mesh"])
    keys = list(zip(table["side"], table["bone"], strict=True))
    notes = []
    for side, bone in dict.fromkeys(keys):
        rows = [i for i, key in enumerate(keys) if key == (side, bone)]
        named = {system: [row_label(table, i) for i in rows if systems[i] == system]
                 for system in ("RAS", "LPS") if any(systems[i] == system for i in rows)}
        silent = [i for i in rows if systems[i] is None]
        where = f"{side_label(side)}, {bone_label(bone)}"
        if len(named) == 2:
            mapped = _may_be_mapped(side, bone, maps)
            if mapped:
                raise ValueError(_mixed(where, named, mapped))
            notes.append(_mixed(where, named, mapped))
        elif named and silent:
            notes.append(_partly(where, next(iter(named)),
                                 [row_label(table, row) for row in silent], len(rows)))
    return notes
