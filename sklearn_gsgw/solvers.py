"""Eigensolvers for the Laplace-Beltrami pencil ``W phi = lambda A phi``, and their verification.

``W`` is the symmetric positive semi-definite cotangent stiffness matrix and
``A = diag(a)`` the lumped mass matrix (``a > 0``). Every backend solves the
*standard* symmetric problem of the shifted and inverted operator

.. math::

    C = A^{1/2} (W - \\sigma A)^{-1} A^{1/2}, \\qquad
    C \\psi = \\mu \\psi, \\quad \\lambda = \\sigma + 1/\\mu, \\quad \\phi = A^{-1/2} \\psi,

with a small negative shift ``sigma`` so that ``K = W - sigma A`` is symmetric
positive definite and is factorized once per mesh. Because ``A`` is diagonal,
``C`` is symmetric in the Euclidean inner product: the Krylov method needs no
``M``-solves, and Euclidean-orthonormal ``psi`` give A-orthonormal ``phi``.

Backends (the factorization of ``K``):

- ``"cholespy"``: sparse Cholesky ``K = L L^T`` (CHOLMOD through the
  ``cholespy`` wheel, optional extra ``fast``); used by ``"auto"`` when installed.
- ``"superlu"``: ``scipy.sparse.linalg.splu`` (always available).

Eigen-iterations:

- a thick-restart block Krylov method (:func:`block_krylov_eigenpairs`) that
  applies ``C`` to blocks of vectors (multi-right-hand-side solves) and stops on
  the residual of the *original* pencil; the default for both backends;
- ARPACK Lanczos (``scipy.sparse.linalg.eigsh``) on the same operator, used as
  the fallback.

Every result passes :func:`verify_eigenpairs` before it is returned; a failure
retries with the next method and finally raises ``RuntimeError`` naming the mesh.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = [
    "SOLVERS",
    "EigenResult",
    "available_backends",
    "solve_eigenpairs",
    "verify_eigenpairs",
    "residual_norms",
    "a_orthonormality_error",
    "rayleigh_ritz",
    "fix_signs",
]

SOLVERS = ("auto", "cholespy", "superlu")

#: Acceptance thresholds of :func:`verify_eigenpairs`.
RESIDUAL_TOL = 1e-6
ORTHONORMALITY_TOL = 1e-8

#: Meshes this small (or with ``k`` this close to ``n``) are solved densely.
DENSE_MAX_VERTICES = 400

_SEED = 0

#: Relative overlap with the basis above which a block is re-orthogonalized.
_REORTHOGONALIZE = 1e-12


# --------------------------------------------------------------------------- memory


@contextmanager
def _small_pages():
    """Ask numpy not to request transparent huge pages for new arrays, for the block.

    numpy ``madvise``s every large array for huge pages. Where the kernel's THP
    ``defrag`` setting is ``madvise`` (a common default), each first touch of such
    memory may compact physical memory synchronously: on the 2-core development
    machine that cost a fresh process 0.8 s of a 0.7 s solve at 41k vertices and
    3 s of 9 s at 164k, with no gain afterwards. The setting is numpy's own process-wide
    flag (``_set_madvise_hugepage``); it is restored on exit, and left alone where
    numpy lacks it.
    """
    core = getattr(np, "_core", None) or np.core
    setter = getattr(core.multiarray, "_set_madvise_hugepage", None)
    if setter is None:
        yield
        return
    previous = setter(False)
    try:
        yield
    finally:
        setter(previous)


# --------------------------------------------------------------------------- backends


def _cholespy():
    try:
        import cholespy
    except ImportError as exc:
        raise ImportError(
            "solver='cholespy' needs the optional package cholespy: "
            "pip install cholespy (or pip install 'sklearn-gsgw[fast]')"
        ) from exc
    return cholespy


def available_backends() -> tuple[str, ...]:
    """Factorization backends importable here, fastest first.

    Returns
    -------
    tuple of str
        ``("cholespy", "superlu")`` when cholespy is installed, else ``("superlu",)``.
    """
    try:
        _cholespy()
    except ImportError:
        return ("superlu",)
    return ("cholespy", "superlu")


class _CholespyFactor:
    """``K = L L^T`` by CHOLMOD (cholespy); ``solve`` takes (n,) or (n, r) arrays."""

    name = "cholespy"

    def __init__(self, K: sp.spmatrix):
        cholespy = _cholespy()
        K = sp.csr_matrix(K)
        self.n = K.shape[0]
        self._solver = cholespy.CholeskySolverD(
            self.n,
            K.indptr.astype(np.int32),
            K.indices.astype(np.int32),
            np.ascontiguousarray(K.data, dtype=np.float64),
            cholespy.MatrixType.CSR,
        )

    def solve(self, B: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        B = np.ascontiguousarray(B, dtype=np.float64)
        X = np.empty_like(B) if out is None else out
        self._solver.solve(B, X)
        return X


class _SuperLUFactor:
    """``K = P^T L U Q^T`` by SuperLU (scipy); ``solve`` takes (n,) or (n, r) arrays."""

    name = "superlu"

    def __init__(self, K: sp.spmatrix):
        self.n = K.shape[0]
        self._lu = spla.splu(sp.csc_matrix(K))

    def solve(self, B: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        X = self._lu.solve(np.asarray(B, dtype=np.float64))
        if out is None:
            return X
        out[...] = X
        return out


_BACKENDS = {"cholespy": _CholespyFactor, "superlu": _SuperLUFactor}


def _backend_order(solver: str) -> list[str]:
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if solver == "auto":
        return list(available_backends())
    if solver == "cholespy":
        _cholespy()
    return [solver] + [b for b in available_backends() if b != solver]


# --------------------------------------------------------------------------- verification


#: Columns (eigenvectors) per block in the checks: temporaries stay at ``m * 16`` floats.
_CHECK_BLOCK = 16


def residual_norms(W, a, eigenvalues, eigenvectors) -> np.ndarray:
    """Relative residuals ``||W phi - lambda A phi|| / ((1 + lambda) ||A phi||)``, shape (k,).

    Parameters
    ----------
    W : scipy.sparse matrix of shape (m, m)
        Stiffness matrix (symmetric positive semi-definite).
    a : ndarray of shape (m,)
        Diagonal of the lumped mass matrix A.
    eigenvalues : ndarray of shape (k,)
    eigenvectors : ndarray of shape (m, k)

    Returns
    -------
    ndarray of shape (k,)
        One relative residual per pair (Euclidean norms).
    """
    residuals = np.empty(eigenvalues.shape[0])
    for start in range(0, eigenvalues.shape[0], _CHECK_BLOCK):
        block = slice(start, start + _CHECK_BLOCK)
        A_phi = a[:, None] * eigenvectors[:, block]
        R = W @ eigenvectors[:, block]
        R -= A_phi * eigenvalues[None, block]
        residuals[block] = np.sqrt(_column_sq_norms(R) / _column_sq_norms(A_phi))
    return residuals / (1.0 + np.abs(eigenvalues))


def _column_sq_norms(X):
    return np.einsum("ij,ij->j", X, X)


def a_orthonormality_error(a, eigenvectors) -> float:
    """``max |Phi^T A Phi - I|``: the loss of A-orthonormality of the columns of ``Phi``.

    Parameters
    ----------
    a : ndarray of shape (m,)
        Diagonal of the lumped mass matrix A.
    eigenvectors : ndarray of shape (m, k)

    Returns
    -------
    float
        Largest absolute entry of the ``(k, k)`` matrix ``Phi^T A Phi - I``.
    """
    gram = _a_gram(a, eigenvectors)
    return float(np.abs(gram - np.eye(gram.shape[0])).max())


def _a_gram(a, eigenvectors) -> np.ndarray:
    """``Phi^T A Phi``, shape (k, k), accumulated over blocks of vertices."""
    rows = max(1, (_CHECK_BLOCK * eigenvectors.shape[0]) // max(eigenvectors.shape[1], 1))
    gram = np.zeros((eigenvectors.shape[1], eigenvectors.shape[1]))
    for start in range(0, eigenvectors.shape[0], rows):
        block = eigenvectors[start:start + rows]
        gram += block.T @ (a[start:start + rows, None] * block)
    return gram


def verify_eigenpairs(W, a, eigenvalues, eigenvectors, residuals=None):
    """Residuals (k,), A-orthonormality error, and whether both meet the thresholds.

    The thresholds are ``residual <= 1e-6`` for every pair and
    ``||Phi^T A Phi - I||_max <= 1e-8``; non-finite values always fail.
    ``residuals`` already computed by :func:`residual_norms` for these very
    pairs may be passed in to save recomputing them.

    Parameters
    ----------
    W : scipy.sparse matrix of shape (m, m)
        Stiffness matrix (symmetric positive semi-definite).
    a : ndarray of shape (m,)
        Diagonal of the lumped mass matrix A.
    eigenvalues : ndarray of shape (k,)
    eigenvectors : ndarray of shape (m, k)
    residuals : ndarray of shape (k,), optional

    Returns
    -------
    residuals : ndarray of shape (k,)
    orthonormality : float
        :func:`a_orthonormality_error`.
    ok : bool
        Whether every check passed.
    """
    if residuals is None:
        residuals = residual_norms(W, a, eigenvalues, eigenvectors)
    orthonormality = a_orthonormality_error(a, eigenvectors)
    ok = bool(
        np.all(np.isfinite(eigenvalues))
        and np.all(np.isfinite(residuals))
        and residuals.max(initial=0.0) <= RESIDUAL_TOL
        and orthonormality <= ORTHONORMALITY_TOL
    )
    return residuals, orthonormality, ok


def rayleigh_ritz(W, a, eigenvectors) -> tuple[np.ndarray, np.ndarray]:
    """Rayleigh-Ritz of the pencil on ``span(Phi)`` in the A inner product.

    A-orthonormalizes the basis by Cholesky QR (``Phi^T A Phi = R^T R``,
    ``Q = Phi R^{-1}``) and diagonalizes ``Q^T W Q``. It repairs the loss of
    A-orthonormality inside (near-)degenerate clusters and never increases the
    residuals of a subspace that contains the eigenvectors.

    Parameters
    ----------
    W : scipy.sparse matrix of shape (m, m)
        Stiffness matrix (symmetric positive semi-definite).
    a : ndarray of shape (m,)
        Diagonal of the lumped mass matrix A.
    eigenvectors : ndarray of shape (m, k)
        Basis of the subspace (full column rank in the A inner product).

    Returns
    -------
    eigenvalues : ndarray of shape (k,)
        Ritz values, ascending.
    eigenvectors : ndarray of shape (m, k)
        A-orthonormal Ritz vectors.
    """
    gram = _a_gram(a, eigenvectors)
    R = sla.cholesky((gram + gram.T) / 2.0)
    Q = sla.solve_triangular(R, eigenvectors.T, trans="T").T
    H = Q.T @ (W @ Q)
    values, S = sla.eigh((H + H.T) / 2.0)
    return values, Q @ S


def fix_signs(eigenvectors: np.ndarray) -> np.ndarray:
    """Flip each column so that its entry of largest magnitude is positive.

    Ties (within a relative 1e-3) go to the lowest vertex index, so the choice
    does not depend on round-off between symmetric vertices.

    Parameters
    ----------
    eigenvectors : ndarray of shape (m, k)

    Returns
    -------
    ndarray of shape (m, k)
        A new array: ``eigenvectors * s`` with ``s_l = sign(phi_l(j_l))`` at the
        vertex ``j_l`` of largest ``|phi_l|``.
    """
    return eigenvectors * _sign_flips(eigenvectors)


def _sign_flips(eigenvectors: np.ndarray) -> np.ndarray:
    """The (k,) signs of :func:`fix_signs`, computed a block of columns at a time."""
    signs = np.ones(eigenvectors.shape[1])
    for start in range(0, eigenvectors.shape[1], _CHECK_BLOCK):
        columns = eigenvectors[:, start:start + _CHECK_BLOCK]
        magnitude = np.abs(columns)
        near_max = magnitude >= (1.0 - 1e-3) * magnitude.max(axis=0, keepdims=True)
        pivot = np.argmax(near_max, axis=0)
        block_signs = np.sign(columns[pivot, np.arange(columns.shape[1])])
        signs[start:start + columns.shape[1]] = np.where(block_signs == 0, 1.0, block_signs)
    return signs


# --------------------------------------------------------------------------- eigen-iterations


def _shift(a: np.ndarray) -> float:
    """``sigma = -0.01 / area``: far below lambda_2 = O(1/area), and K is well conditioned."""
    return -1e-2 / float(a.sum())


def _start_vectors(n: int, width: int) -> np.ndarray:
    return np.random.default_rng(_SEED).standard_normal((n, width))


def dense_eigenpairs(W, a, k):
    """All-at-once dense solve ``scipy.linalg.eigh(W, diag(a))`` for small meshes."""
    values, vectors = sla.eigh(W.toarray(), np.diag(a), subset_by_index=[0, k - 1])
    return values, vectors


def arpack_eigenpairs(W, a, k, factor, *, ncv=None, tol=0.0):
    """ARPACK Lanczos on ``C = A^{1/2} K^{-1} A^{1/2}`` (standard mode, largest mu)."""
    n = W.shape[0]
    sigma = _shift(a)
    sqrt_a = np.sqrt(a)

    def apply_c(x):
        return sqrt_a * factor.solve(sqrt_a * np.ravel(x))

    operator = spla.LinearOperator((n, n), matvec=apply_c, dtype=np.float64)
    mu, psi = spla.eigsh(
        operator, k=k, which="LA", v0=_start_vectors(n, 1)[:, 0], ncv=ncv, tol=tol
    )
    return sigma + 1.0 / mu, psi / sqrt_a[:, None]


class _ShiftInvertOperator:
    """``C = A^{1/2} K^{-1} A^{1/2}`` applied to blocks of row vectors, counting the vectors solved.

    Blocks are ``(r, n)`` C-contiguous arrays, one vector per row, so that
    every projection on the basis is a row-major matrix product. The result is
    written into a buffer owned by the operator and reused by the next call, as
    are the ``(n, r)`` arrays the factorization solves in; with ``scratch``, one
    more ``(r, n)`` buffer for the caller's temporaries. Reusing them matters:
    fresh block-sized arrays at every step cost page faults, a third of the
    run time on a million vertices.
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
        np.multiply(Xt.T, self._sqrt_a[:, None], out=B)
        Y = self._factor.solve(B, out=X)
        np.multiply(Y.T, self._sqrt_a, out=Yt)
        return Yt


def block_krylov_eigenpairs(W, a, k, factor, *, block=6, basis=None, tol=1e-8, max_restarts=200,
                            return_residuals=False):
    """Thick-restart block Krylov (block Lanczos with full reorthogonalization) on ``C``.

    The constant function is an exact eigenvector (``W 1 = 0``, ``lambda_1 =
    0``), so it is *deflated*: ``psi_1 = A^{1/2} 1 / sqrt(area)`` is returned as
    the first pair and the iteration runs in its orthogonal complement. This
    removes the huge ``mu_1 = -1/sigma`` from the Krylov space, whose round-off
    would otherwise pollute the small eigenvalues.

    The basis ``Q`` grows by blocks, ``P_{i+1} R_i = C P_i - Q Q^T C P_i`` (two
    passes of block Gram-Schmidt, then a Cholesky QR), so that
    ``C Q_j = Q_j H_j + P R E^T`` with ``H_j = Q_j^T C Q_j`` read off the
    orthogonalization coefficients; ``C`` is applied to ``block`` vectors at once
    (one multi-right-hand-side solve). After each block, Rayleigh-Ritz on ``H_j`` gives Ritz pairs
    ``(mu_i, Q_j s_i)`` whose residuals in ``C`` are ``||R E^T s_i||`` at no
    cost; once these are small, the original-pencil residuals
    (:func:`residual_norms`) are computed and the iteration stops when all are
    ``<= tol``. When the basis holds ``basis`` vectors it restarts from the best
    ``k - 1 + block`` Ritz vectors and the pending block (Krylov-Schur). A random
    start block of ``block`` vectors captures degenerate eigenspaces of
    multiplicity up to ``block``, where single-vector Lanczos relies on round-off.
    The basis is stored as the rows of a C-contiguous ``(basis + block, n)``
    array ``Q^T``: the projections ``Q^T Y`` and updates ``Y - Q c`` are then
    products of row-major matrices, the fastest layout for BLAS here.

    Returns ``(eigenvalues, eigenvectors)`` in the pencil's terms,
    ``lambda = sigma + 1/mu`` and ``phi = A^{-1/2} psi``, and with
    ``return_residuals`` also their :func:`residual_norms`.
    """
    n = W.shape[0]
    sigma = _shift(a)
    sqrt_a = np.sqrt(a)
    constant = sqrt_a / np.linalg.norm(sqrt_a)  # psi_1, the deflated null vector
    if k == 1:
        values, vectors = np.zeros(1), (constant / sqrt_a)[:, None]
        residuals = residual_norms(W, a, values, vectors)
        return (values, vectors, residuals) if return_residuals else (values, vectors)
    wanted = k - 1
    block = max(1, min(block, (n - k) // 4))
    keep = wanted + block
    basis = min(basis or 2 * wanted + 5 * block, n - block - 1)
    apply_c = _ShiftInvertOperator(factor, a)
    Qt = np.zeros((basis + block, n))  # rows: the orthonormal basis vectors
    ritz = np.empty((keep, n))  # rows: the Ritz vectors, formed near convergence and at restarts
    H = np.zeros((basis + block, basis + block))
    _orthonormal_rows(_deflate(_start_vectors(n, block).T.copy(), constant), out=Qt[:block])
    # Qt[:done] has its image under C in H, Qt[done:filled] is pending; C Qt[done:filled]
    # couples with Qt[previous:] only
    previous, done, filled = 0, 0, block
    typical_norm = np.sqrt(np.sum(a * a) / np.sum(a))  # ||A^{1/2} psi|| of a smooth unit psi
    # on the predicted residuals (within about 1 % of the exact ones); tightened if optimistic
    threshold = 0.9 * tol
    skip = 0
    for _ in range(max_restarts):
        while True:
            previous, (done, filled) = done, _expand(Qt, H, previous, done, filled, apply_c,
                                                     constant)
            if done < keep and filled <= basis:
                continue
            if skip > 0 and filled <= basis:
                skip -= 1
                continue
            theta, S = sla.eigh(H[:done, :done], driver="evd")
            theta, S = theta[::-1], S[:, ::-1]
            coupling = H[done:filled, :done] @ S[:, :keep]  # P^T C (Q s_i): Ritz residuals in C
            predicted = _predicted_residuals(W, a, Qt[done:filled], coupling[:, :wanted],
                                             theta[:wanted], typical_norm).max()
            skip = _blocks_to_skip(predicted / threshold)
            formed = predicted <= threshold
            if formed:
                np.matmul(S[:, :keep].T, Qt[:done], out=ritz)
                values = np.concatenate([[0.0], sigma + 1.0 / theta[:wanted]])
                vectors = _pencil_vectors(constant, ritz[:wanted], sqrt_a)
                residuals = residual_norms(W, a, values, vectors)
                residual = residuals.max()
                if residual <= tol:
                    return (values, vectors, residuals) if return_residuals else (values, vectors)
                threshold = min(0.9 * tol * predicted / residual, 0.5 * threshold)
            if filled > basis:
                break
        if not formed:
            np.matmul(S[:, :keep].T, Qt[:done], out=ritz)
        width = filled - done
        Qt[keep:keep + width] = Qt[done:filled]
        Qt[:keep] = ritz
        H[:] = 0.0
        H[:keep, :keep] = np.diag(theta[:keep])
        H[keep:keep + width, :keep] = coupling
        H[:keep, keep:keep + width] = coupling.T
        previous, done, filled = 0, keep, keep + width
    raise RuntimeError(f"block Krylov did not converge in {max_restarts} restarts "
                       f"({apply_c.n_solves} solves)")


def _predicted_residuals(W, a, pending, coupling, mu, typical_norm):
    """Pencil residuals of the Ritz pairs, predicted from the Krylov relation; shape (wanted,).

    For a Ritz pair ``(mu_i, psi_i)`` of ``C``, ``C psi_i - mu_i psi_i = P c_i``
    with ``P`` the pending block (rows ``pending``) and ``c_i`` its column of
    ``coupling``. With ``phi_i = A^{-1/2} psi_i`` and ``lambda_i = sigma +
    1/mu_i`` this is ``W phi_i - lambda_i A phi_i = -K A^{-1/2} P c_i / mu_i``,
    so with ``Z = K A^{-1/2} P`` (one sparse product with ``block`` vectors)
    ``||W phi_i - lambda_i A phi_i|| = sqrt(c_i^T Z^T Z c_i) / mu_i``. ``||A
    phi_i||`` is taken as that of a smooth unit ``psi``, ``sqrt(sum a^2 / sum
    a)``. This only decides when to form the Ritz vectors; their residuals are
    then computed exactly.
    """
    sigma = _shift(a)
    X = np.ascontiguousarray(pending.T) / np.sqrt(a)[:, None]
    Z = W @ X
    Z -= sigma * (a[:, None] * X)
    gram = Z.T @ Z
    squares = np.einsum("ji,jk,ki->i", coupling, gram, coupling)
    values = sigma + 1.0 / mu
    return np.sqrt(np.maximum(squares, 0.0)) / (mu * (1.0 + np.abs(values)) * typical_norm)


def _blocks_to_skip(ratio):
    """Rayleigh-Ritz checks that cannot succeed, from ``ratio`` = predicted residual / threshold.

    The predicted residual falls by less than a factor 10 per block (3-6 on
    meshes), so with ``ratio >= 10^(s + 2)`` the next ``s`` checks (at most 3)
    would fail: skipping them changes neither the basis nor the result.
    """
    if not ratio > 1e3:
        return 0
    return int(min(3, np.floor(np.log10(ratio)) - 2))


def _pencil_vectors(constant, ritz_rows, sqrt_a):
    """``Phi = A^{-1/2} [psi_1, Psi]`` as an (n, k) C-contiguous array from Ritz rows ``Psi^T``."""
    vectors = np.empty((constant.shape[0], ritz_rows.shape[0] + 1))
    vectors[:, 0] = constant / sqrt_a
    np.divide(ritz_rows.T, sqrt_a[:, None], out=vectors[:, 1:])
    return vectors


def _deflate(Yt, constant, scratch=None):
    """Remove the component along the unit vector ``constant`` from each row, in place
    (``scratch``: an array of ``Yt``'s shape for the temporary)."""
    Yt -= np.outer(Yt @ constant, constant, out=scratch)
    return Yt


def _orthonormal_rows(Yt, out):
    """``Y = P R`` by Cholesky QR for the rows ``Y^T``: writes ``P^T`` into ``out``
    (an array of ``Yt``'s shape) and returns ``R``.

    Householder QR is used if ``Y^T Y`` is numerically singular.
    """
    try:
        R = sla.cholesky(Yt @ Yt.T)
        singular = np.abs(np.diag(R)).min() <= 1e-6 * np.abs(np.diag(R)).max()
    except np.linalg.LinAlgError:
        singular = True
    if singular:
        P, R = np.linalg.qr(Yt.T)
        out[...] = P.T
    else:
        np.matmul(sla.solve_triangular(R, np.eye(R.shape[0])).T, Yt, out=out)
    return R


def _expand(Qt, H, previous, done, filled, apply_c, constant):
    """Apply ``C`` to the pending block ``Qt[done:filled]``, orthogonalize, append the next block.

    In exact arithmetic ``C P_i`` is orthogonal to every basis vector but those
    from ``previous`` on (the previous block, or all kept Ritz vectors right
    after a restart), so the Gram-Schmidt pass runs over those only. The
    overlaps with the whole basis are then measured, and a second pass over it
    removes them when round-off has made them exceed ``1e-12`` of the block's
    norm (a sampled form of partial reorthogonalization: the loss of
    orthogonality grows slowly, block by block).
    """
    width = filled - done
    scratch = apply_c.buffers(width)[3]
    Yt = _deflate(apply_c(Qt[done:filled]), constant, scratch)
    local = Qt[previous:filled]
    coefficients = np.zeros((filled, width))
    coefficients[previous:] = (Yt @ local.T).T
    Yt -= np.matmul(coefficients[previous:].T, local, out=scratch)
    _deflate(Yt, constant, scratch)
    basis = Qt[:filled]
    correction = (Yt @ basis.T).T
    if np.abs(correction).max() > _REORTHOGONALIZE * np.linalg.norm(Yt, axis=1).min():
        Yt -= np.matmul(correction.T, basis, out=scratch)
        coefficients += correction
    H[:filled, done:filled] = coefficients
    H[done:filled, :filled] = coefficients.T
    R = _orthonormal_rows(Yt, out=Qt[filled:filled + width])
    H[filled:filled + width, done:filled] = R
    H[done:filled, filled:filled + width] = R.T
    return filled, filled + width


@dataclass(frozen=True)
class EigenResult:
    """Verified eigenpairs and how they were obtained.

    Attributes
    ----------
    eigenvalues : ndarray of shape (k,)
    eigenvectors : ndarray of shape (m, k)
    residuals : ndarray of shape (k,)
        ``||W phi - lambda A phi|| / ((1 + lambda) ||A phi||)``.
    orthonormality_error : float
        ``max |Phi^T A Phi - I|``.
    method : str
        E.g. ``"cholespy+block"``, ``"superlu+arpack"`` or ``"dense"``.
    """

    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    residuals: np.ndarray
    orthonormality_error: float
    method: str


def _attempts(solver: str, k: int):
    """(backend, method, options) in the order they are tried."""
    backends = _backend_order(solver)
    first = backends[0]
    yield first, "block", {}
    yield first, "arpack", {}
    for backend in backends:
        yield backend, "arpack", {"ncv": min(4 * k + 20, 10 * k)}


def _run(method, W, a, k, factor, options):
    """``(eigenvalues, eigenvectors, residuals or None)`` of one eigen-iteration."""
    if method == "block":
        return block_krylov_eigenpairs(W, a, k, factor, return_residuals=True, **options)
    if method == "arpack":
        return (*arpack_eigenpairs(W, a, k, factor, **options), None)
    raise ValueError(f"unknown eigen-iteration {method!r}")


def _finish(W, a, values, vectors, residuals=None):
    """Sort ascending, re-orthonormalize if needed, verify."""
    order = np.argsort(values, kind="stable")
    if np.any(order != np.arange(order.shape[0])):  # a reordering copies the (m, k) vectors
        values, vectors = values[order], vectors[:, order]
        if residuals is not None:
            residuals = residuals[order]
    residuals, orthonormality, ok = verify_eigenpairs(W, a, values, vectors, residuals)
    if not ok and np.all(np.isfinite(vectors)) and residuals.max() <= RESIDUAL_TOL * 1e-2:
        values, vectors = rayleigh_ritz(W, a, vectors)
        residuals, orthonormality, ok = verify_eigenpairs(W, a, values, vectors)
    return values, vectors, residuals, orthonormality, ok


def solve_eigenpairs(W, a, k: int, *, solver: str = "auto", name: str = "mesh") -> EigenResult:
    """The ``k`` smallest verified eigenpairs of ``W phi = lambda A phi``.

    Parameters
    ----------
    W : sparse matrix of shape (m, m)
        Symmetric positive semi-definite stiffness matrix.
    a : ndarray of shape (m,)
        Positive diagonal of the mass matrix.
    k : int
        Number of eigenpairs, ``1 <= k <= m``.
    solver : {"auto", "cholespy", "superlu"}
        Factorization backend tried first; the others serve as fallbacks.
    name : str
        Mesh name for error messages.

    Returns
    -------
    EigenResult
        Eigenvalues ascending (round-off negatives clipped to 0), A-orthonormal
        eigenvectors with a deterministic sign (:func:`fix_signs`).

    Raises
    ------
    ValueError
        If ``k`` is out of range or the mass matrix is not positive.
    RuntimeError
        If no method produces pairs that pass :func:`verify_eigenpairs`.
    """
    with _small_pages():
        return _solve(W, a, k, solver, name)


def _solve(W, a, k, solver, name):
    W = sp.csr_matrix(W, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    n = W.shape[0]
    if not 1 <= k <= n:
        raise ValueError(f"{name}: n_eigs={k} must be between 1 and the {n} mesh vertices")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name}: the mass matrix has {int(np.sum(~(a > 0)))} non-positive "
                         "vertex areas (isolated or degenerate vertices)")
    failures = []
    if n <= DENSE_MAX_VERTICES or k >= n - 1:
        values, vectors = dense_eigenpairs(W, a, k)
        return _result(W, a, values, vectors, "dense", name, failures)
    K = (W - _shift(a) * sp.diags(a)).tocsr()
    factors = {}
    for backend, method, options in _attempts(solver, k):
        try:
            if backend not in factors:
                factors[backend] = _BACKENDS[backend](K)
            values, vectors, residuals = _run(method, W, a, k, factors[backend], options)
        except (RuntimeError, ValueError, np.linalg.LinAlgError, spla.ArpackError) as exc:
            failures.append(f"{backend}+{method}: {type(exc).__name__}: {exc}")
            continue
        values, vectors, residuals, orthonormality, ok = _finish(W, a, values, vectors,
                                                                 residuals)
        if ok:
            return _package(values, vectors, residuals, orthonormality, f"{backend}+{method}")
        failures.append(
            f"{backend}+{method}: max residual {np.nanmax(residuals):.2e}, "
            f"A-orthonormality error {orthonormality:.2e}"
        )
    raise RuntimeError(
        f"{name}: no eigensolver produced verified eigenpairs ({'; '.join(failures)})"
    )


def _result(W, a, values, vectors, method, name, failures):
    values, vectors, residuals, orthonormality, ok = _finish(W, a, values, vectors)
    if not ok:
        raise RuntimeError(f"{name}: {method} eigenpairs failed verification: max residual "
                           f"{np.nanmax(residuals):.2e}, A-orthonormality {orthonormality:.2e}")
    return _package(values, vectors, residuals, orthonormality, method)


def _package(values, vectors, residuals, orthonormality, method):
    """The result, signs fixed in place: ``vectors`` is the solver's own array."""
    vectors *= _sign_flips(vectors)
    vectors.flags.writeable = False  # owned and frozen: Spectrum takes it without a copy
    return EigenResult(np.clip(values, 0.0, None), vectors, residuals, orthonormality, method)
