"""The surface's topology (components, Euler characteristic, boundary loops), the fins
hanging on non-manifold edges, and the enclosed volume."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._geometry import coordinate_scale
from ._topology import HalfEdges, component_labels, connected, duplicate_face_mask, repeats_a_vertex


@dataclass(frozen=True)
class Topology:
    """Topological invariants of a triangle set: ``n_components`` (through edges),
    ``euler`` (``V - E + F``: referenced vertices, distinct edges, triangles),
    ``n_boundary_loops`` (connected sets of boundary edges, those of one triangle) and
    ``n_boundary_edges``. For a closed orientable surface of genus g, ``euler = 2 - 2g``;
    each boundary loop lowers it by one."""

    n_components: int
    euler: int
    n_boundary_loops: int
    n_boundary_edges: int

    def changes(self, after: Topology) -> list[str]:
        """How ``after`` differs in what a repair must keep: the components, the Euler
        characteristic, and no new boundary loop (closing one is allowed)."""
        changed = []
        if after.n_components != self.n_components:
            changed.append(f"connected components {self.n_components} -> {after.n_components}")
        if after.euler != self.euler:
            changed.append(f"Euler characteristic {self.euler} -> {after.euler}")
        if after.n_boundary_loops > self.n_boundary_loops:
            changed.append(f"boundary loops {self.n_boundary_loops} -> {after.n_boundary_loops}"
                           f" ({after.n_boundary_edges - self.n_boundary_edges:+d} boundary "
                           "edges)")
        return changed


def topology(faces: np.ndarray, m: int) -> Topology:
    """:class:`Topology` of the distinct triangles of ``faces`` that use three different
    vertices (a triangle that repeats a vertex has no area and no surface; a repeated
    triangle adds nothing to the surface)."""
    faces = faces[~repeats_a_vertex(faces)]
    faces = faces[~duplicate_face_mask(faces)]
    if len(faces) == 0:
        return Topology(0, 0, 0, 0)
    half = HalfEdges(faces, m)
    used = np.unique(faces)
    n_components = len(np.unique(component_labels(faces, m)[used]))
    boundary = half.single_use()
    tails, heads = half.tails[boundary], half.heads[boundary]
    on_boundary = np.unique(np.concatenate([tails, heads]))
    loops = len(np.unique(connected(tails, heads, m)[1][on_boundary])) if len(boundary) else 0
    euler = len(used) - len(half.uses) + len(faces)
    return Topology(n_components, euler, loops, len(boundary))


@dataclass(frozen=True)
class Fins:
    """The fins of a triangle set (see :func:`find_fins`).

    ``mask`` (n,): the fin triangles; ``edges`` (k, 2): the non-manifold edges they hang
    on, ``(i, j)`` with ``i < j``; ``resolves``: whether removing them leaves every
    non-manifold edge with exactly two triangles."""

    mask: np.ndarray
    edges: np.ndarray
    resolves: bool


def find_fins(faces: np.ndarray, m: int) -> Fins:
    """Fins: open sheets that end on non-manifold edges through which another sheet passes.

    ``faces`` are distinct triangles of three different vertices. Sheets are the
    triangles joined across edges of exactly two triangles. At an edge of three or more
    triangles, a sheet *passes through* when two of its triangles use the edge, and
    *ends* there when one does. A fin is a sheet that has a boundary edge (an edge of
    one triangle), touches at least one non-manifold edge, and at each one it touches
    ends there while another sheet passes through. A sheet that continues across an
    edge of exactly two triangles is never a fin, so no triangle of a valid open
    boundary is one.
    """
    n = len(faces)
    half = HalfEdges(faces, m)
    non_manifold = half.uses >= 3
    if not non_manifold.any():
        return Fins(np.zeros(n, dtype=bool), np.zeros((0, 2), dtype=np.int64), True)
    n_sheets, sheet = half.sheets()
    is_open = np.zeros(n_sheets, dtype=bool)
    is_open[sheet[half.single_use() // 3]] = True
    on_edge = np.flatnonzero(non_manifold[half.edge])
    keys, sides = np.unique(half.edge[on_edge] * np.int64(n_sheets) + sheet[on_edge // 3],
                            return_counts=True)
    edge_of, sheet_of = keys // n_sheets, keys % n_sheets
    passed = np.zeros(len(half.uses), dtype=bool)
    passed[edge_of[sides >= 2]] = True
    not_fin = np.zeros(n_sheets, dtype=bool)
    not_fin[sheet_of[(sides != 1) | ~passed[edge_of]]] = True
    touches = np.zeros(n_sheets, dtype=bool)
    touches[sheet_of] = True
    fin = touches & is_open & ~not_fin
    removed = np.bincount(edge_of[fin[sheet_of]], minlength=len(half.uses))
    left = half.uses[non_manifold] - removed[non_manifold]
    edges = half.edge_ends(np.unique(edge_of[fin[sheet_of]]))
    return Fins(fin[sheet], edges, bool(np.all(left == 2)))


def fin_refusal(faces: np.ndarray, m: int, fins: Fins) -> str | None:
    """Why removing ``fins`` from ``faces`` is refused (None when it is not).

    The step keeps the manifold part whole (it removes fin triangles and the vertices
    only they use, nothing else), so its Euler characteristic is kept by construction;
    what it must not do is split the surface (a fin that is the only link between two
    parts), and the fins must hold fewer triangles than the rest (else which part is
    the surface is a guess).
    """
    n_fin = int(np.count_nonzero(fins.mask))
    if n_fin >= len(faces) - n_fin:
        return (f"the fins would hold {n_fin} of the {len(faces)} triangles, so which part is "
                "the surface is unclear")
    before = topology(faces, m).n_components
    after = topology(faces[~fins.mask], m).n_components
    if after != before:
        return (f"it would split the surface into {after} connected components "
                f"({before} before): the fins are what joins them")
    return None


def enclosed_volume(vertices: np.ndarray, faces: np.ndarray, name: str = "mesh") -> float:
    """Volume enclosed by a closed, consistently oriented triangle mesh (divergence theorem).

    ``V = |sum_f v0 . (v1 x v2)| / 6`` over the triangles ``f = (v0, v1, v2)``, the
    divergence theorem applied to the field ``x / 3``. The sum is taken on the
    coordinates divided by a power of two near their largest magnitude (exact), so that
    its products neither over- nor underflow, and scaled back.

    Parameters
    ----------
    vertices : ndarray of shape (m, 3)
        Vertex coordinates.
    faces : ndarray of shape (n, 3)
        Vertex indices of the triangles.
    name : str, default="mesh"
        Quoted in the error message.

    Returns
    -------
    float
        Non-negative: the orientation (outward or inward) does not change it.

    Raises
    ------
    ValueError
        If the mesh is open (some edge does not belong to exactly two triangles), or
        inconsistently oriented (some edge is traversed in the same direction by both
        of its triangles): the sum above is then not a volume (flipping every other
        triangle of a sphere gives nearly 0); or if the volume is beyond the range of
        float64 at the mesh's coordinate scale (above about ``1.8e308`` or below
        ``2.2e-308``: coordinates beyond about ``1e+-102``).

    See Also
    --------
    repair_mesh : Makes the orientation consistent.
    sklearn_gsgw.descriptors.ShapeDNA : ``normalization="volume"`` divides by ``V**(2/3)``.

    Examples
    --------
    The icosphere of radius 1 is inscribed in the unit sphere (volume ``4 pi / 3``):

    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.mesh import enclosed_volume
    >>> mesh = make_icosphere(3)
    >>> print(f"{enclosed_volume(mesh.vertices, mesh.faces):.4f}")
    4.1527
    >>> print(f"{enclosed_volume(2 * mesh.vertices, mesh.faces):.4f}")
    33.2219
    """
    faces = np.asarray(faces, dtype=np.int64)
    half = HalfEdges(faces, len(vertices))
    n_open = int(np.count_nonzero(half.uses != 2))
    if n_open:
        raise ValueError(
            f"{name}: the mesh is not closed ({n_open} edges not shared by exactly two "
            "triangles), so it encloses no volume"
        )
    n_same = int(np.count_nonzero(half.same_direction))
    if n_same:
        raise ValueError(
            f"{name}: the triangles are not consistently oriented ({n_same} edges are "
            "traversed in the same direction by both of their triangles), so the signed "
            "volume is meaningless; check_mesh(mesh, on_invalid='repair') reorients them"
        )
    unit = coordinate_scale(vertices)
    v0, v1, v2 = (vertices[faces[:, i]] / unit for i in range(3))
    scaled = float(abs(np.einsum("ij,ij->", v0, np.cross(v1, v2))) / 6.0)
    exponent = 3 * (int(np.frexp(unit)[1]) - 1)  # unit**3 = 2**exponent
    with np.errstate(over="ignore", under="ignore"):
        volume = float(np.ldexp(scaled, exponent))
    if scaled > 0.0 and not np.finfo(np.float64).tiny <= volume < np.inf:
        decades = np.log10(scaled) + exponent * np.log10(2.0)
        raise ValueError(
            f"{name}: the enclosed volume, about 1e{decades:+.0f}, is beyond the range of "
            f"float64 ({'overflow' if decades > 0 else 'underflow'}: the volume scales "
            "as the cube of the coordinates, here up to "
            f"{float(np.max(np.abs(vertices))):.3g}); rescale the mesh (e.g. to millimetres)"
        )
    return volume
