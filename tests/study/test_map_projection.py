"""The views of a surface (sklearn_gsgw.study.map_projection): the principal frame, the
six default views, the cameras against matplotlib's, the outline of a vertex set."""

from __future__ import annotations

import numpy as np
import pytest
from mpl_toolkits.mplot3d import proj3d

from sklearn_gsgw.study.map_projection import VIEWS, _camera, principal_frame
from sklearn_gsgw.study.map_surface import outline
from sklearn_gsgw.study.plotting import _new_figure
from tests.helpers.meshes import outward_face_normals


@pytest.mark.parametrize("shape", ["ellipsoid", "capitate"])
def test_the_default_views_see_every_triangle_within_55_degrees_of_face_on(
        shape, bone, capitate):
    V, F = bone[:2] if shape == "ellipsoid" else capitate
    normals = outward_face_normals(principal_frame(V), F)
    eyes = np.array([[np.cos(np.radians(e)) * np.cos(np.radians(a)),
                      np.cos(np.radians(e)) * np.sin(np.radians(a)),
                      np.sin(np.radians(e))] for e, a, *_ in VIEWS])
    # the best view of each triangle: six views along +-x, +-y, +-z see every unit normal
    # at cos >= 1/sqrt(3) (its largest component); from one side of each axis only, the
    # triangles turned away from all three are never seen
    assert (normals @ eyes.T).max(axis=1).min() >= 1 / np.sqrt(3) - 1e-9


@pytest.mark.parametrize("view", [*VIEWS, (30.0, 40.0, 25.0, "turned"), (10.0, -70.0, "3")])
def test_views_project_as_matplotlibs_orthographic_view_init(view):
    points = np.random.default_rng(0).normal(size=(40, 3))
    ax = _new_figure(3.0, 3.0).add_subplot(projection="3d", proj_type="ortho")
    ax.view_init(*view[:-1])
    for axis in "xyz":
        getattr(ax, f"set_{axis}lim")(-4.0, 4.0)
    ax.set_box_aspect((1, 1, 1))
    reference = np.column_stack(proj3d.proj_transform(*points.T, ax.get_proj())[:2])
    screen, toward, title = _camera(view)
    ours = np.column_stack([points @ screen.T, np.ones(len(points))])
    fit = np.linalg.lstsq(ours, reference, rcond=None)[0]
    scale = fit[0, 0]
    assert scale > 0 and title == view[-1]
    np.testing.assert_allclose(fit[:2], scale * np.eye(2), atol=1e-9 * scale)  # same image
    np.testing.assert_allclose(ours @ fit, reference, atol=1e-12)
    assert toward @ screen[0] == pytest.approx(0.0, abs=1e-12)
    assert np.cross(*screen) @ toward == pytest.approx(1.0)  # right-handed: toward the eye


def test_outline_segments_cut_exactly_the_mixed_triangles(bone):
    V, F, effect = bone
    inside = effect > 0.5
    segments, faces = outline(V, F, inside)
    mixed = inside[F].any(axis=1) & ~inside[F].all(axis=1)
    assert sorted(faces) == list(np.flatnonzero(mixed))
    assert segments.shape == (mixed.sum(), 2, 3)
    for segment, f in zip(segments, faces, strict=True):  # midpoints of the two cut edges
        cut = [(F[f, k], F[f, (k + 1) % 3]) for k in range(3)
               if inside[F[f, k]] != inside[F[f, (k + 1) % 3]]]
        np.testing.assert_allclose(segment, [(V[a] + V[b]) / 2 for a, b in cut])


def test_principal_frame_puts_the_longest_axis_first(bone):
    V, _, _ = bone
    rotated = V @ np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], dtype=float).T + 4.0
    extent = np.ptp(principal_frame(rotated), axis=0)
    assert extent[0] > extent[1] > extent[2]
