"""Scale-invariant geometry of the checks: triangle areas, angles, the degeneracy test and
the grouping of vertices that lie at the same point (to a tolerance relative to the
median edge length)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .._trimesh import duplicate_vertex_groups
from ._topology import connected, repeats_a_vertex

# A triangle is degenerate when twice its area is at most this fraction of its longest
# edge squared: far below any real needle triangle (a 0.7 degree angle gives ~1e-2) but
# above the round-off of the cross product of collinear or coincident float points.
DEGENERATE_RTOL = 1e-12

#: Two vertices closer than this fraction of the median edge length are the same point
#: (duplicates). A vertex that close to an edge's other end makes that edge's triangles
#: degenerate (twice the area <= 1e-12 of the longest edge squared, for triangles up to 100
#: median edges long), while a needle 1e-9 of an edge wide is still a (bad) real triangle.
DUPLICATE_RTOL = 1e-10


def coordinate_scale(vertices: np.ndarray) -> float:
    """A power of two near the largest coordinate magnitude (1 when there is none).

    Geometry is computed on ``vertices / scale``: dividing by a power of two is exact,
    so nothing changes for ordinary coordinates, while coordinates near the float
    range (1e200, 1e-300) do not overflow or underflow in products, which keeps the
    checks scale-invariant.
    """
    largest = float(np.abs(vertices).max(initial=0.0))
    if not np.isfinite(largest) or largest == 0.0:
        return 1.0
    return math.ldexp(1.0, math.frexp(largest)[1] - 1)  # largest / scale in [1, 2)


class FaceGeometry:
    """Per-triangle doubled areas, squared edge lengths and corner angles, computed once
    (on coordinates divided by :func:`coordinate_scale`; :meth:`area` scales back)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.scale = coordinate_scale(vertices)
        corners = (vertices.T / self.scale)[:, faces.T]  # (coordinate, corner, triangle)
        p0, p1, p2 = corners[:, 0], corners[:, 1], corners[:, 2]  # (3, n) each
        edges = (p2 - p1, p0 - p2, p1 - p0)  # edge opposite each corner, (3, n)
        _, e1, e2 = edges
        normal = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                  e1[0] * e2[1] - e1[1] * e2[0])  # e1 x e2, of length twice the area
        self.doubled_areas = np.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
        self.squared_lengths = np.stack([np.einsum("ij,ij->j", e, e) for e in edges], axis=1)
        self.repeated = repeats_a_vertex(faces)

    def degenerate(self) -> np.ndarray:
        """Triangles that repeat a vertex or have (numerically) zero area."""
        longest = self.squared_lengths.max(axis=1, initial=0.0)
        return self.repeated | (self.doubled_areas <= DEGENERATE_RTOL * longest)

    def min_angle_degrees(self, mask: np.ndarray) -> float:
        """Smallest corner angle (degrees) of the triangles in ``mask`` (non-degenerate
        ones, at least one); see :meth:`smallest_angle`."""
        return self.smallest_angle(mask)[0]

    def smallest_angle(self, mask: np.ndarray) -> tuple[float, int]:
        """Smallest corner angle (degrees) of the triangles in ``mask`` and the index of its
        triangle: ``atan2(|e x e'|, e . e')``.

        The dot products come from the squared edge lengths (law of cosines,
        ``e . e' = (|e|^2 + |e'|^2 - |e''|^2) / 2`` at the corner opposite ``e''``), which is
        exact enough at the smallest angle: it faces the shortest edge, so nothing cancels.
        The angle is the largest cotangent ``e . e' / |e x e'|``; one ``atan2`` is evaluated.
        ``mask`` selects at least one non-degenerate triangle.
        """
        every = bool(mask.all())  # the usual case: no copies
        squared = self.squared_lengths if every else self.squared_lengths[mask]
        dots = 0.5 * (squared.sum(axis=1, keepdims=True) - 2.0 * squared)
        doubled = self.doubled_areas if every else self.doubled_areas[mask]
        cotangents = dots / doubled[:, None]
        face, corner = np.unravel_index(np.argmax(cotangents), cotangents.shape)
        angle = float(np.degrees(np.arctan2(doubled[face], dots[face, corner])))
        return angle, int(face if every else np.flatnonzero(mask)[face])

    def area(self) -> float:
        """Total area (in the caller's units)."""
        return float(self.doubled_areas.sum() / 2.0) * self.scale * self.scale

    def median_edge_length(self) -> float:
        """Median of the 3n triangle edge lengths (in the caller's units); 0 without faces."""
        if self.squared_lengths.size == 0:
            return 0.0
        return float(np.sqrt(np.median(self.squared_lengths))) * self.scale


def duplicate_groups(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``first[i]``: the lowest index of a vertex at the same point as vertex i.

    Two vertices are at the same point when they are closer than
    ``DUPLICATE_RTOL = 1e-10`` times the median edge length of ``faces`` (Euclidean
    distance; exact duplicates included); groups are the connected components of that
    relation. The tolerance follows the mesh's scale, so a bone in metres and in
    micrometres gives the same groups. ``vertices`` must be finite.

    Returns
    -------
    ndarray of shape (m,), int64
    """
    tolerance = DUPLICATE_RTOL * FaceGeometry(vertices, faces).median_edge_length()
    if not tolerance > 0.0 or not np.isfinite(tolerance):
        return duplicate_vertex_groups(vertices)
    scale = coordinate_scale(vertices)
    points, radius = vertices / scale, tolerance / scale
    m = len(points)
    x = points[:, 0]
    order = np.argsort(x)
    close = np.diff(x[order]) <= radius  # only these can be within radius in 3D
    candidate = np.zeros(m, dtype=bool)
    candidate[order[1:][close]] = candidate[order[:-1][close]] = True
    candidates = np.flatnonzero(candidate)
    first = np.arange(m)
    if len(candidates) == 0:
        return first
    pairs = cKDTree(points[candidates]).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return first
    _, labels = connected(pairs[:, 0], pairs[:, 1], len(candidates))
    lowest = np.full(labels.max() + 1, m, dtype=np.int64)
    np.minimum.at(lowest, labels, candidates)
    first[candidates] = lowest[labels]
    return first


def min_angle_degrees(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, int]:
    """Smallest corner angle (degrees) of the triangles ``faces`` and the index of its
    triangle.

    Scale-invariant: computed by :class:`FaceGeometry` on the coordinates divided by
    :func:`coordinate_scale`, so a mesh gives the same angle (to rounding) in any unit
    whose coordinates are normal floats, 1e-300 as 1e+300. A degenerate triangle (a
    repeated vertex, or twice its area at most ``DEGENERATE_RTOL`` times its longest edge
    squared) has angle 0: the first one is returned. Non-finite coordinates give NaN.

    Parameters
    ----------
    vertices : ndarray of shape (m, 3)
    faces : ndarray of shape (n, 3), n >= 1

    Returns
    -------
    angle : float
        In ``[0, 60]`` degrees (NaN for non-finite coordinates).
    face : int
        The index of its triangle in ``faces``.
    """
    geometry = FaceGeometry(vertices, faces)
    degenerate = geometry.degenerate()
    if degenerate.any():
        return 0.0, int(np.flatnonzero(degenerate)[0])
    return geometry.smallest_angle(~degenerate)
