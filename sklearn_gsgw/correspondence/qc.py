"""Quality control of one correspondence: residual, ambiguity, orientation, coverage.

All four are scale-invariant (lengths are divided by the square root of the subject's
area), so a bone in millimetres and the same bone in metres get the same numbers.

- ``residual``: ``sqrt(sum_i a_i ||T(x_i) - p_i||^2 / sum_i a_i) / sqrt(area_S)``, ``T``
  the similarity Procrustes of the template vertices ``x_i`` (areas ``a_i``) onto their
  corresponding points ``p_i``: how far the subject is from a scaled, moved copy of the
  template along the correspondence (shape difference plus map distortion).
- ``ambiguity``: the residual of the chosen pose over that of the best other pose (the
  half-turn flips about the principal axes), both on the coarse samples. Near or above 1,
  the surfaces cannot tell the poses apart and the common frame decided.
- ``orientation_ok``: False when the mirror image of the subject, fitted from the common
  frame, fits clearly better than the subject from the common frame (residual ratio below
  ``MIRROR_ADVANTAGE``) and about as well as the pose used: a left bone given as a right
  one, or the reverse. A bone nearly symmetric under a reflection fits both ways and
  passes.
- ``pose_deviation``: the angle (degrees) between the rotation of the mesh's similarity and
  the cohort's pose (:func:`cohort_pose`: the rotation shared by the most meshes of the
  fitted cohort). A mesh turned by more than ``MAX_POSE_DEVIATION`` from a cohort that
  shares a frame is a half-turned map (a near-symmetric bone, or two groups whose shapes
  differ enough for a flip to fit better) or a mesh scanned in another frame; NaN when the
  fitted cohort shares no frame.
- ``relative_scale``: the similarity's scale over the median scale of the fitted cohort;
  a mesh outside ``SCALE_RANGE`` is in other units (metres among millimetres) or another
  bone. Before any map is fitted, the same check is made on the surface areas
  (:func:`relative_sizes`: ``sqrt(area / median area)``, the length ratio that the scale
  estimates; :func:`size_outliers`): the meshes outside ``SCALE_RANGE`` are no template
  candidates (:mod:`~sklearn_gsgw.correspondence.template`), and the study leaves them out
  of its maps.
- ``coverage``: the area fraction of the template reached by the inverse map. Points of
  the subject (its vertices and triangle centroids) are mapped to their closest point on
  the template carried onto the subject; the template vertices of the triangles hit count
  as reached. A fold or a collapse of the map leaves parts of the template unreached. A
  subject much coarser than the template lowers it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from ..procrustes import similarity_procrustes
from ._geometry import closest_points

#: The mirrored subject fitting with a residual below this fraction of the subject's own
#: sets ``orientation_ok`` to False.
MIRROR_ADVANTAGE = 0.9

#: The limits of the checks: a mesh beyond one fails it (:func:`qc_failures`), and
#: ``BoneCorrespondence.fit`` names it in a warning.
MAX_RESIDUAL = 0.05
MAX_AMBIGUITY = 0.97
MIN_COVERAGE = 0.9
MAX_POSE_DEVIATION = 90.0
SCALE_RANGE = (0.5, 2.0)

#: The fitted cohort shares a frame when at least half of its meshes' rotations lie within
#: this angle (degrees) of the cohort's pose.
SHARED_FRAME_DEGREES = 45.0

QC_COLUMNS = ["mesh", "residual", "ambiguity", "orientation_ok", "coverage", "frame",
              "scale", "rotation_degrees", "pose_deviation", "relative_scale"]


def rotation_angles(rotations: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The angles (degrees) between each of ``rotations`` (k, 3, 3) and ``reference``
    (3, 3): ``arccos((trace(R_ref^T R) - 1) / 2)``."""
    cosine = (np.einsum("ij,kij->k", reference, rotations) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def cohort_pose(rotations: np.ndarray) -> np.ndarray | None:
    """The pose the fitted meshes share: among the rotations (k, 3, 3), the one with the
    most others within ``SHARED_FRAME_DEGREES``, ties to the one nearest the identity
    (the template's own frame); None when fewer than half of them are that near it (the
    meshes come in different frames)."""
    rotations = np.asarray(rotations, dtype=np.float64)
    if not len(rotations):
        return None
    near = np.stack([rotation_angles(rotations, R) <= SHARED_FRAME_DEGREES
                     for R in rotations])
    counts = near.sum(axis=1)
    from_identity = rotation_angles(rotations, np.eye(3))
    best = int(np.lexsort((from_identity, -counts))[0])
    return rotations[best].copy() if 2 * counts[best] >= len(rotations) else None


def in_cohort_pose(rotations: np.ndarray) -> np.ndarray:
    """Boolean (k,): the rotations within ``MAX_POSE_DEVIATION`` of :func:`cohort_pose`
    (all True when the meshes share no frame)."""
    rotations = np.asarray(rotations, dtype=np.float64)
    pose = cohort_pose(rotations)
    if pose is None:
        return np.ones(len(rotations), dtype=bool)
    return rotation_angles(rotations, pose) <= MAX_POSE_DEVIATION


def cohort_columns(table: pd.DataFrame, rotations: np.ndarray, reference, median_scale):
    """``table`` with ``pose_deviation`` (NaN without a ``reference`` pose) and
    ``relative_scale`` (``scale / median_scale``) filled in."""
    table = table.copy()
    table["pose_deviation"] = (rotation_angles(np.asarray(rotations), reference)
                               if reference is not None and len(table) else np.nan)
    table["relative_scale"] = table["scale"] / median_scale
    return table


def relative_sizes(areas) -> np.ndarray:
    """``sqrt(area / median area)`` of each of ``areas`` (k,): the length ratio of each mesh
    to the median one (1 for a typical mesh, 0.001 for a mesh in metres among millimetres).
    The median is over the finite positive areas; NaN where an area is not one of them."""
    areas = np.asarray(areas, dtype=np.float64)
    good = np.isfinite(areas) & (areas > 0)
    sizes = np.full(areas.shape, np.nan)
    if good.any():
        sizes[good] = np.sqrt(areas[good] / np.median(areas[good]))
    return sizes


def size_outliers(areas) -> np.ndarray:
    """Boolean (k,): :func:`relative_sizes` outside ``SCALE_RANGE`` (another unit or another
    bone; False where the size is NaN)."""
    low, high = SCALE_RANGE
    sizes = relative_sizes(areas)
    return (sizes < low) | (sizes > high)


def procrustes_residual(template_vertices, template_areas, points, subject_area) -> float:
    """The ``residual`` of the module docstring."""
    fit = similarity_procrustes(template_vertices, points, template_areas)
    squared = np.sum((fit.apply(template_vertices) - points) ** 2, axis=1)
    return float(np.sqrt(template_areas @ squared / template_areas.sum())
                 / np.sqrt(subject_area))


def coverage(points, template_faces, template_areas, subject_vertices,
             subject_faces) -> float:
    """The ``coverage`` of the module docstring."""
    centroids = subject_vertices[subject_faces].mean(axis=1)
    probes = np.concatenate([subject_vertices, centroids])
    _, hit, _ = closest_points(probes, points, template_faces)
    reached = np.zeros(len(points), dtype=bool)
    reached[template_faces[np.unique(hit)].ravel()] = True
    return float(template_areas[reached].sum() / template_areas.sum())


def qc_row(name, fit, template, subject) -> dict:
    """The QC record of one :class:`~sklearn_gsgw.correspondence.pairwise.PairFit`."""
    residual = procrustes_residual(template.vertices, template.areas, fit.points,
                                   subject.area)
    ambiguity = (fit.coarse_residual / fit.alternative if np.isfinite(fit.alternative)
                 else 0.0)
    orientation_ok = not (np.isfinite(fit.mirrored)
                          and fit.mirrored < MIRROR_ADVANTAGE * fit.coarse_residual)
    return {
        "mesh": name,
        "residual": residual,
        "ambiguity": float(ambiguity),
        "orientation_ok": bool(orientation_ok),
        "coverage": coverage(fit.points, template.faces, template.areas, subject.vertices,
                             subject.faces),
        "frame": fit.frame,
        "scale": float(fit.transform.scale),
        "rotation_degrees": float(np.degrees(
            Rotation.from_matrix(fit.transform.rotation).magnitude())),
        "pose_deviation": np.nan,
        "relative_scale": np.nan,
    }


def qc_failures(table: pd.DataFrame) -> pd.DataFrame:
    """One boolean column per check of a QC table (``residual``, ``ambiguity``,
    ``orientation``, ``coverage``, ``pose``, ``scale``), True where the mesh fails it:
    ``residual > MAX_RESIDUAL``, ``ambiguity > MAX_AMBIGUITY``, ``orientation_ok`` False,
    ``coverage < MIN_COVERAGE``, ``pose_deviation > MAX_POSE_DEVIATION``,
    ``relative_scale`` outside ``SCALE_RANGE``."""
    low, high = SCALE_RANGE
    return pd.DataFrame({"residual": table.residual > MAX_RESIDUAL,
                         "ambiguity": table.ambiguity > MAX_AMBIGUITY,
                         "orientation": ~table.orientation_ok.astype(bool),
                         "coverage": table.coverage < MIN_COVERAGE,
                         "pose": table.pose_deviation > MAX_POSE_DEVIATION,
                         "scale": (table.relative_scale < low) | (table.relative_scale > high)},
                        index=table.index)
