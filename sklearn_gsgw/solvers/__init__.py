"""Eigensolvers for the Laplace-Beltrami pencil ``W phi = lambda A phi``, and their verification.

``W`` is the symmetric positive semi-definite cotangent stiffness matrix and ``A = diag(a)``
the lumped mass matrix (``a > 0``). The package has one module per concept:

- :mod:`~sklearn_gsgw.solvers.backends`: the factorization of ``K = W - sigma A``
  (``"cholespy"``: CHOLMOD's sparse Cholesky, first choice of ``"auto"``; ``"superlu"``: scipy's
  SuperLU in symmetric mode, the fallback where cholespy cannot be installed);
- :mod:`~sklearn_gsgw.solvers.shift_invert`: the operator ``C = A^{1/2} K^{-1} A^{1/2}``;
- :mod:`~sklearn_gsgw.solvers.krylov`: the thick-restart block Krylov iteration on ``C`` (the
  default method);
- :mod:`~sklearn_gsgw.solvers.arpack`: the fallbacks, ARPACK Lanczos on ``C`` and a dense solve
  for small meshes;
- :mod:`~sklearn_gsgw.solvers.verification`: scale-invariant residuals, A-orthonormality,
  Rayleigh-Ritz repair, deterministic signs;
- :mod:`~sklearn_gsgw.solvers.dispatch`: :func:`solve_eigenpairs`, which solves at unit area,
  verifies every result, retries with the next method and finally raises
  :class:`EigenSolveError` (a ``ValueError``) naming the mesh.
"""

from .backends import SOLVERS, available_backends
from .dispatch import EigenResult, EigenSolveError, solve_eigenpairs
from .verification import (
    ORTHONORMALITY_TOL,
    RESIDUAL_TOL,
    a_orthonormality_error,
    fix_signs,
    rayleigh_ritz,
    residual_norms,
    verify_eigenpairs,
)

__all__ = [
    "SOLVERS",
    "EigenResult",
    "EigenSolveError",
    "available_backends",
    "solve_eigenpairs",
    "verify_eigenpairs",
    "residual_norms",
    "a_orthonormality_error",
    "rayleigh_ritz",
    "fix_signs",
    "RESIDUAL_TOL",
    "ORTHONORMALITY_TOL",
]
