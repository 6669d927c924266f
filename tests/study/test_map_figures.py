"""The static figures of vertex-wise maps (sklearn_gsgw.study.map_figures)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure

from sklearn_gsgw.mesh.geometry import vertex_areas
from sklearn_gsgw.shape_model import ShapeModel
from sklearn_gsgw.study.map_figures import (
    VIEWS,
    format_significant_share,
    plot_effect_map,
    plot_effect_maps,
    plot_shape_modes,
    principal_frame,
)
from sklearn_gsgw.study.map_surface import area_share, outline
from sklearn_gsgw.study.plotting import _new_figure, figure_to_png
from tests.helpers.meshes import outward_face_normals

#: The screen axes (right, up) each default view must show, in the principal frame: +x to
#: the right in the views along the short and the middle axis, z up in those along x.
SCREENS = {"from +z (short axis)": ([1, 0, 0], [0, 1, 0]),
           "from +y (middle axis)": ([1, 0, 0], [0, 0, -1]),
           "from +x (long axis)": ([0, 1, 0], [0, 0, 1]),
           "from -z (short axis)": ([1, 0, 0], [0, -1, 0]),
           "from -y (middle axis)": ([1, 0, 0], [0, 0, 1]),
           "from -x (long axis)": ([0, -1, 0], [0, 0, 1])}


def _panels(figure):
    """The view panels (all axes but the colour bar's), with their titles."""
    return {ax.get_title(): ax for ax in figure.axes[:-1]}


def _segments(ax) -> int:
    return sum(len(c.get_segments()) for c in ax.collections if isinstance(c, LineCollection))


def test_a_small_region_at_the_minus_x_end_is_outlined_whole_in_one_view(bone):
    V, F, effect = bone
    far = np.zeros(len(V), dtype=bool)
    far[np.argsort(principal_frame(V)[:, 0])[:5]] = True  # 5 vertices at the -x end
    figure = plot_effect_map(V, F, effect, significant=far)
    n_segments = len(outline(V, F, far)[0])
    drawn = {title: _segments(ax) for title, ax in _panels(figure).items()}
    assert max(drawn.values()) == n_segments > 0  # the whole closed line in some view
    assert drawn["from -x (long axis)"] == n_segments and drawn["from +x (long axis)"] == 0
    bar = figure.axes[-1]
    assert bar.get_xlabel() == "outlined:\n<1 % of\nthe surface\n(5 vertices)"


def test_each_panel_draws_the_triangles_facing_its_view_with_x_to_the_right(capitate):
    V, F = capitate
    effect = np.linspace(-1.0, 1.0, len(V))
    figure = plot_effect_map(V, F, effect)
    P = principal_frame(V)
    normals = outward_face_normals(P, F)
    panels = _panels(figure)
    assert list(panels) == [view[-1] for view in VIEWS] == list(SCREENS)
    for title, (right, up) in SCREENS.items():
        toward = np.cross(right, up)
        facing = F[normals @ toward > 0]
        expected = (P[facing] @ np.array([right, up], dtype=float).T).mean(axis=1)
        (polygons,) = [c for c in panels[title].collections if isinstance(c, PolyCollection)]
        drawn = np.array([path.vertices[:3].mean(axis=0) for path in polygons.get_paths()])
        assert len(drawn) == len(facing)
        order = [np.lexsort(c.T) for c in (drawn, expected)]
        np.testing.assert_allclose(drawn[order[0]], expected[order[1]], atol=1e-9)


@pytest.mark.parametrize(("share", "n", "text"), [
    (0.0, 0, "0 % (0 vertices)"), (0.0, 3, "<1 % (3 vertices)"),
    (0.0021, 5, "<1 % (5 vertices)"), (0.0099, 40, "<1 % (40 vertices)"),
    (0.01, 1, "1 % (1 vertex)"), (0.2437, 250, "24 % (250 vertices)"),
    (0.989, 990, "99 % (990 vertices)"), (0.994, 1_001, ">99 % (1,001 vertices)"),
    (1.0, 2_562, "100 % (2,562 vertices)")])
def test_significant_share_says_less_than_one_percent_for_a_small_region(share, n, text):
    assert format_significant_share(share, n) == text


@pytest.mark.parametrize(("share", "n"), [(-0.1, 3), (1.5, 3), (0.2, -1), (0.2, 0)])
def test_significant_share_refuses_impossible_values(share, n):
    with pytest.raises(ValueError, match="area_share must lie in"):
        format_significant_share(share, n)


def test_effect_map_has_a_centred_colour_bar_in_mm_and_the_area_share(bone):
    V, F, effect = bone
    inside = effect > 0.5
    figure = plot_effect_map(V, F, effect, significant=inside, title="t")
    assert isinstance(figure, Figure) and len(figure.axes) == len(VIEWS) + 1
    bar = figure.axes[-1]
    assert bar.get_ylabel() == "effect (mm)"
    low, high = bar.get_ylim()
    assert low == pytest.approx(-high) and high == pytest.approx(np.abs(effect).max())
    assert figure_to_png(figure)[:8] == b"\x89PNG\r\n\x1a\n"
    areas = vertex_areas(V, F)
    share = 100 * areas[inside].sum() / areas.sum()
    assert bar.get_xlabel() == (f"outlined:\n{share:.0f} % of\nthe surface\n"
                                f"({inside.sum()} vertices)")
    assert round(share) != round(100 * np.mean(inside))  # the area, not the count


def test_the_area_share_is_a_third_of_each_triangle_per_vertex_and_turns_with_the_bone(
        capitate):
    V, F = capitate
    inside = principal_frame(V)[:, 0] > 0.3 * np.ptp(principal_frame(V)[:, 0])
    held = total = 0.0
    for a, b, c in F:  # each corner holds a third of its triangle
        third = np.linalg.norm(np.cross(V[b] - V[a], V[c] - V[a])) / 6
        held += third * np.count_nonzero(inside[[a, b, c]])
        total += 3 * third
    share = area_share(V, F, inside)
    assert 0.05 < share < 0.5 and share == pytest.approx(held / total, rel=1e-12)
    assert area_share(principal_frame(V), F, inside) == pytest.approx(share, rel=1e-12)
    # the figure (drawn in the principal frame) says what the report says (input frame)
    bar = plot_effect_map(V, F, V[:, 0], significant=inside).axes[-1]
    percent, count = format_significant_share(share, int(inside.sum())).split(" (")
    assert bar.get_xlabel() == f"outlined:\n{percent} of\nthe surface\n({count}"


def test_a_region_on_the_far_side_of_a_view_is_outlined_in_the_other_views_only(bone):
    V, F, _ = bone
    P = principal_frame(V)
    far = P[:, 2] < -0.8 * np.abs(P[:, 2]).max()  # a cap at the -z end
    drawn = {title: _segments(ax) for title, ax in
             _panels(plot_effect_map(V, F, P[:, 2], significant=far)).items()}
    assert drawn["from +z (short axis)"] == 0
    assert drawn["from -z (short axis)"] == len(outline(V, F, far)[0]) > 0


def test_the_views_of_earlier_releases_still_draw_one_row(bone):
    V, F, effect = bone
    views = ((90.0, -90.0, "along the short axis"), (0.0, -90.0, "along the middle axis"),
             (0.0, 0.0, "along the long axis"))
    figure = plot_effect_map(V, F, effect, views=views)
    panels = figure.axes[:-1]
    assert [ax.get_title() for ax in panels] == [view[-1] for view in views]
    assert len({round(ax.get_position().y0, 3) for ax in panels}) == 1


def test_several_maps_share_one_colour_range_the_largest_over_them(bone):
    V, F, _ = bone
    x = principal_frame(V)[:, 0] / 12.0
    fields = {"B - A": 0.3 * x, "C - A": 0.6 * x, "C - B": -0.45 * x}
    figure = plot_effect_maps(V, F, fields, significant=x > 0.8, title="Lunate",
                              label="normal displacement")
    blocks = figure.subfigs
    assert [[t.get_text() for t in block.texts] for block in blocks] == [[n] for n in fields]
    limit = np.abs(0.6 * x).max()
    for block, name in zip(blocks, fields, strict=True):
        bar = block.axes[-1]
        assert bar.get_ylim() == pytest.approx((-limit, limit))
        assert bar.get_ylabel() == f"normal displacement {name} (mm)"
        assert len(block.axes) == len(VIEWS) + 1
    assert figure.texts[0].get_text() == (
        f"Lunate\none colour range for the 3 maps: {-limit:.3g} to {limit:.3g} mm "
        f"(the largest |value|)")
    given = plot_effect_maps(V, F, list(fields.items()), limit=2.0)
    assert {block.axes[-1].get_ylim() for block in given.subfigs} == {(-2.0, 2.0)}
    assert "(given)" in given.texts[0].get_text()
    assert figure_to_png(figure, dpi=30)[:4] == b"\x89PNG"


def test_one_map_of_several_is_the_single_map_figure(bone):
    V, F, effect = bone
    figure = plot_effect_maps(V, F, [("M - F", effect)], title="Capitate", label="shift")
    assert not figure.subfigs and len(figure.axes) == len(VIEWS) + 1
    assert figure.axes[-1].get_ylabel() == "shift M - F (mm)"
    assert figure.texts[0].get_text() == "Capitate\nM - F"


def test_shape_modes_figure_shows_mean_and_plus_minus_two_sd(bone):
    V, F, _ = bone
    rng = np.random.default_rng(0)
    shapes = np.stack([V * (1 + 0.05 * rng.normal() * (V[:, [0]] / 12.0) ** 2)
                       + 0.01 * rng.normal(size=V.shape) for _ in range(10)])
    model = ShapeModel(n_components=3).fit(shapes)
    figure = plot_shape_modes(model, F, modes=(0, 1))
    titles = [ax.get_title() for ax in figure.axes[:-1]]
    assert len(titles) == 6 and titles[0].endswith("mean - 2 SD") and "mean + 2 SD" in titles[2]
    assert figure.axes[-1].get_ylabel() == "normal displacement from the mean (mm)"
    assert figure_to_png(figure, dpi=30)[:4] == b"\x89PNG"


BAD_ARGUMENTS = {
    "effect of one vertex too few": (lambda e: {"effect": e[:-1]},
                                     r"effect must have shape \(642,\)"),
    "a NaN effect": (lambda e: {"effect": np.where(np.arange(len(e)) == 7, np.nan, e)},
                     "effect has 1 NaN or infinite values"),
    "significant of one vertex too few": (lambda e: {"significant": (e > 0.5)[:-1]},
                                          r"significant must have shape \(642,\)"),
    "a zero colour range": (lambda e: {"limit": 0.0}, "limit must be a positive number"),
    "a colour range that is no number": (lambda e: {"limit": "wide"},
                                         "limit must be a positive number"),
    "a view without its title": (lambda e: {"views": [(0.0, 0.0)]}, "each view must be"),
}


@pytest.mark.parametrize("case", sorted(BAD_ARGUMENTS))
def test_bad_arguments_are_refused_with_what_to_give(bone, case):
    V, F, effect = bone
    change, message = BAD_ARGUMENTS[case]
    kwargs = {"effect": effect, "significant": effect > 0.5, **change(effect)}
    before, figure = effect.copy(), _new_figure(4.0, 3.0)
    with pytest.raises(ValueError, match=message):
        plot_effect_map(V, F, kwargs.pop("effect"), figure=figure, **kwargs)
    np.testing.assert_array_equal(effect, before)
    assert not figure.axes  # refused before drawing anything in the caller's figure


def test_no_maps_at_all_are_refused(bone):
    V, F, _ = bone
    with pytest.raises(ValueError, match="effects is empty"):
        plot_effect_maps(V, F, {})
