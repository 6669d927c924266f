"""The interactive view of vertex-wise maps (the static figures: tests/study)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from sklearn_gsgw.datasets import make_icosphere
from sklearn_gsgw.study.map_figures import plot_effect_map
from sklearn_gsgw.study.map_surface import outline, outline_xyz
from sklearn_gsgw.study.map_view import effect_view_html, effect_views_html


@pytest.fixture(scope="module")
def bone():
    sphere = make_icosphere(3)
    V = np.asarray(sphere.vertices) * [12.0, 7.0, 5.0]
    return V, np.asarray(sphere.faces), V[:, 0] / 12.0


def test_interactive_view_is_an_offline_plotly_fragment_or_none(bone, monkeypatch):
    pytest.importorskip("plotly")
    V, F, effect = bone
    html = effect_view_html(V, F, effect, significant=effect > 0.5, include_plotlyjs=False)
    assert '"type":"mesh3d"' in html and "<div" in html and "effect (mm)" in html
    assert "cdn.plot.ly" not in html
    inline = effect_view_html(V, F, effect)
    assert len(inline) > 1_000_000  # plotly.js inlined: the report works offline
    monkeypatch.setitem(sys.modules, "plotly", None)
    monkeypatch.setitem(sys.modules, "plotly.graph_objects", None)
    assert effect_view_html(V, F, effect) is None


def test_several_maps_share_one_view_with_a_menu(bone):
    pytest.importorskip("plotly")
    V, F, effect = bone
    views = [{"label": "Capitate (right)", "title": "cap", "vertices": V + 50.0, "faces": F,
              "effect": effect, "significant": effect > 0.5, "quantity": "M - F"},
             {"label": "Lunate (right)", "title": "lun", "vertices": V, "faces": F,
              "effect": -2 * effect}]
    html = effect_views_html(views, include_plotlyjs=False, div_id="maps")
    assert html.count('id="maps"') == 1 and html.count('"intensity":') == 2
    assert '"label":"Capitate (right)"' in html and '"label":"Lunate (right)"' in html
    assert "M - F (mm)" in html and "effect (mm)" in html
    # the first map (and its outline) shown, the second hidden until chosen in the menu
    assert '"visible":[true,true,false]' in html and '"visible":[false,false,true]' in html
    with pytest.raises(ValueError, match=r"views\[1\]: effect must have shape"):
        effect_views_html([views[0], {**views[1], "effect": effect[:5]}])


@pytest.mark.parametrize("plotly", ["installed", "missing"])
def test_a_nan_effect_is_refused_by_the_view_as_by_the_static_figure(bone, monkeypatch,
                                                                      plotly):
    """A vertex without a value cannot be coloured: both the view and the figure refuse it,
    whether plotly is installed or not."""
    if plotly == "installed":
        pytest.importorskip("plotly")
    else:
        monkeypatch.setitem(sys.modules, "plotly", None)
        monkeypatch.setitem(sys.modules, "plotly.graph_objects", None)
    V, F, effect = bone
    bad = np.where(np.arange(len(V)) == 7, np.nan, effect)
    message = "effect has 1 NaN or infinite values: give a finite value at every vertex"
    with pytest.raises(ValueError, match=f"^{message}"):
        plot_effect_map(V, F, bad)
    with pytest.raises(ValueError, match=f"^{message}"):
        effect_view_html(V, F, bad)
    views = [{"label": "a", "title": "a", "vertices": V, "faces": F, "effect": effect},
             {"label": "b", "title": "b", "vertices": V, "faces": F, "effect": bad}]
    with pytest.raises(ValueError, match=rf"^views\[1\]: {message}"):
        effect_views_html(views)
    with pytest.raises(ValueError, match=r"^significant must have shape \(642,\), got \(641,\)"):
        effect_view_html(V, F, effect, significant=(effect > 0.5)[:-1])
    with pytest.raises(ValueError, match=r"^views\[0\]: significant must have shape"):
        effect_views_html([{**views[0], "significant": (effect > 0.5)[:-1]}])


def test_the_views_outline_is_the_figures_outline_broken_after_each_segment(bone):
    V, F, effect = bone
    inside = effect > 0.5
    segments, _ = outline(V, F, inside)
    xyz = outline_xyz(V, F, inside)
    assert [len(axis) for axis in xyz] == [3 * len(segments)] * 3 and len(segments) > 0
    for axis, values in enumerate(xyz):
        assert values[2::3] == [None] * len(segments)
        np.testing.assert_array_equal(values[0::3], segments[:, 0, axis])
        np.testing.assert_array_equal(values[1::3], segments[:, 1, axis])
