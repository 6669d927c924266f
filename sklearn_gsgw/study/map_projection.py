"""Orthographic views of a surface in its principal frame, drawn flat with matplotlib.

The surface is turned into its principal frame (:func:`principal_frame`: centred, x the
longest axis, z the shortest) and seen from a direction given as matplotlib's
``view_init`` gives it (elevation, azimuth, roll). A view keeps the triangles facing the
viewer, sorts them from far to near (painter's algorithm) and fills them with their
colour, shaded by a light from the viewer's upper left so that the shape reads: one
:class:`~matplotlib.collections.PolyCollection` on a 2-D axes. The six :data:`VIEWS` look
along each principal axis from both ends, so that every triangle faces one of them within
55 degrees of face-on (its normal's largest component is at least 1/sqrt(3)).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.patheffects import Normal, Stroke

from ..mesh.geometry import principal_axes

__all__ = ["VIEWS", "principal_frame"]

#: (elevation, azimuth, roll, title) of the six views, in degrees, in the bone's principal
#: frame (x the longest axis, z the shortest): each axis seen from its + end (first row)
#: and from its - end (second row). Elevation and azimuth place the viewer as in
#: matplotlib's ``view_init``; the roll turns the image counter-clockwise, so that +x points
#: to the right in the four views along the short and the middle axis.
VIEWS = ((90.0, -90.0, 0.0, "from +z (short axis)"),
         (0.0, 90.0, 180.0, "from +y (middle axis)"),
         (0.0, 0.0, 0.0, "from +x (long axis)"),
         (-90.0, -90.0, 0.0, "from -z (short axis)"),
         (0.0, -90.0, 0.0, "from -y (middle axis)"),
         (0.0, 180.0, 0.0, "from -x (long axis)"))
_LIGHT_OFFSET = np.tan(np.radians(25.0))
_HALO = (Stroke(linewidth=2.8, foreground="white"), Normal())  # the outline on dark colours


def principal_frame(vertices: np.ndarray) -> np.ndarray:
    """The vertices centred and turned into their principal axes (x longest, z shortest,
    a proper rotation: :func:`~sklearn_gsgw.mesh.geometry.principal_axes`), shape (m, 3).

    Examples
    --------
    An ellipsoid of semi-axes 1, 3 and 2, turned and moved, comes back centred with its
    longest axis along x and its shortest along z, its shape unchanged:

    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.study.map_projection import principal_frame
    >>> ellipsoid = np.asarray(make_icosphere(2).vertices) * [1.0, 3.0, 2.0]
    >>> turn = Rotation.from_euler("xyz", [30, 50, 70], degrees=True).as_matrix()
    >>> moved = ellipsoid @ turn.T + [10.0, -5.0, 2.0]
    >>> frame = principal_frame(moved)
    >>> frame.shape
    (162, 3)
    >>> np.round(np.ptp(frame, axis=0), 6)
    array([6., 4., 2.])
    >>> bool(np.allclose(frame.mean(axis=0), 0.0))
    True
    >>> distances = [np.linalg.norm(X - X[0], axis=1) for X in (moved, frame)]
    >>> bool(np.allclose(*distances))
    True
    """
    return (vertices - vertices.mean(axis=0)) @ principal_axes(vertices)


def _camera(view) -> tuple[np.ndarray, np.ndarray, str]:
    """The screen axes (2, 3) (right, up) and the direction towards the viewer (3,) of a
    view ``(elevation, azimuth[, roll], title)``, and its title."""
    if isinstance(view, str) or not isinstance(view, Sequence) or len(view) not in (3, 4):
        raise ValueError(f"each view must be (elevation, azimuth, title) or (elevation, "
                         f"azimuth, roll, title) in degrees; got {view!r}")
    *angles, title = view
    e, a, r = np.radians([*angles, 0.0][:3])
    toward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    up = np.array([-np.sin(e) * np.cos(a), -np.sin(e) * np.sin(a), np.cos(e)])
    right = np.cross(up, toward)
    screen = np.array([np.cos(r) * right - np.sin(r) * up, np.sin(r) * right + np.cos(r) * up])
    return screen, toward, str(title)


def _extent(Vs, cameras) -> np.ndarray:
    """Half width and half height (2,) that hold every surface of ``Vs`` in every view."""
    return 1.03 * np.max([np.abs(V @ screen.T).max(axis=0)
                          for V in Vs for screen, _, _ in cameras], axis=0)


def _draw(ax, V, F, colours, normals, camera, extent, outline=None):
    """One view of the surface (V, F): its triangles facing the viewer, far to near, in
    ``colours`` (f, 4) shaded by ``normals`` (f, 3); ``outline`` (segments, their
    triangles) drawn on the visible triangles; the axes spanning ``+-extent``."""
    screen, toward, title = camera
    facing = np.flatnonzero(normals @ toward > 0)
    facing = facing[np.argsort((V @ toward)[F[facing]].sum(axis=1))]
    light = toward + _LIGHT_OFFSET * (screen[1] - screen[0])
    light /= np.linalg.norm(light)
    shaded = colours[facing]
    shaded[:, :3] *= 0.35 + 0.65 * np.clip(normals[facing] @ light, 0.0, 1.0)[:, None]
    flat = V @ screen.T
    # inside the axes: the layout need not measure the collections (in_layout=False)
    ax.add_collection(PolyCollection(flat[F[facing]], facecolors=shaded, edgecolors=shaded,
                                     linewidths=0.3, in_layout=False), autolim=False)
    if outline is not None:
        segments, faces = outline
        keep = normals[faces] @ toward > 0  # the region may lie on the far side of this view
        if keep.any():
            ax.add_collection(LineCollection(segments[keep] @ screen.T, colors="black",
                                             linewidths=1.2, zorder=3, path_effects=_HALO,
                                             in_layout=False),
                              autolim=False)
    ax.set_xlim(-extent[0], extent[0])
    ax.set_ylim(-extent[1], extent[1])
    ax.set_aspect("equal")
    ax.set_xticks([])  # no ticks to lay out: the axes are off
    ax.set_yticks([])
    ax.set_axis_off()
    ax.set_title(title, fontsize=9, y=1.0)  # placed: no tick labels to clear
