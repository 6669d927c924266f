"""The fallback eigen-iterations: a dense solve for small meshes, ARPACK Lanczos otherwise."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from .shift_invert import shift, start_vectors

__all__ = ["dense_eigenpairs", "arpack_eigenpairs"]


def dense_eigenpairs(W, a, k):
    """All-at-once dense solve ``scipy.linalg.eigh(W, diag(a))`` for small meshes."""
    values, vectors = sla.eigh(W.toarray(), np.diag(a), subset_by_index=[0, k - 1])
    return values, vectors


def arpack_eigenpairs(W, a, k, factor, *, ncv=None, tol=0.0):
    """ARPACK Lanczos on ``C = A^{1/2} K^{-1} A^{1/2}`` (standard mode, largest mu)."""
    n = W.shape[0]
    sigma = shift(a)
    sqrt_a = np.sqrt(a)

    def apply_c(x):
        return sqrt_a * factor.solve(sqrt_a * np.ravel(x))

    operator = spla.LinearOperator((n, n), matvec=apply_c, dtype=np.float64)
    mu, psi = spla.eigsh(
        operator, k=k, which="LA", v0=start_vectors(n, 1)[:, 0], ncv=ncv, tol=tol
    )
    return sigma + 1.0 / mu, psi / sqrt_a[:, None]
