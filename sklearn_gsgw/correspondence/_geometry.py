"""Surface queries of the correspondence: closest points, open edges, remeshing.

Closest points on a triangle surface come from libigl's AABB tree
(``igl.point_mesh_squared_distance``) and the remeshing from ``igl.decimate``
(shortest-edge collapses to midpoints, so the triangles stay near-equilateral), both in
the declared libigl range. Areas, normals and mirroring are the mesh layer's
(:mod:`sklearn_gsgw.mesh.geometry`).
"""

from __future__ import annotations

import igl
import numpy as np

__all__ = ["boundary_edges", "closest_points", "decimate"]


def closest_points(P: np.ndarray, V: np.ndarray, F: np.ndarray):
    """Closest points on the surface (V, F) to the query points P.

    Returns
    -------
    distances : ndarray of shape (k,)
    faces : ndarray of shape (k,)
        The triangle holding each closest point.
    points : ndarray of shape (k, 3)
    """
    sqd, faces, points = igl.point_mesh_squared_distance(
        np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(V, dtype=np.float64),
        np.ascontiguousarray(F, dtype=np.int64))
    return np.sqrt(np.maximum(np.asarray(sqd), 0.0)), np.asarray(faces), np.asarray(points)


def boundary_edges(F: np.ndarray) -> int:
    """Number of edges used by exactly one triangle (0 for a closed surface)."""
    edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    keys = edges[:, 0] * (int(F.max(initial=0)) + 1) + edges[:, 1]
    _, counts = np.unique(keys, return_counts=True)
    return int(np.count_nonzero(counts == 1))


def decimate(V: np.ndarray, F: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed mesh reduced to about ``n_vertices`` vertices, its vertices on the input.

    Shortest edges are collapsed to their midpoints (``igl.decimate``) until the closed
    genus-0 count of ``2 n_vertices - 4`` triangles is reached, then each vertex is moved
    to its closest point on the input surface (a midpoint of a curved surface lies inside
    it). A mesh with at most ``n_vertices`` vertices is returned unchanged.
    """
    if len(V) <= n_vertices:
        return V, F
    out = igl.decimate(np.asfortranarray(V, dtype=np.float64),
                       np.asfortranarray(F, dtype=np.int32), int(2 * n_vertices - 4))
    if isinstance(out[0], (bool, np.bool_)):  # libigl < 2.6 returns (success, U, G, J, I)
        out = out[1:]
    U = np.ascontiguousarray(out[0], dtype=np.float64)
    G = np.ascontiguousarray(out[1], dtype=np.int64)
    used = np.unique(G)
    remap = np.full(len(U), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    U, G = U[used], remap[G]
    return closest_points(U, V, F)[2], G
