"""The parameters of :func:`~sklearn_gsgw.study.run_study`, checked at once.

:data:`RUN_STUDY_CONSTRAINTS` declares them in the estimators' terms
(:mod:`sklearn_gsgw._params`); :func:`study_settings` checks them and returns the
:class:`StudySettings` that every stage of the study reads.
"""

from __future__ import annotations

import os
from collections.abc import Hashable
from dataclasses import dataclass
from numbers import Integral

import numpy as np

from .._params import HasMethods, Interval, InvalidParameterError, Options, check_values
from ..stats import STATISTICS
from .features import check_descriptors
from .group_tests import TESTS, model_formula
from .maps import check_maps
from .sensitivity import MIN_GRID_N_EIGS, default_sensitivity_n_eigs

__all__ = ["ON_ERROR", "ON_INVALID", "RUN_STUDY_CONSTRAINTS", "SIDES", "StudySettings",
           "study_settings"]

#: ``run_study(on_error=...)``: stop at the first bad mesh, or leave it out and list it.
ON_ERROR = ("fail", "skip")

#: ``run_study(on_invalid=...)``: a mesh with repairable defects is an error, or repaired.
ON_INVALID = ("raise", "repair")

#: ``run_study(sides=...)``: one table per side, or left bones mirrored and pooled with the
#: right ones.
SIDES = ("separate", "pooled")


def _at_least(minimum: int) -> list:
    return [Interval(Integral, minimum, None, closed="left")]


#: Accepted values of run_study's parameters (``random_state`` as in ``GroupShapeTest``;
#: ``n_jobs``, ``verbose`` and ``memory`` as in ``LBOSpectrum``). ``descriptors`` and
#: ``covariates`` are checked by their own normalization, the table's columns by
#: :mod:`~sklearn_gsgw.study.table_checks`.
RUN_STUDY_CONSTRAINTS = {
    "on_error": [Options(ON_ERROR)],
    "on_invalid": [Options(ON_INVALID)],
    "sides": [Options(SIDES)],
    "allow_duplicate_meshes": ["boolean"],
    "test": [Options(TESTS)],
    "random_state": ["random_state", np.random.Generator],
    "n_eigs": _at_least(2),
    "resolution": _at_least(1),
    "n_components": [Options({"auto"}), *_at_least(1)],
    "n_permutations": _at_least(1),
    "statistic": [Options(STATISTICS)],
    "sensitivity": [Options({"auto"}), "array-like", None],
    "sensitivity_resolutions": ["array-like"],
    "sensitivity_n_eigs": ["array-like", None],
    "n_jobs": [Integral, None],
    "verbose": ["verbose"],
    "memory": [None, str, os.PathLike, HasMethods(["cache"])],
}

_OWNER = "run_study"


@dataclass(frozen=True)
class StudySettings:
    """The checked parameters of one run of the study.

    Attributes are run_study's parameters, normalized: ``covariates`` and
    ``descriptors`` as tuples without repeats, ``sensitivity`` as a (side, bone) pair of
    strings, ``"auto"`` (until :func:`~.sensitivity.choose_sensitivity` picks the pair
    from the table) or None (no grid), with ``sensitivity_auto`` saying whether it was
    chosen so; its axes as tuples of ints (``sensitivity_n_eigs`` defaulted from
    ``n_eigs``), and ``random_state`` as ``seed``: the int that :attr:`entropy` derives
    from (a Generator or RandomState gives one draw), or None. ``maps`` is None, "all",
    "significant" or a tuple of (side, bone) pairs (:func:`~.maps.check_maps`).
    """

    group_column: Hashable
    covariates: tuple[str, ...]
    descriptors: tuple[str, ...]
    n_eigs: int
    resolution: int
    n_components: int | str
    n_permutations: int
    statistic: str
    seed: int | None
    entropy: int
    sensitivity: tuple[str, str] | str | None
    sensitivity_resolutions: tuple[int, ...]
    sensitivity_n_eigs: tuple[int, ...]
    on_error: str
    on_invalid: str
    sides: str
    allow_duplicate_meshes: bool
    test: str
    n_jobs: int | None
    memory: object
    verbose: int
    sensitivity_auto: bool = False
    maps: str | tuple | None = None

    @property
    def n_solve(self) -> int:
        """Eigenpairs solved per mesh: enough for the descriptors and the grid."""
        return max(self.n_eigs, max(self.sensitivity_n_eigs) if self.sensitivity else 0)

    @property
    def pooled(self) -> bool:
        """Whether the left bones are mirrored and tested with the right ones."""
        return self.sides == "pooled"

    @property
    def keep_all(self) -> bool:
        """Whether every full spectrum is kept (SIHKS needs the eigenvectors)."""
        return "sihks" in self.descriptors

    @property
    def formula(self) -> str:
        """The model of every test, ``"shape ~ age + sex"``."""
        return model_formula(self.group_column, self.covariates)


def _seed(random_state) -> int | None:
    """The run's integer seed: ``random_state`` itself, one draw in [0, 2**32) from a
    Generator or RandomState (which advances it), or None for fresh entropy."""
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**32))
    if isinstance(random_state, np.random.RandomState):
        return int(random_state.randint(0, 2**32, dtype=np.int64))
    return None if random_state is None else int(random_state)


def _axis(name: str, values, minimum: int) -> tuple[int, ...]:
    """A grid axis as a tuple of ints, each checked to be at least ``minimum``."""
    values = tuple(values)
    for i, value in enumerate(values):
        item = f"{name}[{i}]"
        check_values(_OWNER, {item: value}, {item: _at_least(minimum)})
    return tuple(int(v) for v in values)


def _pair(sensitivity) -> tuple[str, str] | str | None:
    if sensitivity is None or (isinstance(sensitivity, str) and sensitivity == "auto"):
        return sensitivity
    if len(sensitivity) != 2:
        raise InvalidParameterError(f"The 'sensitivity' parameter of {_OWNER} must be a "
                                    f"(side, bone) pair, 'auto' or None. Got {sensitivity!r} "
                                    "instead.")
    return str(sensitivity[0]), str(sensitivity[1])


def study_settings(*, group_column, covariates, descriptors, n_eigs, resolution,
                   n_components, n_permutations, statistic, random_state, sensitivity,
                   sensitivity_resolutions, sensitivity_n_eigs, on_error, test, n_jobs,
                   memory, verbose, on_invalid="raise", sides="separate",
                   allow_duplicate_meshes=False, maps=None) -> StudySettings:
    """Check run_study's parameters against :data:`RUN_STUDY_CONSTRAINTS`.

    ``covariates`` must be normalized already
    (:func:`~sklearn_gsgw.study.table_checks.normalized_covariates`).

    Returns
    -------
    StudySettings

    Raises
    ------
    InvalidParameterError
        A ``ValueError`` naming the first invalid parameter, what is accepted and the
        value given.
    ValueError
        For unknown descriptors, or a ``maps`` that is none of its forms.
    """
    values = dict(on_error=on_error, test=test, random_state=random_state, n_eigs=n_eigs,
                  resolution=resolution, n_components=n_components,
                  n_permutations=n_permutations, statistic=statistic, sensitivity=sensitivity,
                  sensitivity_resolutions=sensitivity_resolutions,
                  sensitivity_n_eigs=sensitivity_n_eigs, n_jobs=n_jobs, verbose=verbose,
                  memory=memory, on_invalid=on_invalid, sides=sides,
                  allow_duplicate_meshes=allow_duplicate_meshes)
    check_values(_OWNER, values, RUN_STUDY_CONSTRAINTS)
    seed = _seed(random_state)
    if sensitivity_n_eigs is None:
        sensitivity_n_eigs = default_sensitivity_n_eigs(n_eigs)
    return StudySettings(
        group_column=group_column, covariates=tuple(covariates),
        descriptors=check_descriptors(descriptors), n_eigs=int(n_eigs),
        resolution=int(resolution),
        n_components=n_components if n_components == "auto" else int(n_components),
        n_permutations=int(n_permutations), statistic=statistic, seed=seed,
        entropy=np.random.SeedSequence(seed).entropy, sensitivity=_pair(sensitivity),
        sensitivity_resolutions=_axis("sensitivity_resolutions", sensitivity_resolutions, 1),
        sensitivity_n_eigs=_axis("sensitivity_n_eigs", sensitivity_n_eigs, MIN_GRID_N_EIGS),
        on_error=on_error, on_invalid=on_invalid, sides=sides,
        allow_duplicate_meshes=bool(allow_duplicate_meshes), test=test, n_jobs=n_jobs,
        memory=memory, verbose=int(verbose), sensitivity_auto=isinstance(sensitivity, str),
        maps=check_maps(maps))
