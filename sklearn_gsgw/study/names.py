"""Names and orders of the study's tables: bones, wrist sides and descriptors.

Any bone name and any side code may appear in a study; these tables only give the
known ones their labels and their place. Rows are ordered with the known carpal bones
first, in the paper's order, then every other bone alphabetically; sides are the
right wrist, the left wrist, then any other code alphabetically.
"""

from __future__ import annotations

import os

import pandas as pd

from ..datasets import ALL_BONES, CARPAL_BONES
from ..datasets._names import bone_key, normalize_side

__all__ = ["BONE_NAMES", "DEFAULT_DESCRIPTORS", "DESCRIPTORS", "SIDE_NAMES", "bone_label",
           "bone_sides_as_written", "ordered_bones", "ordered_sides", "row_label",
           "row_labels", "side_label"]

#: Bone codes of the wrist database, in the order of the paper's tables, with table labels.
BONE_NAMES = {code: name.capitalize() for code, name in ALL_BONES.items()}

#: Wrist sides in the order of the paper's tables (Table 1 right, Table 2 left), then the
#: side of a study that pools them (``run_study(sides="pooled")``).
SIDE_NAMES = {"R": "Right wrist", "L": "Left wrist",
              "pooled": "Both wrists (left mirrored onto right)"}

#: Descriptor keys accepted by ``run_study(descriptors=...)`` and their column labels.
DESCRIPTORS = {
    "gsgw": "GSGW",
    "gps": "GPS",
    "gsgw_unit_area": "GSGW (unit area)",
    "gsgw_normalized": "GSGW (normalized weighting)",
    "shapedna": "Shape-DNA",
    "cshapedna": "cShape-DNA",
    "hks": "HKS",
    "wks": "WKS",
    "sihks": "SIHKS",
}

DEFAULT_DESCRIPTORS = ("gsgw", "gps", "gsgw_unit_area", "gsgw_normalized")

# a carpal is known by its code ("cap") or its anatomical name ("capitate")
_CARPAL_RANK = {**{code: i for i, code in enumerate(CARPAL_BONES)},
                **{name: i for i, name in enumerate(CARPAL_BONES.values())}}


def bone_label(bone) -> str:
    """Table label of a bone: ``"Capitate"`` for ``"cap"``, else the name capitalized."""
    bone = str(bone)
    return BONE_NAMES.get(bone, bone[:1].upper() + bone[1:])


def side_label(side) -> str:
    """Title of a side: ``"Right wrist"`` for ``"R"``, else ``"Side <code>"``."""
    return SIDE_NAMES.get(str(side), f"Side {side}")


def _bone_key(bone):
    bone = str(bone)
    rank = _CARPAL_RANK.get(bone.lower())
    return (0, rank, "") if rank is not None else (1, 0, bone.lower())


def ordered_bones(values) -> list:
    """Distinct bones of ``values``: known carpals in the paper's order, then alphabetical."""
    return sorted(dict.fromkeys(values), key=_bone_key)


def ordered_sides(values) -> list:
    """Distinct sides of ``values``: R, L, then any other code alphabetically."""
    order = list(SIDE_NAMES)
    return sorted(dict.fromkeys(values),
                  key=lambda s: (order.index(s), "") if s in order else (len(order), str(s)))


def bone_sides_as_written(pairs, present) -> tuple[tuple[str, str], ...]:
    """The user's (side, bone) ``pairs`` as the ``present`` (side, bone) pairs of a table
    write them, in order and without repeats.

    A pair is matched as :func:`~sklearn_gsgw.datasets.select_meshes` matches a selection:
    the side by the words left/right or the letters (any case), the bone by its code or
    its anatomical name (``("right", "cap")`` is the table's ``("R", "capitate")``), any
    case; the pair's own spelling of the bone wins where several match. A pair that
    matches none is kept as given (the caller says that the table does not hold it).
    """
    present = list(dict.fromkeys((str(side), str(bone)) for side, bone in present))
    written = []
    for side, bone in pairs:
        given = (str(side), str(bone))
        key = (normalize_side(given[0]), bone_key(given[1]))
        matches = [p for p in present if (normalize_side(p[0]), bone_key(p[1])) == key]
        closest = [p for p in matches if p[1] == given[1]] + matches
        written.append(given if given in present or not closest else closest[0])
    return tuple(dict.fromkeys(written))


def row_label(table: pd.DataFrame, position: int) -> str:
    """A mesh table's row as messages name it: its ``path``, else its ``mesh`` when that is
    a file name, else ``"row i"`` with ``i`` its index label (an in-memory mesh)."""
    given = table["path"].iat[position] if "path" in table.columns else None
    if not isinstance(given, (str, os.PathLike)):
        given = table["mesh"].iat[position]
    if isinstance(given, (str, os.PathLike)):
        return os.fspath(given)
    return f"row {table.index[position]}"


def row_labels(table: pd.DataFrame) -> list[str]:
    """:func:`row_label` of every row, in order."""
    return [row_label(table, i) for i in range(len(table))]
