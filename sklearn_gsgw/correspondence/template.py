"""The template of a correspondence: a given mesh, the medoid, or the mean shape.

- A given template is used as it is: its vertices are the output's points.
- ``"medoid"``: the input mesh whose surface is closest to the others (the smallest median
  ICP residual over ``sqrt(area)`` against the other meshes, on the screening samples of
  :class:`~sklearn_gsgw.correspondence.pairwise.Surface`, among up to
  ``MEDOID_CANDIDATES`` candidates spread over the input order), remeshed to about
  ``n_vertices`` vertices. Candidates and comparisons are the meshes of typical size: a
  mesh whose length ``sqrt(area / median area)`` is outside
  :data:`~sklearn_gsgw.correspondence.qc.SCALE_RANGE`
  (:func:`~sklearn_gsgw.correspondence.qc.size_outliers`: another unit, such as metres
  among millimetres, or another bone) is neither (the residual is scale-invariant, so it
  would otherwise compete as an equal), unless no mesh is of typical size.
- ``"mean"``: the medoid refined once into the mean shape: every mesh is mapped onto the
  medoid, the corresponding points of the maps in the cohort's pose
  (:func:`~sklearn_gsgw.correspondence.qc.in_cohort_pose`: a half-turned map is left out)
  and of typical size (as for the medoid: a mesh in another unit is left out, so that the
  mean centroid size is that of the bones in one unit) are superimposed by generalized
  Procrustes analysis (with scaling), and the consensus, brought back to the medoid's
  position, orientation and mean centroid size, becomes the template (the medoid's
  triangles, the mean's vertices). It is smoother than any one bone and equally far from
  all of them, which lowers the bias of the maps.
"""

from __future__ import annotations

import numpy as np

from ..mesh import TriMesh
from ..procrustes import centroid_size, generalized_procrustes, similarity_procrustes
from . import pairwise, qc, rigid
from ._geometry import decimate

#: At most this many meshes are candidates for the medoid.
MEDOID_CANDIDATES = 8


def remeshed(mesh: TriMesh, n_vertices: int) -> TriMesh:
    """``mesh`` decimated to about ``n_vertices`` vertices (unchanged when it has fewer)."""
    V, F = decimate(np.asarray(mesh.vertices), np.asarray(mesh.faces), n_vertices)
    if len(V) == mesh.n_vertices:
        return mesh
    return TriMesh(V, F, f"{mesh.name} (remeshed to {len(V)} vertices)")


def _coarse_residual(a: pairwise.Surface, b: pairwise.Surface) -> float:
    scale = np.sqrt(b.area / a.area)
    fit = rigid.align(*a.points("screen"), *b.points("screen"), [np.eye(3)], scale,
                      trees=(a.trees["screen"], b.trees["screen"]), max_iter=10, tol=1e-3)[0]
    return fit.residual / np.sqrt(b.area)


def typical_size(surfaces: list[pairwise.Surface]) -> np.ndarray:
    """Boolean (k,): the surfaces whose size is within ``SCALE_RANGE`` of the median
    (:func:`~sklearn_gsgw.correspondence.qc.size_outliers`); all True when none is."""
    typical = ~qc.size_outliers([surface.area for surface in surfaces])
    return typical if typical.any() else np.ones(len(surfaces), dtype=bool)


def medoid_index(surfaces: list[pairwise.Surface]) -> int:
    """Position of the medoid among ``surfaces`` (see the module docstring)."""
    typical = np.flatnonzero(typical_size(surfaces))
    pool = [surfaces[i] for i in typical]
    n = len(pool)
    if n <= 2:
        return int(typical[0])
    candidates = np.unique(np.linspace(0, n - 1, min(n, MEDOID_CANDIDATES)).round()
                           ).astype(int)
    scores = [np.median([_coarse_residual(pool[c], s) for j, s in enumerate(pool)
                         if j != c]) for c in candidates]
    return int(typical[candidates[int(np.argmin(scores))]])


def mean_shape(template: TriMesh, points: np.ndarray) -> TriMesh:
    """The consensus of ``points`` (n, m, 3) on the template's triangles, in the template's
    position and orientation, at the mean centroid size of the inputs."""
    gpa = generalized_procrustes(points, scaling=True)
    size = float(np.mean(centroid_size(points)))
    V = np.asarray(template.vertices)
    place = similarity_procrustes(gpa.mean * size, V, scaling=False)
    return TriMesh(place.apply(gpa.mean * size), template.faces, "mean shape")
