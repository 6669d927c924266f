"""A vertex-wise map on a surface: the field and the region checked, the outline of the
region and its share of the area, for the static figures
(:mod:`~sklearn_gsgw.study.map_figures`), the interactive view
(:mod:`~sklearn_gsgw.study.map_view`) and the report (:mod:`~sklearn_gsgw.study.report_maps`).

A map is a field with one finite value per vertex (an effect in mm): a vertex without a
value cannot be coloured, so a NaN or infinite value is refused, by the figure and by the
view alike, rather than drawn as something it is not. The significant region is a set of
vertices; its outline runs, in each triangle with vertices inside and outside, between
the midpoints of the two edges it cuts, and its share of the surface counts each vertex
with its barycentric area (:func:`~sklearn_gsgw.mesh.geometry.vertex_areas`).
"""

from __future__ import annotations

import numpy as np

from ..mesh.geometry import vertex_areas

__all__ = ["area_share", "outline", "outline_xyz", "vertex_field", "vertex_region"]


def vertex_field(values, n_vertices: int, name: str) -> np.ndarray:
    """The field as float64 of shape (n_vertices,), every value finite.

    Raises
    ------
    ValueError
        ``"<name> must have shape (m,)..."`` or ``"<name> has k NaN or infinite values..."``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_gsgw.study.map_surface import vertex_field
    >>> vertex_field([0.5, -1, 2], 3, "effect")
    array([ 0.5, -1. ,  2. ])
    >>> vertex_field([0.5, np.nan, 2], 3, "effect")
    Traceback (most recent call last):
    ...
    ValueError: effect has 1 NaN or infinite values: give a finite value at every vertex
    """
    values = np.asarray(values, dtype=np.float64)
    if values.shape != (n_vertices,):
        raise ValueError(f"{name} must have shape ({n_vertices},), got {values.shape}")
    if not np.isfinite(values).all():
        raise ValueError(f"{name} has {np.count_nonzero(~np.isfinite(values))} NaN or "
                         f"infinite values: give a finite value at every vertex")
    return values


def vertex_region(significant, n_vertices: int, name: str) -> np.ndarray | None:
    """The region as bool of shape (n_vertices,), or None when ``significant`` is None.

    Raises
    ------
    ValueError
        ``"<name> must have shape (m,)..."``.
    """
    if significant is None:
        return None
    inside = np.asarray(significant, dtype=bool)
    if inside.shape != (n_vertices,):
        raise ValueError(f"{name} must have shape ({n_vertices},), got {inside.shape}")
    return inside


def outline(V: np.ndarray, F: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The boundary of the vertex set ``inside``: in each triangle with vertices on both
    sides, the segment between the midpoints of its two cut edges.

    Parameters
    ----------
    V : ndarray of shape (m, 3)
    F : ndarray of shape (f, 3)
    inside : ndarray of bool, shape (m,)

    Returns
    -------
    segments : ndarray of shape (k, 2, 3)
        In the order of the triangles, each from the cut edge met first in the order
        (0, 1), (1, 2), (2, 0) of its corners.
    faces : ndarray of shape (k,)
        The triangle of each segment.

    Examples
    --------
    One triangle of two, the vertex 0 inside:

    >>> import numpy as np
    >>> from sklearn_gsgw.study.map_surface import outline
    >>> V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0], [2, 2, 0]])
    >>> segments, faces = outline(V, np.array([[0, 1, 2], [1, 3, 2]]),
    ...                           np.array([True, False, False, False]))
    >>> segments, faces
    (array([[[1., 0., 0.],
            [0., 1., 0.]]]), array([0]))
    """
    flags = inside[F]
    mixed = np.flatnonzero(flags.any(axis=1) & ~flags.all(axis=1))
    cut = flags[mixed] != np.roll(flags[mixed], -1, axis=1)  # edge k: vertex k to k + 1
    ends = (V[F[mixed]] + V[np.roll(F[mixed], -1, axis=1)]) / 2  # (k, 3, 3) edge midpoints
    return ends[cut].reshape(-1, 2, 3), mixed


def outline_xyz(V: np.ndarray, F: np.ndarray, inside: np.ndarray) -> list[list]:
    """The :func:`outline` as three lists x, y, z (a line trace's coordinates): each
    segment's two ends followed by None, which breaks the line."""
    segments, _ = outline(V, F, inside)
    return [[value for start, end in axis.tolist() for value in (start, end, None)]
            for axis in segments.transpose(2, 0, 1)]


def area_share(V: np.ndarray, F: np.ndarray, inside: np.ndarray) -> float:
    """The share of the surface area held by the vertices ``inside``: ``sum_(i inside)
    a_i / sum_i a_i`` with ``a`` the barycentric vertex areas (a vertex a third of the
    area of each of its triangles).

    Examples
    --------
    A square of two triangles; vertex 0 is in one of them, vertex 1 in both:

    >>> import numpy as np
    >>> from sklearn_gsgw.study.map_surface import area_share
    >>> V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0], [2, 2, 0]])
    >>> F = np.array([[0, 1, 2], [1, 3, 2]])
    >>> round(area_share(V, F, np.array([True, False, False, False])), 12)
    0.166666666667
    >>> round(area_share(V, F, np.array([False, True, False, False])), 12)
    0.333333333333
    """
    areas = vertex_areas(V, F)
    return float(areas[inside].sum() / areas.sum())
