"""Similarity alignment: Procrustes (Umeyama), iterative closest points with scale, starts.

A similarity ``x -> s R x + t`` (``s > 0``, ``R`` a proper rotation) maps the template onto
a subject. :func:`~sklearn_gsgw.procrustes.similarity_procrustes` solves it for paired
points in closed form;
:func:`similarity_icp_many` alternates it with symmetric closest-point pairing (each
template sample to its nearest subject vertex and each subject sample to its nearest
transformed template sample, so that the scale cannot shrink into a part of the subject),
from several starts at once; :func:`align` runs it from several starting rotations and
keeps the best fits; :func:`similarity_icp_plane_many` converges a fit point-to-plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ..mesh.geometry import principal_axes
from ..procrustes import Similarity

__all__ = ["align", "similarity_icp_many", "similarity_icp_plane", "similarity_icp_plane_many"]


@dataclass(frozen=True)
class Fit:
    """A converged alignment and its residual: the RMS of the symmetric closest-point
    distances, in subject units."""

    transform: Similarity
    residual: float


def _moved_and_pulled(source, target, s, R, t):
    """The source moved by each of k similarities ``(s, R, t)`` (k, n, 3), and the target
    pulled back by their inverses (k, m, 3)."""
    moved = s[:, None, None] * (source @ R.transpose(0, 2, 1)) + t[:, None, :]
    pulled = ((target[None] - t[:, None, :]) @ R) / s[:, None, None]
    return moved, pulled


def _procrustes_stack(X, Y, w, scaling: bool):
    """:func:`~sklearn_gsgw.procrustes.similarity_procrustes` of k pairs of point sets at
    once: X, Y (k, p, 3), the same weights w (p,) summing to one. Returns the scales (k,),
    rotations (k, 3, 3) and translations (k, 3)."""
    mx, my = w @ X, w @ Y
    covariance = ((Y * w[None, :, None]).transpose(0, 2, 1) @ X
                  - my[:, :, None] * mx[:, None, :])
    U, S, Vt = np.linalg.svd(covariance)
    d = np.sign(np.linalg.det(U @ Vt))
    d[d == 0] = 1.0
    U[:, :, 2] *= d[:, None]
    S[:, 2] *= d
    R = U @ Vt
    spread = np.sum(X * X, axis=2) @ w - np.sum(mx * mx, axis=1)
    s = np.where(spread > 0, S.sum(axis=1) / np.where(spread > 0, spread, 1.0), 1.0)
    if not scaling:
        s = np.ones(len(X))
    return s, R, my - s[:, None] * (R @ mx[:, :, None])[..., 0]


def similarity_icp_many(source: np.ndarray, source_weights: np.ndarray, target: np.ndarray,
                        target_weights: np.ndarray, starts, *, trees, max_iter: int = 50,
                        tol: float = 1e-5, scaling: bool = True) -> list[Fit]:
    """Symmetric, area-weighted point-to-point ICP with scale from each of ``starts``, all
    advanced together.

    Each iteration pairs every transformed ``source`` point with its nearest ``target``
    point (weight: the source point's area) and every ``target`` point with its nearest
    transformed ``source`` point (weight: the target point's area), and solves
    :func:`~sklearn_gsgw.procrustes.similarity_procrustes` on all pairs. Each side's
    weights sum to one, so both directions count equally whatever the resolutions, and
    the objective is

    ``E = (sum_i a_i d(T x_i, Y)^2 + sum_j b_j d(y_j, T X)^2) / 2``;

    the residual is ``sqrt(E)`` in target units. Both KD-trees stay fixed: the backward
    pairs are found by mapping the targets into the source frame with ``T^-1`` (distances
    there times the scale are the distances in the target frame). The points of all the
    starts still running are paired in one KD-tree query per direction and their
    Procrustes problems solved as one stack of 3 x 3 SVDs; a start stops when its residual
    changes by less than ``tol`` relative, or after ``max_iter`` iterations.

    Parameters
    ----------
    source : ndarray of shape (k, 3)
        Template points; ``source_weights`` (k,) their areas.
    target : ndarray of shape (l, 3)
        Subject points; ``target_weights`` (l,) their areas.
    starts : sequence of Similarity
    trees : (cKDTree, cKDTree)
        The KD-trees of ``source`` and ``target``.
    scaling : bool, default=True
        False: each update is a rigid motion (scale 1).

    Returns
    -------
    list of Fit
        One per start, in the order of ``starts``.
    """
    source_tree, target_tree = trees
    a = source_weights / source_weights.sum()
    b = target_weights / target_weights.sum()
    weights = 0.5 * np.concatenate([a, b])
    scale = np.array([start.scale for start in starts], dtype=np.float64)
    rotation = np.stack([start.rotation for start in starts]).astype(np.float64)
    translation = np.stack([start.translation for start in starts]).astype(np.float64)
    previous, residual = np.full(len(starts), np.inf), np.full(len(starts), np.inf)
    running = np.arange(len(starts))
    n, m = len(source), len(target)
    for _ in range(max_iter):
        s, R, t = scale[running], rotation[running], translation[running]
        moved, pulled = _moved_and_pulled(source, target, s, R, t)
        forward_d, forward = target_tree.query(moved.reshape(-1, 3))
        backward_d, backward = source_tree.query(pulled.reshape(-1, 3))
        forward_d, forward = forward_d.reshape(-1, n), forward.reshape(-1, n)
        backward_d, backward = backward_d.reshape(-1, m), backward.reshape(-1, m)
        now = np.sqrt(0.5 * (forward_d**2 @ a + s**2 * (backward_d**2 @ b)))
        residual[running] = now
        moving = np.abs(previous[running] - now) > tol * now
        previous[running] = now
        running, forward, backward = running[moving], forward[moving], backward[moving]
        if not len(running):
            break
        k = len(running)
        X = np.concatenate([np.broadcast_to(source, (k, n, 3)), source[backward]], axis=1)
        Y = np.concatenate([target[forward], np.broadcast_to(target, (k, m, 3))], axis=1)
        scale[running], rotation[running], translation[running] = _procrustes_stack(
            X, Y, weights, scaling)
    return [Fit(Similarity(float(scale[k]), rotation[k], translation[k]), float(residual[k]))
            for k in range(len(starts))]


def _steps(P, Q, N, w):
    """The small similarities ``(omega, dt, ds)`` (k, 7) minimising ``sum_i w_i ((p_i + omega
    x p_i + dt + ds p_i - q_i) . n_i)^2`` for each of k point sets P, Q, N (k, p, 3): one
    Gauss-Newton step of point-to-plane alignment each."""
    J = np.concatenate([np.cross(P, N), N, np.sum(P * N, axis=2, keepdims=True)], axis=2)
    r = np.sum((Q - P) * N, axis=2)
    JW = (J * w[None, :, None]).transpose(0, 2, 1)
    H = JW @ J
    H += 1e-12 * np.trace(H, axis1=1, axis2=2)[:, None, None] * np.eye(7)
    return np.linalg.solve(H, JW @ r[..., None])[..., 0]


def _not_a_cycle(seen: dict, iteration: int, forward: np.ndarray,
                 backward: np.ndarray) -> bool:
    """False when these pairs were those of an iteration before the previous one: the
    steps go round a cycle of nearest-neighbour switches. ``seen`` maps the pairs met so
    far to their last iteration."""
    key = hash((forward.tobytes(), backward.tobytes()))
    last = seen.get(key)
    seen[key] = iteration
    return last is None or last == iteration - 1


def similarity_icp_plane(source, source_normals, source_weights, target, target_normals,
                         target_weights, start: Similarity, *, trees, max_iter: int = 30,
                         tol: float = 1e-4, rtol: float = 0.0) -> Fit:
    """Symmetric, area-weighted point-to-plane ICP with scale, from ``start``.

    Minimises ``(sum_i a_i ((T x_i - y_(i)) . n_(i))^2 + sum_j b_j ((y_j - T x_(j)) .
    n'_(j))^2) / 2`` over similarities ``T`` (``n`` the target normals at the nearest
    target points, ``n'`` the transformed source normals at the nearest source points) by
    Gauss-Newton steps on ``(omega, dt, ds)``; it converges in a few iterations where
    point-to-point ICP crawls along a flat valley. The steps are taken in coordinates
    centred on the target and divided by its RMS radius, so they do not depend on the
    units. Stops when the step (rotation in radians, translation and scale relative to the
    size) is below ``tol``: once the nearest neighbours stop changing the steps fall
    quadratically, and while they switch back and forth the steps stay near the spacing
    of the samples, which ``tol = 1e-4`` of the radius is below. The residual returned
    is the point-to-point one of :func:`similarity_icp_many` at the result.
    """
    return similarity_icp_plane_many(source, source_normals, source_weights, target,
                                     target_normals, target_weights, [start], trees=trees,
                                     max_iter=max_iter, tol=tol, rtol=rtol)[0]


def similarity_icp_plane_many(source, source_normals, source_weights, target,
                              target_normals, target_weights, starts, *, trees,
                              max_iter: int = 30, tol: float = 1e-4,
                              rtol: float = 0.0) -> list[Fit]:
    """:func:`similarity_icp_plane` from each of ``starts``, all advanced together (one
    KD-tree query per direction per iteration for all the starts still running, one
    stack of 7 x 7 solves).

    A start stops, at the pose whose residual was just measured, when its next step would
    be below ``tol``, when its residual changed by at most ``rtol`` relative, when its
    pairs are those of an iteration before the previous one (a cycle), or after
    ``max_iter`` steps. Returns one Fit per start, in their order.
    """
    source_tree, target_tree = trees
    a = source_weights / source_weights.sum()
    b = target_weights / target_weights.sum()
    w = 0.5 * np.concatenate([a, b])
    centre = b @ target
    size = float(np.sqrt(b @ np.sum((target - centre) ** 2, axis=1)))
    scale = np.array([start.scale for start in starts], dtype=np.float64)
    rotation = np.stack([start.rotation for start in starts]).astype(np.float64)
    translation = np.stack([start.translation for start in starts]).astype(np.float64)
    residual, previous = np.full(len(starts), np.nan), np.full(len(starts), np.inf)
    running, n, m = np.arange(len(starts)), len(source), len(target)
    seen = [{} for _ in starts]
    moved_last = np.zeros(len(starts), dtype=bool)
    for iteration in range(max_iter):
        s, R, t = scale[running], rotation[running], translation[running]
        moved, pulled = _moved_and_pulled(source, target, s, R, t)
        forward_d, forward = target_tree.query(moved.reshape(-1, 3))
        backward_d, backward = source_tree.query(pulled.reshape(-1, 3))
        forward, backward = forward.reshape(-1, n), backward.reshape(-1, m)
        now = np.sqrt(0.5 * (forward_d.reshape(-1, n) ** 2 @ a
                             + s**2 * (backward_d.reshape(-1, m) ** 2 @ b)))
        residual[running] = now
        go = np.abs(previous[running] - now) > rtol * now
        previous[running] = now
        # the same pairs as at an earlier iteration: the steps would go round a cycle
        go &= np.array([_not_a_cycle(seen[k], iteration, f, g)
                        for k, f, g in zip(running, forward, backward, strict=True)])
        if not go.any():
            break
        running, forward, backward = running[go], forward[go], backward[go]
        s, R, t, moved = s[go], R[go], t[go], moved[go]
        rows = np.arange(len(running))[:, None]
        P = (np.concatenate([moved, moved[rows, backward]], axis=1) - centre) / size
        Q = (np.concatenate([target[forward], np.broadcast_to(target, (len(running), m, 3))],
                            axis=1) - centre) / size
        N = np.concatenate([target_normals[forward],
                            source_normals[backward] @ R.transpose(0, 2, 1)], axis=1)
        step = _steps(P, Q, N, w)
        # each step p -> centre + (1 + ds) D (p - centre) + size dt, composed with T
        delta, grow = Rotation.from_rotvec(step[:, :3]).as_matrix(), 1.0 + step[:, 6]
        scale[running] = s * grow
        rotation[running] = delta @ R
        translation[running] = (centre + grow[:, None] * (delta @ (t - centre)[:, :, None])[..., 0]
                                + size * step[:, 3:6])
        small = np.abs(step).max(axis=1) < tol
        moved_last[running[small]] = True
        running = running[~small]
        if not len(running):
            break
    else:
        moved_last[running] = True
    fits = [Fit(Similarity(float(scale[k]), rotation[k], translation[k]), float(residual[k]))
            for k in range(len(starts))]
    last = np.flatnonzero(moved_last)  # a step taken since the residual was measured
    if len(last):
        final = similarity_icp_many(source, source_weights, target, target_weights,
                                    [fits[k].transform for k in last], trees=trees,
                                    max_iter=1)
        for k, fit in zip(last, final, strict=True):
            fits[k] = Fit(fits[k].transform, fit.residual)
    return fits


def frame_starts(angle: float) -> list[np.ndarray]:
    """The identity and rotations by +-``angle`` degrees about the x, y and z axes."""
    starts = [np.eye(3)]
    for axis in np.eye(3):
        for sign in (1.0, -1.0):
            starts.append(Rotation.from_rotvec(np.radians(sign * angle) * axis).as_matrix())
    return starts


def axes_starts(source: np.ndarray, target: np.ndarray) -> list[np.ndarray]:
    """The four proper rotations taking the principal axes of ``source`` onto those of
    ``target`` (the sign choices of the axes with determinant +1)."""
    A, B = principal_axes(source), principal_axes(target)
    signs = [(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)]
    return [(B * np.asarray(s, dtype=np.float64)) @ A.T for s in signs]


def flip_starts(fit: Fit, source: np.ndarray) -> list[np.ndarray]:
    """The fitted rotation composed with the half turns about the source's principal axes:
    the poses a near-symmetric bone can be mistaken for."""
    axes = principal_axes(source)
    return [fit.transform.rotation @ Rotation.from_rotvec(np.pi * axes[:, k]).as_matrix()
            for k in range(3)]


def start_transform(rotation, source, source_weights, target, target_weights,
                    scale: float) -> Similarity:
    """The similarity with the given rotation and scale that maps the weighted source
    centroid onto the weighted target centroid."""
    source_centre = source_weights @ source / source_weights.sum()
    target_centre = target_weights @ target / target_weights.sum()
    return Similarity(scale, rotation, target_centre - scale * rotation @ source_centre)


def align(source, source_weights, target, target_weights, rotations, scale, *,
          scaling=True, max_iter=50, tol=1e-5, trees=None) -> list[Fit]:
    """:func:`similarity_icp_many` from each starting rotation (centroids matched, the given
    scale); the fits sorted by residual."""
    trees = (cKDTree(source), cKDTree(target)) if trees is None else trees
    starts = [start_transform(R, source, source_weights, target, target_weights, scale)
              for R in rotations]
    fits = similarity_icp_many(source, source_weights, target, target_weights, starts,
                               trees=trees, max_iter=max_iter, tol=tol, scaling=scaling)
    return sorted(fits, key=lambda fit: fit.residual)
