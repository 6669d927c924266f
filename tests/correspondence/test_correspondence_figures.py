"""The interactive view of vertex-wise maps (the static figures: tests/study)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from sklearn_gsgw.datasets import make_icosphere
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
