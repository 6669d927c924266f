"""Interactive 3-D views of vertex-wise maps, as HTML fragments (plotly, offline).

plotly is an optional dependency (``pip install plotly``, 64 MB installed for 7.2; the
fragment inlines its 4.8 MB JavaScript bundle when asked to, so that the report opens
without a network): :func:`effect_view_html` (one map) and :func:`effect_views_html`
(several maps in one view, a menu choosing which) return None when it is not installed,
and the caller keeps its static figure.
"""

from __future__ import annotations

import numpy as np

from .map_surface import outline_xyz, vertex_field, vertex_region

__all__ = ["PLOTLY_HINT", "effect_view_html", "effect_views_html", "plotly_available"]

PLOTLY_HINT = "pip install plotly  (or: pip install 'sklearn-gsgw[maps]')"


def plotly_available() -> bool:
    """Whether plotly can be imported."""
    try:
        import plotly  # noqa: F401
    except ImportError:
        return False
    return True


def _traces(go, V, F, values, inside, units, label, visible=True) -> list:
    """The Mesh3d of one field (a diverging colour scale, symmetric range) and the outline
    of the vertex set ``inside`` (no line when it is None, empty or everything)."""
    limit = float(np.abs(values).max()) or 1.0
    traces = [go.Mesh3d(
        x=V[:, 0], y=V[:, 1], z=V[:, 2], i=F[:, 0], j=F[:, 1], k=F[:, 2],
        intensity=values, colorscale="RdBu_r", cmin=-limit, cmax=limit,
        colorbar={"title": {"text": f"{label} ({units})"}}, flatshading=False,
        lighting={"ambient": 0.45, "diffuse": 0.7, "specular": 0.1}, visible=visible,
        hovertemplate=f"{label} %{{intensity:.3f}} {units}<extra></extra>", name=label)]
    if inside is not None and inside.any() and not inside.all():
        x, y, z = outline_xyz(V, F, inside)
        traces.append(go.Scatter3d(x=x, y=y, z=z, mode="lines", hoverinfo="skip",
                                   line={"color": "black", "width": 4}, visible=visible,
                                   name="significant region"))
    return traces


def _field(vertices, faces, effect, significant, where: str):
    """The arrays of one map, checked as the static figure checks them."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    values = vertex_field(effect, len(V), f"{where}effect")
    return V, F, values, vertex_region(significant, len(V), f"{where}significant")


def _html(go, pio, traces, title, menus, include_plotlyjs, div_id) -> str:
    figure = go.Figure(traces)
    figure.update_layout(title=title, showlegend=False, updatemenus=menus or [],
                         margin={"l": 0, "r": 0, "t": 40, "b": 0},
                         scene={"aspectmode": "data", "xaxis": {"visible": False},
                                "yaxis": {"visible": False}, "zaxis": {"visible": False}})
    return pio.to_html(figure, full_html=False, include_plotlyjs=include_plotlyjs,
                       div_id=div_id)


def effect_view_html(vertices, faces, effect, *, significant=None, title: str = "",
                     units: str = "mm", label: str = "effect", include_plotlyjs=True,
                     div_id: str | None = None) -> str | None:
    """A rotatable view of the mean bone coloured by ``effect``, significance outlined.

    Parameters
    ----------
    vertices : ndarray of shape (m, 3)
    faces : ndarray of shape (f, 3)
    effect : ndarray of shape (m,)
        Coloured with a diverging scale centred at 0 (``RdBu_r``, symmetric range);
        finite at every vertex (a NaN or infinite value is refused, as by the static
        figure).
    significant : ndarray of bool, shape (m,), optional
        Its boundary is drawn as a black line.
    title, units, label : str
        The colour bar reads ``"<label> (<units>)"``; hovering shows the value.
    include_plotlyjs : bool or str, default=True
        Passed to ``plotly.io.to_html``: True inlines plotly.js (once per page: give False
        to the later views of the same report), "cdn" links it.
    div_id : str, optional

    Returns
    -------
    str or None
        The ``<div>`` (and script) of the view, or None when plotly is not installed.

    See Also
    --------
    effect_views_html : Several maps in one view.
    sklearn_gsgw.study.map_figures.plot_effect_map : The static figure of the same map.

    Examples
    --------
    The view is None exactly when plotly is not installed (``plotly_available()``);
    otherwise an HTML fragment whose ``<div>`` has the id given (here without plotly.js
    inlined, for a page that already loads it), with the surface, its colour bar and the
    outline of the significant region:

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.study.map_view import effect_view_html, plotly_available
    >>> sphere = make_icosphere(2)
    >>> z = np.asarray(sphere.vertices)[:, 2]
    >>> html = effect_view_html(sphere.vertices, sphere.faces, 0.5 * z, significant=z > 0.5,
    ...                         title="a synthetic map", include_plotlyjs=False,
    ...                         div_id="lunate-map")
    >>> (html is None) == (not plotly_available())
    True
    >>> html is None or ('<div id="lunate-map"' in html and "effect (mm)" in html
    ...                  and '"name":"significant region"' in html)
    True
    """
    V, F, values, inside = _field(vertices, faces, effect, significant, "")
    try:
        import plotly.graph_objects as go
        import plotly.io as pio
    except ImportError:
        return None
    return _html(go, pio, _traces(go, V, F, values, inside, units, label), title, None,
                 include_plotlyjs, div_id)


def effect_views_html(views, *, units: str = "mm", include_plotlyjs=True,
                      div_id: str | None = None) -> str | None:
    """One rotatable view of several maps, a menu choosing the one shown.

    All the maps are traces of one figure, so a page needs one WebGL context however
    many maps it shows (browsers keep about sixteen alive); each map is centred at the
    origin and shown with its own colour bar.

    Parameters
    ----------
    views : sequence of dict
        Each with ``label`` (its entry in the menu), ``title``, ``vertices`` (m, 3),
        ``faces`` (f, 3), ``effect`` (m, finite), and optionally ``significant`` (bool (m,))
        and ``quantity`` (the colour bar reads ``"<quantity> (<units>)"``; default
        ``"effect"``).
    units : str, default="mm"
    include_plotlyjs : bool or str, default=True
        As for :func:`effect_view_html`.
    div_id : str, optional

    Returns
    -------
    str or None
        The ``<div>`` (and script), or None when plotly is not installed.

    Examples
    --------
    Two maps of one bone in one view: a surface and an outline per map, and a menu
    (the view is None when plotly is not installed):

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.study.map_view import effect_views_html, plotly_available
    >>> sphere = make_icosphere(2)
    >>> z = np.asarray(sphere.vertices)[:, 2]
    >>> maps = [{"label": label, "title": f"{label} difference", "vertices": sphere.vertices,
    ...          "faces": sphere.faces, "effect": sign * z, "significant": sign * z > 0.5}
    ...         for label, sign in (("shape", 1.0), ("form", -1.0))]
    >>> html = effect_views_html(maps, include_plotlyjs=False, div_id="maps")
    >>> (html is None) == (not plotly_available())
    True
    >>> html is None or (html.count('"name":"effect"'),
    ...                  html.count('"name":"significant region"'),
    ...                  '"label":"form"' in html) == (2, 2, True)
    True
    """
    views = list(views)
    if not views:
        raise ValueError("views is empty: give at least one map")
    maps = [_field(view["vertices"], view["faces"], view["effect"], view.get("significant"),
                   f"views[{k}]: ") for k, view in enumerate(views)]
    try:
        import plotly.graph_objects as go
        import plotly.io as pio
    except ImportError:
        return None
    traces, owner = [], []
    for k, (view, (V, F, values, inside)) in enumerate(zip(views, maps, strict=True)):
        made = _traces(go, V - V.mean(axis=0), F, values, inside, units,
                       view.get("quantity", "effect"), visible=k == 0)
        traces += made
        owner += [k] * len(made)
    buttons = [{"label": view["label"], "method": "update",
                "args": [{"visible": [o == k for o in owner]}, {"title": view["title"]}]}
               for k, view in enumerate(views)]
    menus = ([{"buttons": buttons, "direction": "down", "x": 0.0, "xanchor": "left",
               "y": 1.0, "yanchor": "top", "showactive": True}] if len(views) > 1 else None)
    return _html(go, pio, traces, views[0]["title"], menus, include_plotlyjs, div_id)
