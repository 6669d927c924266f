"""Meshes with one known defect, for the checks of the mesh functions and of the spectrum."""

from __future__ import annotations

import numpy as np

from sklearn_gsgw.datasets import make_carpal_cohort, make_icosphere


def defective_icosphere(kind):
    """``(vertices, faces)`` of the 162-vertex icosphere with one defect of ``kind``: a
    "duplicate triangle", an "unreferenced vertex" (the last one), a "duplicate vertex"
    (vertex 0 split in two), a "non-manifold edge" (a fin) or a "non-manifold vertex" (two
    spheres sharing vertex 0)."""
    ico = make_icosphere(2)
    V, F = ico.vertices, ico.faces
    if kind == "duplicate triangle":
        return V, np.vstack([F, F[:1]])
    if kind == "unreferenced vertex":  # the last vertex: libigl's mass matrix stops before it
        return np.vstack([V, [[9.0, 9.0, 9.0]]]), F
    if kind == "duplicate vertex":  # vertex 0 split in two: a seam, both copies in use
        fan = np.flatnonzero((F == 0).any(axis=1))[:2]
        F = F.copy()
        F[fan] = np.where(F[fan] == 0, len(V), F[fan])
        return np.vstack([V, V[:1]]), F
    if kind == "non-manifold edge":  # a fin on the first triangle's first edge
        return np.vstack([V, [[2.0, 2.0, 2.0]]]), np.vstack([F, [[F[0, 0], F[0, 1], len(V)]]])
    if kind == "non-manifold vertex":  # two spheres sharing vertex 0 (a bowtie)
        other = 2 * V[0] - V[1:]  # the point reflection through vertex 0
        return np.vstack([V, other]), np.vstack([F, np.where(F == 0, 0, F + len(V) - 1)])
    raise AssertionError(kind)


def ellipsoid_bone():
    """An icosphere stretched to semi-axes 12, 7, 5 along x, y, z: vertices, faces and a
    field running from -1 to 1 along x."""
    sphere = make_icosphere(3)
    V = np.asarray(sphere.vertices) * [12.0, 7.0, 5.0]
    return V, np.asarray(sphere.faces), V[:, 0] / 12.0


def turned_capitate():
    """A synthetic right capitate (not convex: a head, a neck and a base), turned and moved
    out of its principal frame: vertices and faces."""
    table = make_carpal_cohort(n_female=1, n_male=1, n_vertices=502, bones=["cap"])
    mesh = table[table["side"] == "R"].mesh.iloc[0]
    turn = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    return np.asarray(mesh.vertices) @ turn.T + [40.0, -7.0, 3.0], np.asarray(mesh.faces)


def outward_face_normals(V, F):
    """Unit normals (f, 3) of the triangles, turned outwards (positive signed volume)."""
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    volume = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum()
    return n if volume > 0 else -n
