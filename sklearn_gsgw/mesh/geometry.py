"""Surface geometry of a triangle mesh: areas, enclosed volume, normals, principal axes,
the mirror image.

The functions take the arrays of a mesh, vertices ``V`` of shape (m, 3) and triangles
``F`` of shape (n, 3) (vertex indices), and compute in the caller's units; the mesh
checks (:func:`~sklearn_gsgw.mesh.check_mesh`) come first, these do not validate. For a
triangle ``(v0, v1, v2)`` the cross product ``c = (v1 - v0) x (v2 - v0)`` has length
twice its area and points along its orientation (outwards for a closed mesh of positive
signed volume); a vertex normal sums the ``c`` of its triangles (area weighted).
:func:`mirror_mesh` turns a left bone into a right one.
"""

from __future__ import annotations

import numpy as np

from .._trimesh import TriMesh
from ..io import as_mesh

__all__ = ["face_areas", "face_normals", "mirror_mesh", "principal_axes", "signed_volume",
           "vertex_areas", "vertex_normals"]


def _doubled_area_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``c = (v1 - v0) x (v2 - v0)`` of every triangle, shape (n, 3)."""
    return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Triangle areas ``|(v1 - v0) x (v2 - v0)| / 2``.

    Parameters
    ----------
    V : ndarray of shape (m, 3)
    F : ndarray of shape (n, 3)

    Returns
    -------
    ndarray of shape (n,)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_gsgw.mesh.geometry import face_areas
    >>> V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0], [0, 0, 1]])
    >>> face_areas(V, np.array([[0, 1, 2], [0, 1, 3]]))
    array([3., 1.])
    """
    return 0.5 * np.linalg.norm(_doubled_area_normals(V, F), axis=1)


def vertex_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Barycentric vertex areas: each vertex a third of the area of each of its triangles.

    ``a_i = sum_f area_f / 3`` over the triangles ``f`` of vertex ``i``; the areas sum to
    the surface area, and a vertex in no triangle has area 0.

    Parameters
    ----------
    V : ndarray of shape (m, 3)
    F : ndarray of shape (n, 3)

    Returns
    -------
    ndarray of shape (m,)

    Examples
    --------
    Two triangles of area 3 and 1 sharing the edge (0, 1):

    >>> import numpy as np
    >>> from sklearn_gsgw.mesh.geometry import vertex_areas
    >>> V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0], [0, 0, 1], [5, 5, 5]])
    >>> a = vertex_areas(V, np.array([[0, 1, 2], [0, 1, 3]]))
    >>> np.round(a * 3, 12)
    array([4., 4., 3., 1., 0.])
    """
    share = np.repeat(face_areas(V, F) / 3.0, 3)
    return np.bincount(F.ravel(), weights=share, minlength=len(V))


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """``sum_f det[v0, v1, v2] / 6`` over the triangles: the enclosed volume of a closed
    mesh, positive when its triangles face outwards, negative when they face inwards.

    Parameters
    ----------
    V : ndarray of shape (m, 3)
    F : ndarray of shape (n, 3)

    Returns
    -------
    float

    See Also
    --------
    sklearn_gsgw.mesh.enclosed_volume : The volume of a checked closed mesh (its absolute
        value, refused for an open or inconsistently oriented mesh).

    Examples
    --------
    The unit tetrahedron, faces outwards, then reversed:

    >>> import numpy as np
    >>> from sklearn_gsgw.mesh.geometry import signed_volume
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> round(signed_volume(V, F) * 6, 12), round(signed_volume(V, F[:, ::-1]) * 6, 12)
    (1.0, -1.0)
    """
    v1, v2, v3 = (V[F[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", v1, np.cross(v2, v3)).sum() / 6.0)


def face_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit triangle normals ``c / |c|``, pointing outwards.

    Outwards means along the triangles' orientation for a mesh of positive
    :func:`signed_volume`; for a mesh of negative volume (triangles facing inwards) the
    normals are negated. A triangle of zero area has the normal 0.

    Parameters
    ----------
    V : ndarray of shape (m, 3)
    F : ndarray of shape (n, 3)

    Returns
    -------
    ndarray of shape (n, 3)

    Examples
    --------
    The normals of the unit tetrahedron point away from it, whichever way its triangles
    are given:

    >>> import numpy as np
    >>> from sklearn_gsgw.mesh.geometry import face_normals
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> face_normals(V, F)[:3]
    array([[ 0.,  0., -1.],
           [ 0., -1.,  0.],
           [-1.,  0.,  0.]])
    >>> bool(np.array_equal(face_normals(V, F[:, ::-1]), face_normals(V, F)))
    True
    """
    n = _doubled_area_normals(V, F)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return -n if signed_volume(V, F) < 0 else n


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals, pointing outwards.

    ``n_i = sum_f c_f / |sum_f c_f|`` over the triangles ``f`` of vertex ``i`` (each
    triangle's unit normal weighted by its area; computed here, as libigl's
    ``per_vertex_normals`` weights the triangles equally in 2.5 and by area later),
    negated for a mesh of negative :func:`signed_volume` as in :func:`face_normals`. A
    vertex in no triangle has the normal 0.

    Parameters
    ----------
    V : ndarray of shape (m, 3)
    F : ndarray of shape (n, 3)

    Returns
    -------
    ndarray of shape (m, 3)

    Examples
    --------
    On a sphere the vertex normals are close to the radial directions:

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.mesh.geometry import vertex_normals
    >>> sphere = make_icosphere(3)
    >>> V, F = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    >>> N = vertex_normals(V, F)
    >>> N.shape
    (642, 3)
    >>> radial = V / np.linalg.norm(V, axis=1, keepdims=True)
    >>> bool(np.einsum("ij,ij->i", N, radial).min() > 0.999)
    True
    >>> bool(np.allclose(vertex_normals(V, F[:, ::-1]), N, rtol=0, atol=1e-15))
    True
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    c = _doubled_area_normals(V, F)
    sums = np.column_stack([np.bincount(F.ravel(), weights=np.repeat(c[:, k], 3),
                                        minlength=len(V)) for k in range(3)])
    lengths = np.linalg.norm(sums, axis=1, keepdims=True)
    normals = np.divide(sums, lengths, out=np.zeros_like(sums), where=lengths > 0)
    return -normals if signed_volume(V, F) < 0 else normals


def principal_axes(points: np.ndarray) -> np.ndarray:
    """The principal axes of a point set: a proper rotation whose columns are the
    eigenvectors of the scatter matrix ``sum_i (p_i - p) (p_i - p)^T`` (``p`` the mean
    point), the largest variance first.

    The sign of each axis is that of :func:`numpy.linalg.eigh`, with the last one
    negated where needed for a determinant of +1. The principal frame of the points is
    ``(points - points.mean(axis=0)) @ principal_axes(points)``.

    Parameters
    ----------
    points : ndarray of shape (m, 3)

    Returns
    -------
    ndarray of shape (3, 3)

    Examples
    --------
    Points spread most along y, then z, then x:

    >>> import numpy as np
    >>> from sklearn_gsgw.mesh.geometry import principal_axes
    >>> points = np.random.default_rng(0).normal(size=(500, 3)) * [1.0, 5.0, 2.0]
    >>> axes = principal_axes(points)
    >>> np.round(np.abs(axes), 1)
    array([[0., 0., 1.],
           [1., 0., 0.],
           [0., 1., 0.]])
    >>> round(float(np.linalg.det(axes)), 12)
    1.0
    """
    centred = points - points.mean(axis=0)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    axes = vectors[:, ::-1]
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    return axes


def mirror_mesh(mesh, *, axis: int = 0, name: str | None = None) -> TriMesh:
    """The mirror image of a mesh: coordinate ``axis`` negated, faces reversed.

    A left bone mirrored this way (``x -> -x`` by default) is a right bone: reversing the
    vertex order of every triangle keeps the normals pointing outwards, so the mirrored
    mesh has the same (positive) enclosed volume.

    Parameters
    ----------
    mesh : TriMesh or anything :func:`~sklearn_gsgw.io.as_mesh` accepts
    axis : {0, 1, 2}, default=0
        The coordinate negated (0 = x).
    name : str, optional
        Name of the result; ``"<name> (mirrored)"`` by default.

    Returns
    -------
    TriMesh
        Vertices ``(m, 3)`` in the same order as the input's (vertex ``i`` is the mirror of
        input vertex ``i``), faces ``(n, 3)`` with the columns reversed.

    See Also
    --------
    sklearn_gsgw.correspondence.BoneCorrespondence : Flags a left bone given as a right one
        (``qc_["orientation_ok"]``).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> from sklearn_gsgw.mesh import enclosed_volume, mirror_mesh
    >>> cohort = make_carpal_cohort(n_female=1, n_male=0, n_vertices=102, bones=["lun"])
    >>> left = cohort[cohort.side == "L"].mesh.iloc[0]
    >>> right = mirror_mesh(left)
    >>> right
    TriMesh(name='90001_lun_L (mirrored)', n_vertices=102, n_faces=200)

    x is negated, y and z are kept, and every triangle is reversed:

    >>> V, W = np.asarray(left.vertices), np.asarray(right.vertices)
    >>> bool(np.array_equal(W[:, 0], -V[:, 0]) and np.array_equal(W[:, 1:], V[:, 1:]))
    True
    >>> bool(np.array_equal(right.faces, np.asarray(left.faces)[:, ::-1]))
    True

    so the normals still point outwards: the enclosed volume stays the same, and positive:

    >>> volumes = [enclosed_volume(m.vertices, m.faces) for m in (left, right)]
    >>> bool(volumes[0] > 0 and np.isclose(volumes[0], volumes[1]))
    True

    Mirroring twice gives the mesh back; ``axis`` negates another coordinate:

    >>> twice = mirror_mesh(right, name=left.name)
    >>> bool(np.array_equal(twice.vertices, left.vertices)
    ...      and np.array_equal(twice.faces, left.faces))
    True
    >>> bool(np.array_equal(mirror_mesh(left, axis=2).vertices[:, 2], -V[:, 2]))
    True
    """
    if axis not in (0, 1, 2) or isinstance(axis, bool):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
    mesh = as_mesh(mesh)
    vertices = np.array(mesh.vertices)
    vertices[:, axis] *= -1.0
    faces = np.array(mesh.faces)[:, ::-1]
    return TriMesh(vertices, faces, name if name is not None else f"{mesh.name} (mirrored)")
