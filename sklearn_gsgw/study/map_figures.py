"""Figures of the vertex-wise maps: the mean bone coloured by the effect, and the modes.

Drawn with matplotlib alone: the bone in its principal frame (x the longest axis, z the
shortest) seen along each axis from both ends (six flat orthographic panels at one scale,
:data:`sklearn_gsgw.study.map_projection.VIEWS`, so that every part of the surface is
seen), each triangle in the colour of its mean vertex value, the significant region
outlined and its share of the surface written under the colour bar
(:func:`format_significant_share`). Several maps of one bone (e.g. every pair of groups)
share one colour range (:func:`plot_effect_maps`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from ..mesh.geometry import face_normals, principal_axes, vertex_normals
from .map_projection import VIEWS, _camera, _draw, _extent, principal_frame
from .map_surface import area_share, outline, vertex_field, vertex_region
from .plotting import _new_figure, _wrapped

__all__ = ["VIEWS", "format_significant_share", "plot_effect_map", "plot_effect_maps",
           "plot_shape_modes", "principal_frame"]

_WIDTH = 10.6  # inches: the default figure width, colour bar included


def _grid(n_views: int) -> tuple[int, int]:
    """Rows and columns of the panels: one row for up to three views, else two."""
    rows = 1 if n_views <= 3 else 2
    return rows, -(-n_views // rows)


def _size(rows: int, columns: int, extent, titled: bool,
          width: float = _WIDTH) -> tuple[float, float]:
    """A default figure size (inches) for rows x columns panels of aspect ``extent`` (half
    width, half height) and a colour bar."""
    panel = (width - 1.4) / columns
    return width, rows * (min(panel * extent[1] / extent[0], 2.4) + 0.3) + (
        0.5 if titled else 0.1)


def _share_parts(area_share: float, n_vertices: int) -> tuple[str, str]:
    percent = 100.0 * float(area_share)
    n = int(n_vertices)
    if n == 0:
        text = "0 %"
    elif percent < 1.0:
        text = "<1 %"
    elif percent > 99.0 and percent < 100.0:
        text = ">99 %"
    else:
        text = f"{percent:.0f} %"
    return text, f"{n:,} vert{'ex' if n == 1 else 'ices'}"


def format_significant_share(area_share: float, n_vertices: int) -> str:
    """The share of the surface in the significant region, as a reader should see it:
    whole percent, ``"<1 %"`` for a region that is not empty but holds less than 1 % of
    the area (``">99 %"`` for one that misses less than 1 %), and its vertex count.

    Parameters
    ----------
    area_share : float
        The region's share of the surface area, in [0, 1] (each vertex a third of the
        area of its triangles).
    n_vertices : int
        The number of vertices in the region.

    Returns
    -------
    str

    Examples
    --------
    >>> from sklearn_gsgw.study.map_figures import format_significant_share
    >>> format_significant_share(0.0021, 5)
    '<1 % (5 vertices)'
    >>> format_significant_share(0.2437, 250)
    '24 % (250 vertices)'
    >>> format_significant_share(0.0, 0)
    '0 % (0 vertices)'
    >>> format_significant_share(0.998, 1000)
    '>99 % (1,000 vertices)'
    """
    share, n = float(area_share), int(n_vertices)
    if not 0.0 <= share <= 1.0 or n < 0 or (n == 0 and share > 0.0):
        raise ValueError(f"area_share must lie in [0, 1], n_vertices be >= 0, and an empty "
                         f"region hold no area; got {area_share!r} and {n_vertices!r}")
    percent, count = _share_parts(share, n)
    return f"{percent} ({count})"


def _colour_range(fields, limit) -> float:
    """``limit``, or the largest ``|value|`` over ``fields`` (1 when all are 0)."""
    if limit is None:
        return max(float(np.abs(f).max()) for f in fields) or 1.0
    try:
        value = float(limit)
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"limit must be a positive number (the colour range is "
                         f"[-limit, limit]); got {limit!r}")
    return value


def plot_effect_map(vertices, faces, effect, *, significant=None, title=None,
                    units: str = "mm", limit=None, label="effect",
                    views: Sequence = VIEWS, figure: Figure | None = None) -> Figure:
    """The bone from six views, coloured by a signed vertex field, significance outlined.

    The mean bone is put in its principal frame (centred; x the longest axis, z the
    shortest) and seen along each axis from both ends (:data:`VIEWS`: the first row from
    +z, +y and +x, the second from -z, -y and -x), so that every triangle faces one of
    the views within 55 degrees of face-on. Each view is an orthographic projection, all
    at one scale; a triangle is drawn where it faces the viewer, in the colour of the
    mean of its vertex values.

    Parameters
    ----------
    vertices : ndarray of shape (m, 3)
        The mean bone (e.g. ``VertexwiseGroupTest.mean_shape_``).
    faces : ndarray of shape (f, 3)
    effect : ndarray of shape (m,)
        The field (e.g. ``effect_``: the group difference of the normal displacement),
        finite at every vertex: a NaN or infinite value is refused (ValueError), as by
        the interactive view; a vertex without a value cannot be coloured.
    significant : ndarray of bool, shape (m,), optional
        Vertices to outline (``pvalue_corrected_ < alpha``): the black line is the boundary
        of that set, drawn through the midpoints of the edges it cuts; the colour bar
        says which share of the surface area (barycentric vertex areas) it holds and how
        many vertices (:func:`format_significant_share`).
    title : str, optional
    units : str, default="mm"
        For the colour bar's label.
    limit : float, optional
        Colour range ``[-limit, limit]``, centred at 0 (diverging map); the largest
        ``|effect|`` by default.
    label : str, default="effect"
        The colour bar's quantity.
    views : sequence of (elevation, azimuth, title) or (elevation, azimuth, roll, title)
        In degrees, as matplotlib's ``view_init``; one panel each, in one row for up to
        three views, else in two.
    figure : matplotlib.figure.Figure or SubFigure, optional
        An empty figure to draw in (e.g. ``plt.figure(figsize=(10.6, 5.6),
        layout="constrained")``, so that pyplot shows it); by default a new one (Agg,
        outside pyplot) sized to the bone.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per view (2-D, in ``views`` order, titled by the view), then the colour
        bar's.

    See Also
    --------
    plot_effect_maps : Several fields of one bone with one colour range.
    sklearn_gsgw.stats.VertexwiseGroupTest : ``mean_shape_``, ``effect_`` and
        ``significant_``.
    sklearn_gsgw.study.map_view.effect_view_html : The same map, rotatable (plotly).

    Examples
    --------
    A field on a sphere, the vertices above ``z = 0.5`` outlined:

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.study.map_figures import plot_effect_map
    >>> from sklearn_gsgw.study.plotting import figure_to_png
    >>> sphere = make_icosphere(2)
    >>> z = np.asarray(sphere.vertices)[:, 2]
    >>> figure = plot_effect_map(sphere.vertices, sphere.faces, 0.5 * z,
    ...                          significant=z > 0.5, title="a synthetic map")
    >>> len(figure.axes)
    7
    >>> [ax.get_title() for ax in figure.axes[:6]]  # doctest: +NORMALIZE_WHITESPACE
    ['from +z (short axis)', 'from +y (middle axis)', 'from +x (long axis)',
     'from -z (short axis)', 'from -y (middle axis)', 'from -x (long axis)']

    The colour bar names the quantity, and the share of the area and the vertices
    outlined:

    >>> bar = figure.axes[-1]
    >>> bar.get_ylabel()
    'effect (mm)'
    >>> print(bar.get_xlabel())
    outlined:
    24 % of
    the surface
    (39 vertices)

    The figure is drawn off-screen (Agg), e.g. into PNG bytes:

    >>> figure_to_png(figure, dpi=30)[1:4]
    b'PNG'
    """
    V = principal_frame(np.asarray(vertices, dtype=np.float64))
    F = np.asarray(faces, dtype=np.int64)
    values = vertex_field(effect, len(V), "effect")
    limit = _colour_range([values], limit)
    norm, cmap = Normalize(-limit, limit), colormaps["RdBu_r"]
    inside = vertex_region(significant, len(V), "significant")
    cameras = [_camera(view) for view in views]
    extent = _extent([V], cameras)
    rows, columns = _grid(len(cameras))
    if figure is None:
        figure = _new_figure(*_size(rows, columns, extent, bool(title)))
    # the colour bar in a column of its own: laid out once, not once per panel it spans
    grid = figure.add_gridspec(rows, columns + 1, width_ratios=[1.0] * columns + [0.05])
    axes = [figure.add_subplot(grid[k // columns, k % columns]) for k in range(len(cameras))]
    normals, colours = face_normals(V, F), cmap(norm(values[F].mean(axis=1)))
    region = (outline(V, F, inside) if inside is not None and inside.any()
              and not inside.all() else None)
    for ax, camera in zip(axes, cameras, strict=True):
        _draw(ax, V, F, colours, normals, camera, extent, region)
    bar = figure.colorbar(ScalarMappable(norm, cmap), cax=figure.add_subplot(grid[:, -1]))
    bar.set_label(f"{label} ({units})")
    if inside is not None:
        percent, count = _share_parts(area_share(V, F, inside), inside.sum())
        bar.ax.set_xlabel(f"outlined:\n{percent} of\nthe surface\n({count})", fontsize=8)
    if title:
        figure.suptitle(_wrapped(title, 90))
    return figure


def plot_effect_maps(vertices, faces, effects, *, significant=None, title=None,
                     units: str = "mm", limit=None, label="effect",
                     views: Sequence = VIEWS, figure: Figure | None = None) -> Figure:
    """Several signed fields of one bone (e.g. the effect of each pair of groups), each
    drawn as by :func:`plot_effect_map`, all with one colour range.

    The range is ``[-limit, limit]`` with ``limit`` the largest ``|value|`` over all the
    fields (unless given), so that a colour means the same value in every field's panels;
    with several fields the figure's title says so.

    Parameters
    ----------
    vertices : ndarray of shape (m, 3)
    faces : ndarray of shape (f, 3)
    effects : mapping of str to ndarray of shape (m,), or sequence of (str, ndarray) pairs
        The fields, by name (e.g. ``{"B - A": ..., "C - A": ..., "C - B": ...}``), drawn in
        this order, one block of views each, titled by its name.
    significant : ndarray of bool, shape (m,), optional
        The region outlined in every field's views.
    title : str, optional
        The figure's title (a field's name is added below it).
    units : str, default="mm"
    limit : float, optional
        The common colour range; the largest ``|value|`` over the fields by default.
    label : str, default="effect"
        A field's colour bar reads ``"<label> <name> (<units>)"``.
    views : sequence of views
        As for :func:`plot_effect_map`.
    figure : matplotlib.figure.Figure, optional
        An empty figure to draw in; by default a new one (Agg, outside pyplot).

    Returns
    -------
    matplotlib.figure.Figure
        One field: as :func:`plot_effect_map`. Several: one subfigure per field (in
        ``figure.subfigs``), each with its views and its colour bar, all bars with the
        same range.

    See Also
    --------
    plot_effect_map : One field.

    Examples
    --------
    Three fields of different size on a sphere: one colour range, that of the largest:

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.study.map_figures import plot_effect_maps
    >>> sphere = make_icosphere(2)
    >>> x = np.asarray(sphere.vertices)[:, 0]
    >>> figure = plot_effect_maps(sphere.vertices, sphere.faces,
    ...                           {"B - A": 0.3 * x, "C - A": 0.6 * x, "C - B": 0.45 * x},
    ...                           significant=x > 0.8, title="three groups")
    >>> [[text.get_text() for text in sub.texts] for sub in figure.subfigs]  # the titles
    [['B - A'], ['C - A'], ['C - B']]
    >>> [tuple(float(v) for v in sub.axes[-1].get_ylim()) for sub in figure.subfigs]
    [(-0.6, 0.6), (-0.6, 0.6), (-0.6, 0.6)]
    >>> print(figure.texts[0].get_text())
    three groups
    one colour range for the 3 maps: -0.6 to 0.6 mm (the largest |value|)
    """
    named = list(effects.items()) if isinstance(effects, Mapping) else list(effects)
    if not named:
        raise ValueError("effects is empty: give at least one (name, field) pair")
    V = np.asarray(vertices, dtype=np.float64)
    fields = [(str(name), vertex_field(values, len(V), f"effects[{name!r}]"))
              for name, values in named]
    given = limit is not None
    limit = _colour_range([values for _, values in fields], limit)
    common = dict(significant=significant, units=units, limit=limit, views=views)
    if len(fields) == 1:
        (name, values), = fields
        return plot_effect_map(V, faces, values, title="\n".join(filter(None, [title, name])),
                               label=f"{label} {name}", figure=figure, **common)
    if figure is None:
        width, height = _size(*_grid(len(views)), _extent([principal_frame(V)],
                                                          [_camera(v) for v in views]), True)
        figure = _new_figure(width, len(fields) * height + 0.5)
    rule = "given" if given else "the largest |value|"
    figure.suptitle(_wrapped("\n".join(filter(None, [
        title, f"one colour range for the {len(fields)} maps: {-limit:.3g} to {limit:.3g} "
               f"{units} ({rule})"])), 90))
    for panel, (name, values) in zip(figure.subfigures(len(fields), 1), fields, strict=True):
        plot_effect_map(V, faces, values, title=name, label=f"{label} {name}", figure=panel,
                        **common)
    return figure


def plot_shape_modes(model, faces, *, modes: Sequence[int] = (0, 1), sd: float = 2.0,
                     title=None, units: str = "mm", view=VIEWS[0],
                     figure: Figure | None = None) -> Figure:
    """The shape model's modes: mean - sd, mean, mean + sd standard deviations per row,
    coloured by the normal displacement from the mean.

    Parameters
    ----------
    model : ShapeModel
        Fitted (:class:`~sklearn_gsgw.shape_model.ShapeModel`) on shapes of m points.
    faces : ndarray of shape (f, 3)
        The template's triangles.
    modes : sequence of int, default=(0, 1)
    sd : float, default=2.0
    title : str, optional
    units : str, default="mm"
    view : (elevation, azimuth, title) or (elevation, azimuth, roll, title)
        As in :func:`plot_effect_map`; by default from +z (``VIEWS[0]``).
    figure : matplotlib.figure.Figure, optional
        An empty figure to draw in; by default a new one (Agg, outside pyplot).

    Returns
    -------
    matplotlib.figure.Figure
        Three axes per mode shown (modes beyond ``n_components_`` are left out), then
        the colour bar's.

    See Also
    --------
    sklearn_gsgw.shape_model.ShapeModel.mode_shapes : The shapes drawn.

    Examples
    --------
    The first two modes of a shape model of eight synthetic right hamates (the cohort's
    meshes of one bone correspond vertex by vertex):

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> from sklearn_gsgw.shape_model import ShapeModel
    >>> from sklearn_gsgw.study.map_figures import plot_shape_modes
    >>> cohort = make_carpal_cohort(n_female=4, n_male=4, n_vertices=162, bones=["ham"])
    >>> meshes = cohort[cohort.side == "R"].mesh
    >>> model = ShapeModel(n_components=3).fit(np.stack([m.vertices for m in meshes]))
    >>> figure = plot_shape_modes(model, meshes.iloc[0].faces, modes=(0, 1))
    >>> len(figure.axes)
    7
    >>> [ax.get_title() for ax in figure.axes[:3]]  # doctest: +ELLIPSIS
    ['mode 1 (...%): mean - 2 SD', 'mode 1 (...%): mean', 'mode 1 (...%): mean + 2 SD']
    >>> figure.axes[-1].get_ylabel()
    'normal displacement from the mean (mm)'
    """
    F = np.asarray(faces, dtype=np.int64)
    modes = [k for k in modes if k < model.n_components_]
    shapes = [model.mode_shapes(k, sd=(-sd, 0.0, sd)) for k in modes]
    mean = shapes[0][1]
    centre, rotation = mean.mean(axis=0), principal_axes(mean)
    frame = (mean - centre) @ rotation
    normals = vertex_normals(frame, F)
    turned = [[(s - centre) @ rotation for s in row] for row in shapes]
    fields = [[np.einsum("ij,ij->i", s - frame, normals) for s in row] for row in turned]
    limit = max(float(np.abs(np.asarray(fields)).max()), 1e-12)
    norm, cmap = Normalize(-limit, limit), colormaps["RdBu_r"]
    camera = _camera(view)
    extent = _extent([s for row in turned for s in row], [camera])
    if figure is None:
        figure = _new_figure(*_size(len(modes), 3, extent, bool(title), width=9.0))
    grid = figure.add_gridspec(len(modes), 4, width_ratios=[1.0, 1.0, 1.0, 0.05])
    for r, k in enumerate(modes):
        ratio = 100.0 * model.explained_variance_ratio_[k]
        for c, (shape, field) in enumerate(zip(turned[r], fields[r], strict=True)):
            ax = figure.add_subplot(grid[r, c])
            _draw(ax, shape, F, cmap(norm(field[F].mean(axis=1))), face_normals(shape, F),
                  camera, extent)
            step = ("mean" if c == 1 else f"mean {'-+'[c // 2]} {sd:g} SD")
            ax.set_title(f"mode {k + 1} ({ratio:.0f} %): {step}", fontsize=9)
    bar = figure.colorbar(ScalarMappable(norm, cmap), cax=figure.add_subplot(grid[:, -1]))
    bar.set_label(f"normal displacement from the mean ({units})")
    if title:
        figure.suptitle(_wrapped(title, 90))
    return figure
