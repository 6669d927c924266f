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

import numpy as np
import pandas as pd

from ..datasets._files import listing
from .names import DESCRIPTORS, bone_label, side_label

__all__ = ["RESOLUTION_SPREAD", "UNIT_LENGTH_FACTOR", "resolution_notes", "unit_notes"]

#: Ratio of linear size (square root of the surface-area ratio) within one bone-side from
#: which the study suspects mixed units. Adult bones of one kind differ by well under 2x
#: in length between people; a metre/millimetre mix is 1000x, an inch/millimetre one 25.4x.
UNIT_LENGTH_FACTOR = 10.0

#: Max/min vertex count within one bone-side from which the study notes mixed resolutions.
RESOLUTION_SPREAD = 1.2

#: Descriptors that change under a uniform scaling of the mesh (the others are invariant).
SCALE_DEPENDENT = ("gsgw", "hks", "wks")

#: Descriptors that scale as (area / vertex count)^2: the seed weighting.
RESOLUTION_DEPENDENT = ("gsgw", "gsgw_unit_area")


def _factor(x: float) -> str:
    """A ratio as people write it: ``1,000`` or ``25.4``."""
    return f"{x:,.0f}" if x >= 100 else f"{x:.3g}"


def _labels(keys, descriptors) -> str:
    return ", ".join(DESCRIPTORS[k] for k in keys if k in descriptors)


def _by_bone_side(meta: pd.DataFrame, values) -> pd.core.groupby.SeriesGroupBy:
    series = pd.Series(np.asarray(values, dtype=np.float64), index=meta.index)
    return series.groupby([meta["side"], meta["bone"]], sort=False)


def _odd_cluster(log_sizes: pd.Series) -> tuple[pd.Index, float, str]:
    """Split the sorted log sizes at their largest gap; return the minority side's meshes
    (the smaller ones on a tie), the factor ``exp(|median above - median below|)`` between
    the two sides, and whether the minority is ``"smaller"`` or ``"larger"``."""
    ordered = log_sizes.sort_values()
    cut = int(np.argmax(np.diff(ordered.to_numpy()))) + 1
    below, above = ordered.iloc[:cut], ordered.iloc[cut:]
    factor = float(np.exp(above.median() - below.median()))
    if len(above) < len(below):
        return above.index, factor, "larger"
    return below.index, factor, "smaller"


def unit_notes(meta: pd.DataFrame, spectra, descriptors) -> dict[tuple, str]:
    """A note per bone-side whose meshes differ implausibly in size: mixed units?

    With ``L_i = sqrt(A_i)`` the linear size of mesh i (``A_i`` its surface area), a
    bone-side is flagged when ``max L / min L >= UNIT_LENGTH_FACTOR`` (areas spanning
    ``UNIT_LENGTH_FACTOR**2``). Split at the largest gap of the sorted ``log L``, the
    note names the subjects of the part with fewer meshes (those in the odd unit) and
    the factor between the two parts' median sizes. A size difference between groups
    (men's bones are larger) stays far below the threshold and is not flagged.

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
        ``(side, bone) -> note``, only for the flagged bone-sides.
    """
    log_size = 0.5 * np.log([s.total_area for s in spectra])
    notes = {}
    for (side, bone), sizes in _by_bone_side(meta, log_size):
        spread = float(np.exp(sizes.max() - sizes.min()))
        if spread < UNIT_LENGTH_FACTOR:
            continue
        odd, factor, how = _odd_cluster(sizes)
        subjects = sorted(meta.loc[odd, "subject"].astype(str))
        affected = _labels(SCALE_DEPENDENT, descriptors)
        notes[(side, bone)] = (
            f"{side_label(side)}, {bone_label(bone)}: units? surface areas span a factor of "
            f"{_factor(spread ** 2)} ({_factor(spread)}x in length), far more than one bone varies "
            f"between people; {len(odd)} of {len(sizes)} meshes are about {_factor(factor)}x "
            f"{how} than the others (subject(s) {listing(subjects)}). Check that every "
            "mesh is in the same unit (metres next to millimetres is 1000x, inches 25.4x) "
            "and rescale, e.g. mesh.with_vertices(mesh.vertices * 1000)"
            + (f"; until then the {affected} column(s) mostly measure the unit" if affected
               else ""))
    return notes


def resolution_notes(meta: pd.DataFrame, spectra, group_column: str,
                     descriptors) -> dict[tuple, str]:
    """A note per bone-side whose vertex counts differ by more than :data:`RESOLUTION_SPREAD`.

    The seed-weighted GSGW (and its unit-area column) scales as ``(A / m)^2`` (area A,
    m vertices), so it mixes resolution into shape; the normalized weighting removes
    that factor. When the groups' median vertex counts differ by more than
    :data:`RESOLUTION_SPREAD` as well, no descriptor is safe: the eigenvalues of a
    coarse mesh are biased, and the bias differs between the groups.

    Returns
    -------
    dict
        ``(side, bone) -> note``, only for the bone-sides with a spread.
    """
    counts = [s.n_vertices for s in spectra]
    notes = {}
    for (side, bone), of_side in _by_bone_side(meta, counts):
        spread = of_side.max() / of_side.min()
        if spread <= RESOLUTION_SPREAD:
            continue
        note = (f"{side_label(side)}, {bone_label(bone)}: vertex counts range from "
                f"{of_side.min():,.0f} to {of_side.max():,.0f} ({_factor(spread)}x)")
        seeded = _labels(RESOLUTION_DEPENDENT, descriptors)
        if seeded:
            note += (f"; the {seeded} column(s) scale as (area / vertex count)^2 and mix "
                     "resolution into shape (the normalized-weighting GSGW removes that "
                     "factor)")
        medians = of_side.groupby(meta.loc[of_side.index, group_column]).median()
        if medians.max() / medians.min() > RESOLUTION_SPREAD:
            shown = ", ".join(f"{g}: {m:,.0f}" for g, m in medians.items())
            note += (f"; the median vertex count differs between the groups ({shown}), so "
                     "every descriptor can differ by resolution alone (a coarse mesh biases "
                     "its eigenvalues): remesh this bone's meshes to similar vertex counts "
                     "before the study")
        notes[(side, bone)] = note
    return notes
