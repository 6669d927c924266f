"""One template-to-subject correspondence: multi-start similarity ICP, refinement, projection.

The steps, for a template ``T`` (m vertices) and a subject surface ``S``:

1. *Coarse starts* on area-weighted vertex samples of both surfaces (``COARSE_SAMPLES``):
   the common frame (the identity rotation, the centroids matched, the scale ``sqrt(area_S
   / area_T)``) and its rotations by ``+-start_angle`` about the three axes; with
   ``init="auto"`` also the four principal-axes alignments. Every start is screened by
   ``SCREEN_ITERATIONS`` point-to-point similarity ICP iterations, all starts at once
   (:func:`~sklearn_gsgw.correspondence.rigid.similarity_icp_many`); the best start of
   the common frame and the best of the principal axes are then converged by
   point-to-plane Gauss-Newton steps
   (:func:`~sklearn_gsgw.correspondence.rigid.similarity_icp_plane_many`).
2. *Polish*: the fit, run to convergence by point-to-plane steps on denser samples
   (``FINE_SAMPLES``); the result does not depend on where in its basin the search
   started, so a rotated subject gets the same correspondence. The common frame's fit is
   used unless the principal axes' coarse fit is the better one, in another pose: then
   both are polished, and the principal axes' is used when its polished residual is
   below ``AXES_ADVANTAGE`` times the common frame's (meshes given in different frames).
3. *Alternative poses*: the half turns about the template's principal axes composed with
   the fit, screened the same way; the best of them that is another pose, converged,
   gives the ambiguity ``residual / residual_alternative``.
4. *Orientation*: the mirror image ``x -> -x`` of the subject fitted from the common
   frame (the identity and the two turns about x). ``mirrored`` is reported on the scale
   of the pose used, as ``residual * mirror_frame / own_frame`` (the two common-frame
   fits compared), and only when the mirror fits at least about as well
   (``MIRROR_MATCH``) as the pose used, else infinite: a bone given in another frame
   fits neither way in the common frame, and is not taken for a mirrored one.
5. *Refinement* (optional): the smooth deformation of
   :mod:`~sklearn_gsgw.correspondence.nonrigid`.
6. *Projection*: each template vertex, transformed (and deformed), is moved to its closest
   point on the subject surface (``igl.point_mesh_squared_distance``).

:func:`refit` maps a second template in the same pose (the mean shape placed on the
medoid) from an earlier fit: steps 2, 5 and 6 only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from ..mesh.geometry import vertex_areas, vertex_normals
from . import rigid
from ._geometry import closest_points

#: Samples per surface for screening the starts, for the coarse fits, and for the polish.
SCREEN_SAMPLES = 150
COARSE_SAMPLES = 300
FINE_SAMPLES = 1000
#: Point-to-point iterations that screen every start; then the point-to-plane iterations
#: that converge the best of them on the coarse samples: at most COARSE_ITERATIONS, until
#: the step is below COARSE_TOL or the residual changes by less than COARSE_RTOL.
SCREEN_ITERATIONS = 3
COARSE_ITERATIONS = 10
COARSE_TOL = 1e-3
COARSE_RTOL = 1e-3
#: The polish stops when its step (radians, and fractions of the subject's RMS radius) is
#: below this.
POLISH_TOL = 1e-3
#: The principal axes' polished fit replaces the common frame's when its residual is below
#: this fraction of it.
AXES_ADVANTAGE = 0.8
#: Two fits whose rotations differ by less than this (degrees) are the same pose.
SAME_POSE_DEGREES = 10.0
#: The mirrored subject's common-frame fit is compared with the subject's own only when it
#: is at most this times the residual of the pose used.
MIRROR_MATCH = 1.1


@dataclass(frozen=True)
class Surface:
    """A surface prepared for matching: vertices (m, 3), faces, vertex areas, and the
    indices of its screening, coarse and fine vertex samples (seeded, so the same mesh
    always gives the same samples)."""

    vertices: np.ndarray
    faces: np.ndarray
    areas: np.ndarray
    normals: np.ndarray
    coarse: np.ndarray
    fine: np.ndarray
    screen: np.ndarray

    @classmethod
    def of(cls, vertices, faces, seed: int = 0) -> Surface:
        V = np.ascontiguousarray(vertices, dtype=np.float64)
        F = np.ascontiguousarray(faces, dtype=np.int64)
        rng = np.random.default_rng(seed)
        return cls(V, F, vertex_areas(V, F), vertex_normals(V, F),
                   _sample(rng, len(V), COARSE_SAMPLES), _sample(rng, len(V), FINE_SAMPLES),
                   _sample(rng, len(V), SCREEN_SAMPLES))

    @property
    def area(self) -> float:
        return float(self.areas.sum())

    def points(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        """Vertices and areas of the ``"screen"``, ``"coarse"`` or ``"fine"`` samples."""
        index = getattr(self, which)
        return self.vertices[index], self.areas[index]

    @cached_property
    def trees(self) -> _Trees:
        """The KD-tree of each sample set, built when first asked for."""
        return _Trees(self)

    def mirrored(self) -> Surface:
        flip = np.array([-1.0, 1.0, 1.0])
        return Surface(self.vertices * flip, self.faces[:, ::-1], self.areas,
                       self.normals * flip, self.coarse, self.fine, self.screen)


class _Trees(dict):
    """``trees[which]``: the KD-tree of the surface's ``which`` samples, built once."""

    def __init__(self, surface: Surface):
        super().__init__()
        self._surface = surface

    def __missing__(self, which: str) -> cKDTree:
        tree = self[which] = cKDTree(self._surface.points(which)[0])
        return tree

    def __reduce__(self):  # pickled empty: the trees are rebuilt where they are used
        return (_Trees, (self._surface,))


def _sample(rng, n: int, k: int) -> np.ndarray:
    return np.arange(n) if n <= k else np.sort(rng.choice(n, k, replace=False))


@dataclass(frozen=True)
class PairFit:
    """The outcome of :func:`register` for one subject.

    ``points`` (m, 3): the subject-surface point of each template vertex, in the subject's
    coordinates; ``transform``: the similarity template -> subject. ``coarse_residual``,
    ``alternative`` and ``mirrored`` are coarse-sample residuals (RMS symmetric
    closest-point distances, subject units) of the chosen pose, of the best other pose
    (NaN when none was found) and of the mirrored subject (see step 4; NaN when not
    checked); ``frame`` is "common" or "principal-axes".
    """

    points: np.ndarray
    transform: rigid.Similarity
    coarse_residual: float
    alternative: float
    mirrored: float
    frame: str


def _screen(template: Surface, subject: Surface, rotations) -> list[rigid.Fit]:
    """``SCREEN_ITERATIONS`` point-to-point iterations on the screening samples from each
    starting rotation (centroids matched, the scale ``sqrt(area_S / area_T)``), all
    starts at once; the fits in the order of ``rotations``."""
    scale = np.sqrt(subject.area / template.area)
    (X, a), (Y, b) = template.points("screen"), subject.points("screen")
    starts = [rigid.start_transform(R, X, a, Y, b, scale) for R in rotations]
    return rigid.similarity_icp_many(X, a, Y, b, starts, max_iter=SCREEN_ITERATIONS,
                                     trees=(template.trees["screen"],
                                            subject.trees["screen"]))


def _converge(template: Surface, subject: Surface, fits) -> list[rigid.Fit]:
    """The ``fits`` converged by point-to-plane steps on the coarse samples."""
    (X, a), (Y, b) = template.points("coarse"), subject.points("coarse")
    return rigid.similarity_icp_plane_many(
        X, template.normals[template.coarse], a, Y, subject.normals[subject.coarse], b,
        [fit.transform for fit in fits], trees=(template.trees["coarse"],
                                                subject.trees["coarse"]),
        max_iter=COARSE_ITERATIONS, tol=COARSE_TOL, rtol=COARSE_RTOL)


def _best(fits, avoid: rigid.Fit | None = None) -> rigid.Fit | None:
    """The fit with the smallest residual, among those of another pose than ``avoid``."""
    if avoid is not None:
        fits = [fit for fit in fits
                if fit.transform.angle_to(avoid.transform) > SAME_POSE_DEGREES]
    return min(fits, key=lambda fit: fit.residual) if fits else None


def _search(template: Surface, subject: Surface, init: str, start_angle: float):
    """The best coarse fit from the common frame and, with ``init="auto"``, the best from
    the principal axes (else None).

    All the starts are screened together; the best of the common frame's and the best
    of the principal axes' are converged."""
    rotations = rigid.frame_starts(start_angle)
    n_frame = len(rotations)
    if init == "auto":
        rotations += rigid.axes_starts(template.points("coarse")[0],
                                       subject.points("coarse")[0])
    screened = _screen(template, subject, rotations)
    chosen = [_best(screened[:n_frame])] + ([_best(screened[n_frame:])] if init == "auto"
                                            else [])
    frame, *axes = _converge(template, subject, chosen)
    return frame, (axes[0] if axes else None)


def _choose(template: Surface, subject: Surface, frame: rigid.Fit, axes: rigid.Fit | None,
            polished: bool):
    """The coarse fit used, its polished fit (the coarse one for a first pass, without
    ``polished``) and the frame's name.

    The common frame's fit is used unless the principal axes' coarse fit is the better
    one, in another pose; then both are polished, and the principal axes' is used when
    its polished residual is below ``AXES_ADVANTAGE`` times the common frame's."""
    if (axes is None or axes.residual >= frame.residual
            or axes.transform.angle_to(frame.transform) <= SAME_POSE_DEGREES):
        return frame, polish(template, subject, frame.transform) if polished else frame, \
            "common"
    best = polish(template, subject, frame.transform)
    other = polish(template, subject, axes.transform)
    if other.residual < AXES_ADVANTAGE * best.residual:
        return axes, other, "principal-axes"
    return frame, best, "common"


def polish(template: Surface, subject: Surface, start: rigid.Similarity) -> rigid.Fit:
    """The similarity from ``start`` converged by point-to-plane steps on the fine
    samples."""
    trees = (template.trees["fine"], subject.trees["fine"])
    (X, a), (Y, b) = template.points("fine"), subject.points("fine")
    NX, NY = template.normals[template.fine], subject.normals[subject.fine]
    return rigid.similarity_icp_plane(X, NX, a, Y, NY, b, start, trees=trees, tol=POLISH_TOL)


def _alternative(template: Surface, subject: Surface, best: rigid.Fit) -> float:
    """Coarse residual of the best other pose reached from the half-turn flips of
    ``best``, NaN if every flip returns to the pose of ``best``."""
    rotations = rigid.flip_starts(best, template.points("coarse")[0])
    other = _best(_screen(template, subject, rotations), avoid=best)
    if other is None:
        return np.nan
    other = _converge(template, subject, [other])[0]
    return (np.nan if other.transform.angle_to(best.transform) <= SAME_POSE_DEGREES
            else other.residual)


def _mirrored(template: Surface, subject: Surface, start_angle: float, in_frame: rigid.Fit,
              used: rigid.Fit) -> float:
    """The mirrored subject's common-frame residual on the scale of the pose used (step 4
    of the module docstring), or infinite when it does not fit about as well."""
    image = subject.mirrored()
    screened = _screen(template, image, rigid.frame_starts(start_angle)[:3])
    mirrored = _converge(template, image, [_best(screened)])[0].residual
    # the mirror counts as clearly better in the common frame only when it also fits
    # as well as the best proper pose found anywhere (not a frame mismatch)
    if mirrored <= MIRROR_MATCH * used.residual:
        return mirrored * used.residual / in_frame.residual
    return np.inf


def project(template: Surface, subject: Surface, transform: rigid.Similarity,
            deformation=None) -> np.ndarray:
    """Each template vertex, moved by ``transform`` (and deformed), on its closest point
    of the subject surface, shape (m, 3)."""
    X = transform.apply(template.vertices)
    if deformation is not None:
        X = deformation.deform(X, subject.vertices, subject.faces)
    return closest_points(X, subject.vertices, subject.faces)[2]


def register(template: Surface, subject: Surface, *, init: str = "auto",
             start_angle: float = 40.0, deformation=None, check_orientation: bool = True,
             polished: bool = True) -> PairFit:
    """The correspondence of every template vertex on the subject surface (see the module
    docstring for the steps; without ``polished``, step 2 is left out: the pose of a
    first pass that :func:`refit` polishes)."""
    in_frame, axes = _search(template, subject, init, start_angle)
    used, best, frame = _choose(template, subject, in_frame, axes, polished)
    alternative = _alternative(template, subject, best)
    mirrored = (_mirrored(template, subject, start_angle, in_frame, used)
                if check_orientation else np.nan)
    points = project(template, subject, best.transform, deformation)
    return PairFit(points, best.transform, used.residual, alternative, mirrored, frame)


def refit(template: Surface, subject: Surface, earlier: PairFit, start: rigid.Similarity, *,
          deformation=None) -> PairFit:
    """The correspondence of a template in the same pose as the one of ``earlier`` (e.g.
    the mean shape placed on the medoid): the polish from ``start`` (the pose of
    ``earlier`` composed with the map of this template onto the earlier one) and the
    projection; the pose checks (``coarse_residual``, ``alternative``, ``mirrored``,
    ``frame``) are those of ``earlier``."""
    best = polish(template, subject, start)
    points = project(template, subject, best.transform, deformation)
    return dataclasses.replace(earlier, points=points, transform=best.transform)
