"""Checks of a cohort that the per-bone-side tests cannot see: units and mesh resolution.

Both checks look at one side and bone at a time, and both are ratios, so they do not
depend on the unit of the meshes (a bone in metres and in micrometres is the same bone):

- :func:`unit_notes`: the surface areas of one bone should not span a factor of
  :data:`UNIT_LENGTH_FACTOR` squared; when they do, some meshes are almost certainly in
  another unit (metres next to millimetres), and the scale-dependent descriptors
  measure the unit, not the shape;
- :func:`resolution_notes`: vertex counts that differ within a bone-side leak into the
  seed-weighted GSGW, and, when they differ *between the groups*, into every descriptor
  (a coarse mesh biases its eigenvalues).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd
from pandas.api.typing import SeriesGroupBy

from .._messages import listing
from .names import DESCRIPTORS, bone_label, side_label

__all__ = ["FLAG_KINDS", "RESOLUTION_SPREAD", "UNIT_FACTORS", "UNIT_LENGTH_FACTOR", "Note",
           "cohort_flags", "resolution_notes", "unit_factor", "unit_fix", "unit_notes"]

#: Ratio of linear size (square root of the surface-area ratio) within one bone-side from
#: which the study suspects mixed units. Adult bones of one kind differ by well under 2x
#: in length between people; a metre/millimetre mix is 1000x, an inch/millimetre one 25.4x.
UNIT_LENGTH_FACTOR = 10.0

#: Max/min vertex count within one bone-side from which the study notes mixed resolutions.
RESOLUTION_SPREAD = 1.2

#: Length ratios between the units meshes come in (cm/mm, in/mm, m/cm, ft/mm, m/mm or
#: mm/um): a measured factor within :data:`UNIT_MATCH` of one is rounded to it in the fix.
UNIT_FACTORS = (10.0, 25.4, 100.0, 304.8, 1000.0)
UNIT_MATCH = 1.25

#: The kinds of cohort flag, by the check that raises them.
FLAG_KINDS = ("units", "resolution")

#: Descriptors that change under a uniform scaling of the mesh (the others are invariant).
SCALE_DEPENDENT = ("gsgw", "hks", "wks")

#: Descriptors that scale as (area / vertex count)^2: the seed weighting.
RESOLUTION_DEPENDENT = ("gsgw", "gsgw_unit_area")


class Note(NamedTuple):
    """A cohort note, the descriptor columns it concerns (their rows get a flag) and its
    kind (one of :data:`FLAG_KINDS`)."""

    text: str
    descriptors: tuple[str, ...]
    kind: str = "units"


def _factor(x: float) -> str:
    """A ratio as people write it: ``1,000`` or ``25.4``."""
    return f"{x:,.0f}" if x >= 100 else f"{x:.3g}"


def _labels(keys) -> str:
    """``"the GSGW column"``, ``"the GSGW and HKS columns"``."""
    names = [DESCRIPTORS[k] for k in keys]
    if len(names) == 1:
        return f"the {names[0]} column"
    return f"the {', '.join(names[:-1])} and {names[-1]} columns"


def _subjects(subjects) -> str:
    """``"subject 3"``, ``"subjects 3, 4"``."""
    return f"subject{'s' if len(subjects) != 1 else ''} {listing(subjects)}"


def unit_factor(factor: float) -> float:
    """``factor`` rounded to the unit ratio of :data:`UNIT_FACTORS` within
    :data:`UNIT_MATCH` of it, else to two significant digits."""
    known = min(UNIT_FACTORS, key=lambda f: abs(np.log(factor / f)))
    if abs(np.log(factor / known)) <= np.log(UNIT_MATCH):
        return known
    return float(f"{factor:.2g}")


def unit_fix(factor: float, how: str, count: int) -> str:
    """The rescaling that undoes meshes ``factor`` (rounded by :func:`unit_factor`) times
    ``how`` ("smaller"/"larger") in length than the others: multiply or divide."""
    shown = f"{factor:g}"
    whose = "its" if count == 1 else "their"
    if how == "smaller":
        return (f"multiply {whose} vertices by {shown} "
                f"(mesh.with_vertices(mesh.vertices * {shown}))")
    return (f"divide {whose} vertices by {shown} "
            f"(mesh.with_vertices(mesh.vertices / {shown}))")


def _by_bone_side(meta: pd.DataFrame, values) -> SeriesGroupBy:
    series = pd.Series(np.asarray(values, dtype=np.float64), index=meta.index)
    return series.groupby([meta["side"], meta["bone"]], sort=False)


def _odd_sizes(meta: pd.DataFrame, log_sizes: pd.Series) -> list[str]:
    """Phrases for the meshes whose linear size is more than ``sqrt(UNIT_LENGTH_FACTOR)``
    from the bone-side's median, smaller and larger ones apart and grouped by their factor
    to the others' median size (:func:`unit_factor`: an inch mesh and a metre mesh among
    millimetres are two phrases), each with its subjects and the rescaling that undoes
    it; none for two meshes (no majority to go by)."""
    if len(log_sizes) < 3:
        return []
    offset = log_sizes - log_sizes.median()
    limit = 0.5 * np.log(UNIT_LENGTH_FACTOR)
    typical = log_sizes[offset.abs() <= limit].median()
    phrases = []
    for how, odd in (("smaller", offset < -limit), ("larger", offset > limit)):
        factors = np.exp((log_sizes[odd] - typical).abs())
        groups: dict[float, list] = {}
        for index, factor in factors.items():
            groups.setdefault(unit_factor(float(factor)), []).append(index)
        for unit, members in sorted(groups.items()):
            subjects = sorted(meta.loc[members, "subject"].astype(str))
            count = len(members)
            phrases.append(f"{count} of {len(log_sizes)} meshes {'is' if count == 1 else 'are'} "
                           f"about {_factor(float(factors[members].median()))}x {how} in "
                           f"length than the others ({_subjects(subjects)}): if in another "
                           f"unit, {unit_fix(unit, how, count)}")
    return phrases


def unit_notes(meta: pd.DataFrame, spectra, descriptors) -> dict[tuple, Note]:
    """A note per bone-side whose meshes differ implausibly in size: mixed units?

    With ``L_i = sqrt(A_i)`` the linear size of mesh i (``A_i`` its surface area), a
    bone-side is flagged when ``max L / min L >= UNIT_LENGTH_FACTOR`` (areas spanning
    ``UNIT_LENGTH_FACTOR**2``). The note names the meshes more than
    ``sqrt(UNIT_LENGTH_FACTOR)`` from the median size, smaller and larger apart (those in
    an odd unit, two odd units included, one phrase per factor), with their factor to the
    others' median and the rescaling that undoes it: a mesh f times larger is divided by
    f, a smaller one multiplied (f rounded to a unit ratio of :data:`UNIT_FACTORS` within
    :data:`UNIT_MATCH`). A size
    difference between groups (men's bones are larger) stays far below the threshold
    and is not flagged. Meshes without a finite positive area are left out of the check.

    Parameters
    ----------
    meta : DataFrame
        Columns ``subject``, ``side``, ``bone``; one row per spectrum.
    spectra : sequence of Spectrum or SpectrumSummary
        Aligned with ``meta``; their ``total_area`` is used.
    descriptors : sequence of str
        The study's descriptor keys, to name the scale-dependent columns.

    Returns
    -------
    dict
        ``(side, bone) -> Note``, only for the flagged bone-sides; the note's
        descriptors are the study's scale-dependent ones.
    """
    areas = np.array([s.total_area for s in spectra], dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_size = np.where(np.isfinite(areas) & (areas > 0), 0.5 * np.log(areas), np.nan)
    affected = tuple(k for k in SCALE_DEPENDENT if k in descriptors)
    notes = {}
    for (side, bone), sizes in _by_bone_side(meta, log_size):
        sizes = sizes.dropna()
        if len(sizes) < 2 or np.exp(sizes.max() - sizes.min()) < UNIT_LENGTH_FACTOR:
            continue
        spread = float(np.exp(sizes.max() - sizes.min()))
        odd = "; ".join(_odd_sizes(meta, sizes))
        generic = ("" if odd else "; rescale the odd meshes (multiply the smaller ones, or "
                   "divide the larger ones, by the factor between them)")
        notes[(side, bone)] = Note(
            f"{side_label(side)}, {bone_label(bone)}: units? surface areas span a factor of "
            f"{_factor(spread ** 2)} ({_factor(spread)}x in length), far more than one bone "
            f"varies between people{'; ' + odd if odd else ''}. Check that every mesh is in "
            "the same unit (metres next to millimetres is 1000x, inches 25.4x, centimetres "
            f"10x) and re-export or rescale the odd ones{generic}"
            + (f"; until then {_labels(affected)} mostly measure"
               f"{'s' if len(affected) == 1 else ''} the unit"
               if affected else ""), affected, "units")
    return notes


def resolution_notes(meta: pd.DataFrame, spectra, group_column: str,
                     descriptors) -> dict[tuple, Note]:
    """A note per bone-side whose vertex counts differ by more than :data:`RESOLUTION_SPREAD`.

    The seed-weighted GSGW (and its unit-area column) scales as ``(A / m)^2`` (area A,
    m vertices), so it mixes resolution into shape; the normalized weighting removes
    that factor. When the groups' median vertex counts differ by more than
    :data:`RESOLUTION_SPREAD` as well, no descriptor is safe: the eigenvalues of a
    coarse mesh are biased, and the bias differs between the groups.

    Returns
    -------
    dict
        ``(side, bone) -> Note``, only for the bone-sides with a spread; the note's
        descriptors are the seed-weighted ones, or all of them when the groups differ.
    """
    counts = [s.n_vertices for s in spectra]
    seeded = tuple(k for k in RESOLUTION_DEPENDENT if k in descriptors)
    notes = {}
    for (side, bone), of_side in _by_bone_side(meta, counts):
        spread = of_side.max() / of_side.min()
        if spread <= RESOLUTION_SPREAD:
            continue
        note = (f"{side_label(side)}, {bone_label(bone)}: vertex counts range from "
                f"{of_side.min():,.0f} to {of_side.max():,.0f} ({_factor(spread)}x)")
        if seeded:
            plural = len(seeded) != 1
            note += (f"; {_labels(seeded)} scale{'' if plural else 's'} as (area / vertex "
                     f"count)^2 and mix{'' if plural else 'es'} resolution into shape (the "
                     "normalized-weighting GSGW removes that factor)")
        affected = seeded
        medians = of_side.groupby(meta.loc[of_side.index, group_column]).median()
        if medians.max() / medians.min() > RESOLUTION_SPREAD:
            shown = ", ".join(f"{g}: {m:,.0f}" for g, m in medians.items())
            note += (f"; the median vertex count differs between the groups ({shown}), so "
                     "every descriptor can differ by resolution alone (a coarse mesh biases "
                     "its eigenvalues): remesh this bone's meshes to similar vertex counts "
                     "before the study")
            affected = tuple(descriptors)
        notes[(side, bone)] = Note(note, affected, "resolution")
    return notes


def cohort_flags(meta: pd.DataFrame, spectra, group_column, descriptors
                 ) -> tuple[list[str], dict[tuple, tuple[str, ...]]]:
    """The notes of :func:`unit_notes` and :func:`resolution_notes`, and the flags.

    Returns
    -------
    notes : list of str
        Units first, then resolutions, in the order of the bone-sides.
    flags : dict
        ``(side, bone, descriptor) -> kinds``: for each row of ``results`` that a note
        concerns, the kinds of its notes (of :data:`FLAG_KINDS`, in that order).
    """
    notes, flags = [], {}
    for found in (unit_notes(meta, spectra, descriptors),
                  resolution_notes(meta, spectra, group_column, descriptors)):
        for (side, bone), note in found.items():
            notes.append(note.text)
            for descriptor in note.descriptors:
                kinds = flags.setdefault((side, bone, descriptor), [])
                if note.kind not in kinds:
                    kinds.append(note.kind)
    return notes, {key: tuple(kinds) for key, kinds in flags.items()}
