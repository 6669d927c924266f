"""A study that stops before its tables: one short reason, and what it had done by then.

:class:`StudyAbortedError` is the ValueError of such a stop. Its message is one line;
the long lists go to its attributes, which ``gsgw study`` writes next to where the
report would have been: the meshes left out so far (``skipped.csv``), the QC table of
every mesh (``meshes.csv``) and, when no bone-side can be tested, the reason of each
(``not_tested.csv``). :func:`check_testable` is that last check, run before any mesh is
read and again after the meshes that could not be solved are left out; when pooling the
sides would make bones testable, its message says so and names the option.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .group_tests import plan_tests
from .names import bone_label, side_label
from .sides import pool_sides, pooled_covariates

__all__ = ["UNTESTED_COLUMNS", "StudyAbortedError", "check_testable", "pooling_notes"]

#: Columns of :attr:`StudyAbortedError.untested` and of ``not_tested.csv``.
UNTESTED_COLUMNS = ("side", "bone", "n_subjects", "group_sizes", "reason")


class StudyAbortedError(ValueError):
    """:func:`~sklearn_gsgw.study.run_study` stopped before its tables.

    Attributes
    ----------
    skipped : DataFrame or None
        The meshes left out by ``on_error="skip"`` until then (the columns of
        :attr:`StudyResult.skipped <sklearn_gsgw.study.StudyResult.skipped>`); None
        before the spectra.
    meshes : DataFrame or None
        The QC table of the meshes (:attr:`StudyResult.meshes
        <sklearn_gsgw.study.StudyResult.meshes>`), when the spectra were computed.
    untested : DataFrame or None
        When no bone-side can be tested: one row per bone-side with the columns of
        :data:`UNTESTED_COLUMNS`.

    See Also
    --------
    run_study : The study that raises it.
    StudyResult : What a study that does not stop returns.

    Examples
    --------
    One woman and three men: no bone-side has two groups of at least 2 subjects, so the
    study stops before it reads a mesh, with the reason of each bone-side:

    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> from sklearn_gsgw.study import StudyAbortedError, run_study
    >>> cohort = make_carpal_cohort(n_female=1, n_male=3, n_vertices=102, bones=["ham"])
    >>> try:
    ...     run_study(cohort, "sex", descriptors=("gps",), sensitivity=None)
    ... except StudyAbortedError as error:
    ...     aborted = error
    >>> print(aborted)
    no bone-side can be tested: 2 bone-side(s), e.g. Right wrist, Hamate: group F with
    fewer than 2 subjects (group sizes F: 1, M: 3)
    >>> aborted.untested[["side", "bone", "n_subjects", "group_sizes"]]
      side bone  n_subjects group_sizes
    0    R  ham           4     F:1;M:3
    1    L  ham           4     F:1;M:3
    >>> aborted.skipped is None and aborted.meshes is None  # no mesh was read
    True
    >>> isinstance(aborted, ValueError)
    True
    """

    def __init__(self, message: str, *, skipped=None, meshes=None, untested=None):
        super().__init__(message)
        self.skipped, self.meshes, self.untested = skipped, meshes, untested

    def __reduce__(self):
        return _rebuilt, (str(self), self.skipped, self.meshes, self.untested)

    def with_outputs(self, *, skipped, meshes) -> StudyAbortedError:
        """This error with the meshes skipped and the QC table filled in (where unset)."""
        if self.skipped is None:
            self.skipped = skipped
        if self.meshes is None:
            self.meshes = meshes
        return self


def _rebuilt(message, skipped, meshes, untested):
    return StudyAbortedError(message, skipped=skipped, meshes=meshes, untested=untested)


def _plan(meta: pd.DataFrame, settings, covariates) -> list:
    """One planned test per bone-side (the descriptor does not change testability)."""
    probe = {"any": np.zeros((len(meta), 1))}
    return plan_tests(meta, probe, settings.group_column, settings.n_components,
                      covariates=covariates, test=settings.test, statistic=settings.statistic)


def _untested_table(plan) -> pd.DataFrame:
    return pd.DataFrame({"side": [p.side for p in plan], "bone": [p.bone for p in plan],
                         "n_subjects": [len(p.rows) for p in plan],
                         "group_sizes": [p.group_sizes for p in plan],
                         "reason": [p.note.removeprefix("not tested: ") for p in plan]},
                        columns=list(UNTESTED_COLUMNS))


def _pooled_bones(meta: pd.DataFrame, settings) -> tuple[list, int]:
    """The bones a pooled study of ``meta`` could test, and how many bones there are; no
    bones when the study is pooled already or its sides are not L and R."""
    if settings.pooled or not set(meta["side"].astype(str)) <= {"L", "R"}:
        return [], 0
    pooled, _, _ = pool_sides(meta)
    plan = _plan(pooled, settings, pooled_covariates(settings.covariates))
    return [p.bone for p in plan if p.testable], len(plan)


def check_testable(meta: pd.DataFrame, settings, *, after: str = "") -> None:
    """Raise a :class:`StudyAbortedError` when no bone-side of ``meta`` can be tested.

    The message is one line: how many bone-sides, the first one's reason, and, when
    pooling the sides would make bones testable, how many and the option
    (``sides='pooled'``, ``gsgw study --sides pooled``). Every bone-side's reason is in
    the error's ``untested`` table. ``after`` qualifies when (e.g. after skipping).
    """
    plan = _plan(meta, settings, settings.covariates)
    if any(p.testable for p in plan):
        return
    first = plan[0]
    message = (f"no bone-side can be tested{after}: {len(plan)} bone-side(s), e.g. "
               f"{first.where}: {first.note.removeprefix('not tested: ')}")
    bones, n_bones = _pooled_bones(meta, settings)
    if bones:
        message += (f"; with the sides pooled (left bones mirrored onto the right) {len(bones)} "
                     f"of the {n_bones} bones can be tested: pass sides='pooled' (gsgw study "
                     "--sides pooled)")
    raise StudyAbortedError(message, untested=_untested_table(plan))


def pooling_notes(meta: pd.DataFrame, settings) -> list[str]:
    """A note when some bone-sides cannot be tested but pooling the sides would test
    their bones (the hint :func:`check_testable` gives when none can be tested)."""
    untested = [p for p in _plan(meta, settings, settings.covariates) if not p.testable]
    bones, _ = _pooled_bones(meta, settings) if untested else ([], 0)
    gained = [p for p in untested if p.bone in bones]
    if not gained:
        return []
    where = "; ".join(f"{side_label(p.side)}, {bone_label(p.bone)}" for p in gained)
    return [f"{len(gained)} bone-side(s) not tested ({where}) can be tested with the sides "
            "pooled (left bones mirrored onto the right, one mesh per subject): pass "
            "sides='pooled' (gsgw study --sides pooled)"]
