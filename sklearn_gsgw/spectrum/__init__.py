"""Laplace-Beltrami spectra: the operators, the :class:`Spectrum` values and :class:`LBOSpectrum`.

Sign convention: ``W = -igl.cotmatrix(V, F)`` is the symmetric positive
semi-definite cotangent stiffness matrix (libigl's ``cotmatrix`` itself is
negative semi-definite) and ``A`` the lumped (diagonal) mass matrix, so that
``W phi = lambda A phi`` has eigenvalues ``lambda_1 <= lambda_2 <= ...``, ``lambda_1``
(the constant function's) 0 to rounding, and eigenvectors that are A-orthonormal,
``Phi^T A Phi = I`` (not Euclidean orthonormal). On an open surface (the cut ulna
shaft) this is the natural Neumann problem.

One job per module:

=====================  ===================================================================
module                 holds
=====================  ===================================================================
:mod:`.operators`      ``W`` and ``A``: cotangent or intrinsic Delaunay stiffness, mass
:mod:`.values`         :class:`Spectrum`, :class:`SpectrumSummary` (truncation, unit area)
:mod:`.inputs`         the checks of an input list and the names messages quote
:mod:`.job`            one mesh: read, check or repair, solve and verify, cache key
:mod:`.estimator`      :func:`compute_spectrum` and the :class:`LBOSpectrum` transformer
=====================  ===================================================================

Every name is importable from :mod:`sklearn_gsgw.spectrum`.
"""

# Besides __all__, the input checks the descriptors share, the constants of the operators
# and of the job, and the job's error of several components are importable from here
# (the noqa lines).
from .._cache import SpectrumCache, spectrum_cache
from .estimator import LBOSpectrum, MeshRepairWarning, compute_spectrum
from .inputs import check_shape_list, shape_name  # noqa: F401
from .job import NEEDLE_ANGLE, ZERO_EIGENVALUE_TOL, ConnectedComponentsError  # noqa: F401
from .operators import (  # noqa: F401
    LAPLACIANS,
    MASS_TYPES,
    MIN_INTRINSIC_DELAUNAY_ANGLE,
    laplace_beltrami_operators,
)
from .values import SETTINGS_KEYS, Spectrum, SpectrumSummary, area_exponent  # noqa: F401

__all__ = [
    "MeshRepairWarning",
    "SETTINGS_KEYS",
    "Spectrum",
    "SpectrumCache",
    "SpectrumSummary",
    "LBOSpectrum",
    "compute_spectrum",
    "laplace_beltrami_operators",
    "spectrum_cache",
]
