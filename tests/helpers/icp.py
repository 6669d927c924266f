"""The naive reference of the vectorised ICP of sklearn_gsgw.correspondence.rigid: one
start at a time, written as plainly as the maths."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from sklearn_gsgw.correspondence.rigid import Fit
from sklearn_gsgw.procrustes import Similarity, similarity_procrustes


def similarity_icp(source: np.ndarray, source_weights: np.ndarray, target: np.ndarray,
                   target_weights: np.ndarray, start: Similarity, *, trees=None,
                   max_iter: int = 50, tol: float = 1e-5, scaling: bool = True) -> Fit:
    """Symmetric, area-weighted point-to-point ICP with scale from ``start``.

    Each iteration pairs every transformed ``source`` point with its nearest ``target``
    point (weight: the source point's area) and every ``target`` point with its nearest
    transformed ``source`` point (weight: the target point's area), and solves
    :func:`similarity_procrustes` on all pairs. Each side's weights sum to one, so both
    directions count equally whatever the resolutions, and the objective is

    ``E = (sum_i a_i d(T x_i, Y)^2 + sum_j b_j d(y_j, T X)^2) / 2``;

    the residual is ``sqrt(E)`` in target units. Both KD-trees stay fixed: the backward
    pairs are found by mapping the targets into the source frame with ``T^-1`` (distances
    there times the scale are the distances in the target frame). Stops when the residual
    changes by less than ``tol`` relative.

    Parameters
    ----------
    source : ndarray of shape (k, 3)
        Template points; ``source_weights`` (k,) their areas.
    target : ndarray of shape (l, 3)
        Subject points; ``target_weights`` (l,) their areas.
    start : Similarity
    trees : (cKDTree, cKDTree), optional
        The KD-trees of ``source`` and ``target``, when the caller has them.

    Returns
    -------
    Fit
    """
    source_tree, target_tree = trees if trees is not None else (cKDTree(source),
                                                               cKDTree(target))
    a = source_weights / source_weights.sum()
    b = target_weights / target_weights.sum()
    weights = 0.5 * np.concatenate([a, b])
    transform, previous, residual = start, np.inf, np.inf
    for _ in range(max_iter):
        forward_d, forward = target_tree.query(transform.apply(source))
        pulled = ((target - transform.translation) @ transform.rotation) / transform.scale
        backward_d, backward = source_tree.query(pulled)
        residual = float(np.sqrt(0.5 * (a @ forward_d**2
                                        + transform.scale**2 * (b @ backward_d**2))))
        if abs(previous - residual) <= tol * residual:
            break
        previous = residual
        X = np.concatenate([source, source[backward]])
        Y = np.concatenate([target[forward], target])
        transform = similarity_procrustes(X, Y, weights, scaling=scaling)
    return Fit(transform, residual)
