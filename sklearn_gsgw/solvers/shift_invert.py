"""The shift-and-invert operator of the pencil ``W phi = lambda A phi`` with a diagonal ``A``.

.. math::

    C = A^{1/2} (W - \\sigma A)^{-1} A^{1/2}, \\qquad
    C \\psi = \\mu \\psi, \\quad \\lambda = \\sigma + 1/\\mu, \\quad \\phi = A^{-1/2} \\psi,

with a small negative shift ``sigma`` so that ``K = W - sigma A`` is symmetric positive
definite and is factorized once per mesh. Because ``A`` is diagonal, ``C`` is symmetric in the
Euclidean inner product: the Krylov methods need no ``M``-solves, and Euclidean-orthonormal
``psi`` give A-orthonormal ``phi``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["shift", "shifted_stiffness", "start_vectors", "ShiftInvertOperator"]

_SEED = 0


def shift(a: np.ndarray) -> float:
    """``sigma = -0.01 / area``: far below lambda_2 = O(1/area), and K is well conditioned."""
    return -1e-2 / float(a.sum())


def shifted_stiffness(W, a) -> sp.csr_matrix:
    """``K = W - sigma A`` (CSR), symmetric positive definite for a connected mesh."""
    return (W - shift(a) * sp.diags(a)).tocsr()


def start_vectors(n: int, width: int) -> np.ndarray:
    """Deterministic Gaussian start block, shape (n, width)."""
    return np.random.default_rng(_SEED).standard_normal((n, width))


class ShiftInvertOperator:
    """``C = A^{1/2} K^{-1} A^{1/2}`` applied to blocks of row vectors, counting the vectors solved.

    Blocks are ``(r, n)`` C-contiguous arrays, one vector per row, so that
    every projection on the basis is a row-major matrix product. The result is
    written into a buffer owned by the operator and reused by the next call, as
    are the ``(n, r)`` arrays the factorization solves in; with ``scratch``, one
    more ``(r, n)`` buffer for the caller's temporaries. Reusing them matters on
    large meshes: a fresh block-sized array at every step is fresh memory, and its
    page faults are paid at every step.
    """

    def __init__(self, factor, a):
        self._factor = factor
        self._sqrt_a = np.sqrt(a)
        self._buffers = {}
        self.n_solves = 0

    def buffers(self, r: int):
        """``(B, X, Yt, scratch)`` for blocks of ``r`` vectors, made once."""
        if r not in self._buffers:
            n = self._sqrt_a.shape[0]
            self._buffers[r] = (np.empty((n, r)), np.empty((n, r)), np.empty((r, n)),
                                np.empty((r, n)))
        return self._buffers[r]

    def __call__(self, Xt: np.ndarray) -> np.ndarray:
        r = Xt.shape[0]
        self.n_solves += r
        B, X, Yt, _ = self.buffers(r)
        np.multiply(Xt, self._sqrt_a, out=B.T)  # walks Xt's contiguous rows
        Y = self._factor.solve(B, out=X)
        np.multiply(Y.T, self._sqrt_a, out=Yt)
        return Yt
