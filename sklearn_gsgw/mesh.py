"""Triangle meshes: the immutable :class:`TriMesh` value, its checks and its repair.

Every mesh that enters the library passes through :func:`sklearn_gsgw.io.as_mesh`
(coercion) and :func:`check_mesh` (validation, or repair on request) before any
operator is built from it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = [
    "MeshProblem",
    "MeshReport",
    "TriMesh",
    "check_mesh",
    "enclosed_volume",
    "repair_mesh",
    "validate_mesh",
]

logger = logging.getLogger(__name__)


def _readonly(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _as_trimesh(mesh) -> TriMesh:
    """``mesh`` itself when it is a :class:`TriMesh`, else :func:`sklearn_gsgw.io.as_mesh` of it.

    The checks take what the estimators take: ``(vertices, faces)``, a dict, a path, or a
    trimesh / pyvista / meshio object, named ``"mesh"`` in messages unless it has a name.
    Anything else raises the TypeError of :func:`~sklearn_gsgw.io.as_mesh`, which names the
    type, instead of an AttributeError from deep inside.
    """
    if isinstance(mesh, TriMesh):
        return mesh
    from .io import as_mesh  # io imports this module

    return as_mesh(mesh)


@dataclass(frozen=True, eq=False, repr=False)
class TriMesh:
    """An immutable triangle mesh.

    Parameters
    ----------
    vertices : array-like of shape (m, 3)
        Vertex coordinates; stored as a read-only float64 copy.
    faces : array-like of shape (n, 3)
        Vertex indices of each triangle; stored as a read-only int64 copy.
    name : str, default="mesh"
        Where the mesh came from (a file name or a position in an input list).
        Every error message about the mesh quotes it.

    Notes
    -----
    Construction copies the arrays, so the caller's arrays are never aliased or
    modified, and checks only the array *structure* (shapes, integer faces).
    Geometric and topological checks are :func:`check_mesh`'s job.
    """

    vertices: np.ndarray
    faces: np.ndarray
    name: str = "mesh"

    def __post_init__(self):
        name = str(self.name)
        if np.iscomplexobj(self.vertices):  # float64 conversion would drop the imaginary part
            raise ValueError(f"{name}: vertices must be real coordinates, got a complex array")
        try:
            vertices = np.array(self.vertices, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: vertices are not a numeric array ({exc})") from None
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(
                f"{name}: vertices must have shape (m, 3), got {vertices.shape}"
            )
        try:
            faces = np.array(self.faces, copy=True)
        except (TypeError, ValueError) as exc:  # e.g. rows of different lengths
            raise ValueError(f"{name}: faces are not an (n, 3) array ({exc})") from None
        if faces.size == 0:
            faces = faces.reshape(0, 3).astype(np.int64)
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"{name}: faces must have shape (n, 3), got {faces.shape}")
        if faces.dtype.kind != "i":
            if faces.dtype.kind not in "uf":  # bool, complex, strings, objects
                raise ValueError(f"{name}: faces must be integer indices, got dtype {faces.dtype}")
            finite = np.isfinite(faces)
            bad = int(np.count_nonzero(~finite | (faces != np.round(np.where(finite, faces, 0)))))
            if bad:
                raise ValueError(
                    f"{name}: faces must be integer indices; {bad} entries are not integers"
                )
        faces = faces.astype(np.int64)
        object.__setattr__(self, "vertices", _readonly(vertices))
        object.__setattr__(self, "faces", _readonly(faces))
        object.__setattr__(self, "name", name)

    @property
    def n_vertices(self) -> int:
        """Number of vertices m."""
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        """Number of triangles n."""
        return int(self.faces.shape[0])

    def with_vertices(self, vertices) -> TriMesh:
        """Return a copy with new vertex positions and the same faces and name."""
        return TriMesh(vertices, self.faces, self.name)

    def __reduce__(self):
        # rebuild through __init__ so that unpickled arrays (e.g. from joblib workers)
        # are read-only copies again
        return (TriMesh, (self.vertices, self.faces, self.name))

    def __repr__(self) -> str:
        return f"TriMesh(name={self.name!r}, n_vertices={self.n_vertices}, n_faces={self.n_faces})"


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------

# kind -> (singular phrase, plural phrase); the order is the order of the report.
_PROBLEM_PHRASES = {
    "empty": ("empty mesh", "empty mesh"),
    "non_finite_vertices": (
        "vertex with NaN or inf coordinates",
        "vertices with NaN or inf coordinates",
    ),
    "invalid_indices": (
        "triangle with negative or out-of-range vertex indices",
        "triangles with negative or out-of-range vertex indices",
    ),
    "degenerate_faces": ("zero-area triangle", "zero-area triangles"),
    "duplicate_faces": ("duplicate triangle", "duplicate triangles"),
    "duplicate_vertices": ("duplicate vertex", "duplicate vertices"),
    "unreferenced_vertices": ("unreferenced vertex", "unreferenced vertices"),
    "non_manifold_edges": (
        "non-manifold edge (shared by more than 2 triangles)",
        "non-manifold edges (shared by more than 2 triangles)",
    ),
    "non_manifold_vertices": (
        "non-manifold vertex (its triangles form several fans, e.g. a bowtie)",
        "non-manifold vertices (their triangles form several fans, e.g. a bowtie)",
    ),
    "inconsistent_orientation": (
        "triangle oriented against its neighbours",
        "triangles oriented against their neighbours",
    ),
    "non_orientable": (
        "non-orientable component (no consistent orientation exists)",
        "non-orientable components (no consistent orientation exists)",
    ),
    "components": ("connected component", "connected components (expected 1)"),
}

#: Problems :func:`repair_mesh` can fix; the others mean corrupt data or bad topology.
REPAIRABLE = frozenset(
    {"degenerate_faces", "duplicate_faces", "duplicate_vertices", "unreferenced_vertices",
     "components", "inconsistent_orientation"}
)

#: Problems that mean the data itself is corrupt: repair refuses to guess.
_CORRUPT = frozenset({"empty", "non_finite_vertices", "invalid_indices"})

# kind -> phrase of what repair changed
_REPAIR_PHRASES = {
    "merged_duplicate_vertices": "duplicate vertices merged",
    "removed_degenerate_faces": "zero-area triangles removed",
    "removed_duplicate_faces": "duplicate triangles removed",
    "removed_components": "smaller components removed",
    "removed_component_faces": "triangles of smaller components removed",
    "removed_vertices": "vertices removed (unreferenced or in smaller components)",
    "reoriented_faces": "triangles reoriented",
}

# A triangle is degenerate when twice its area is at most this fraction of its longest
# edge squared: far below any real needle triangle (a 0.7 degree angle gives ~1e-2) but
# above the round-off of the cross product of collinear or coincident float points.
_DEGENERATE_RTOL = 1e-12


@dataclass(frozen=True)
class MeshProblem:
    """One kind of defect found in a mesh.

    Parameters
    ----------
    kind : str
        One of ``"empty"``, ``"non_finite_vertices"``, ``"invalid_indices"``,
        ``"degenerate_faces"``, ``"duplicate_faces"``, ``"duplicate_vertices"``,
        ``"unreferenced_vertices"``, ``"non_manifold_edges"``,
        ``"non_manifold_vertices"``, ``"inconsistent_orientation"``,
        ``"non_orientable"``, ``"components"``.
    count : int
        How many items have the defect (for ``"components"``: the number of
        components; for ``"inconsistent_orientation"``: the fewest triangles whose
        flip makes the orientation consistent; for ``"non_orientable"``: the number
        of such components; for ``"empty"``: 1).
    """

    kind: str
    count: int

    @property
    def repairable(self) -> bool:
        """Whether :func:`repair_mesh` fixes this problem."""
        return self.kind in REPAIRABLE

    def __str__(self) -> str:
        if self.kind == "empty":
            return "empty mesh"
        singular, plural = _PROBLEM_PHRASES[self.kind]
        return f"{self.count} {singular if self.count == 1 else plural}"


@dataclass(frozen=True, eq=False)
class MeshReport:
    """What :func:`validate_mesh` found in a mesh and what :func:`repair_mesh` changed.

    Parameters
    ----------
    name : str
        The mesh's name.
    n_vertices, n_faces : int
        Size of the mesh described (after repair, for a repair report).
    problems : tuple of MeshProblem
        Defects found (in the input mesh, for a repair report); empty when valid.
    repairs : dict of str to int
        What repair changed, e.g. ``{"merged_duplicate_vertices": 12}``; empty when
        nothing changed.
    vertex_map : ndarray of shape (m_input,) or None
        ``vertex_map[i]`` is the new index of input vertex ``i`` (merged duplicates
        map to the vertex they were merged into), -1 if it was dropped; ``None``
        when the vertices were not changed.
    n_components : int
        Number of connected components (of referenced vertices).
    n_boundary_edges : int
        Edges used by exactly one triangle (open boundaries are valid).
    min_angle : float or None
        Smallest triangle angle in degrees (non-degenerate triangles); ``None``
        when it cannot be computed (empty mesh or non-finite coordinates).
    surface_area : float or None
        Total triangle area; ``None`` when it cannot be computed.
    """

    name: str
    n_vertices: int
    n_faces: int
    problems: tuple = ()
    repairs: dict = field(default_factory=dict)
    vertex_map: np.ndarray | None = None
    n_components: int = 0
    n_boundary_edges: int = 0
    min_angle: float | None = None
    surface_area: float | None = None

    @property
    def is_valid(self) -> bool:
        """True when no problem was found."""
        return not self.problems

    @property
    def changed(self) -> bool:
        """True when repair changed the mesh."""
        return bool(self.repairs)

    def count(self, kind: str) -> int:
        """Count of the problem ``kind`` (0 when absent)."""
        return next((p.count for p in self.problems if p.kind == kind), 0)

    def problem_summary(self) -> str:
        """The problems as one phrase, e.g. ``"12 duplicate vertices, 3 zero-area triangles"``."""
        return ", ".join(str(p) for p in self.problems)

    def repair_summary(self) -> str:
        """What repair changed as one phrase; empty when nothing changed."""
        return ", ".join(f"{n} {_REPAIR_PHRASES[k]}" for k, n in self.repairs.items())

    def __str__(self) -> str:
        lines = [f"{self.name}: {self.n_vertices} vertices, {self.n_faces} triangles"]
        facts = [
            f"{self.n_components} connected component{'s' if self.n_components != 1 else ''}",
            f"{self.n_boundary_edges} boundary edges"
            + (" (closed)" if self.n_boundary_edges == 0 and self.n_faces else ""),
        ]
        if self.min_angle is not None:
            facts.append(f"min angle {self.min_angle:.3g} deg")
        if self.surface_area is not None:
            facts.append(f"surface area {self.surface_area:.6g}")
        lines.append("  " + ", ".join(facts))
        lines.append("  problems: " + (self.problem_summary() or "none"))
        if self.repairs:
            lines.append("  repaired: " + self.repair_summary())
        return "\n".join(lines)


def _duplicate_groups(vertices: np.ndarray) -> np.ndarray:
    """``first[i]``: the lowest index of a vertex with exactly the coordinates of vertex i.

    Only vertices whose x coordinate occurs more than once can be duplicates, so the
    lexicographic sort runs over those only (one sort of x finds them)."""
    m = len(vertices)
    first = np.arange(m)
    x = vertices[:, 0] + 0.0  # folds -0.0 into 0.0
    order = np.argsort(x)
    tied = np.zeros(m, dtype=bool)
    repeat = x[order[1:]] == x[order[:-1]]
    tied[order[1:][repeat]] = tied[order[:-1][repeat]] = True
    candidates = np.flatnonzero(tied)
    if len(candidates):
        first[candidates] = candidates[_first_of_equal_rows(vertices[candidates])]
    return first


def _first_of_equal_rows(vertices: np.ndarray) -> np.ndarray:
    """:func:`_duplicate_groups` by a lexicographic sort of all rows."""
    m = len(vertices)
    coords = vertices + 0.0  # folds -0.0 into 0.0
    order = np.lexsort(coords.T[::-1])
    ordered = coords[order]
    starts = np.ones(m, dtype=bool)
    starts[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    group = np.cumsum(starts) - 1
    # lexsort is stable, so each group's first element has its lowest index
    first = np.empty(m, dtype=np.int64)
    first[order] = order[np.flatnonzero(starts)][group]
    return first


def _coordinate_scale(vertices: np.ndarray) -> float:
    """A power of two near the largest coordinate magnitude (1 when there is none).

    Geometry is computed on ``vertices / scale``: dividing by a power of two is exact,
    so nothing changes for ordinary coordinates, while coordinates near the float
    range (1e200, 1e-300) no longer overflow or underflow in products, which keeps the
    checks scale-invariant.
    """
    largest = float(np.abs(vertices).max(initial=0.0))
    if not np.isfinite(largest) or largest == 0.0:
        return 1.0
    return math.ldexp(1.0, math.frexp(largest)[1] - 1)  # largest / scale in [1, 2)


class _FaceGeometry:
    """Per-triangle doubled areas, squared edge lengths and corner angles, computed once
    (on coordinates divided by :func:`_coordinate_scale`; :meth:`area` scales back)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.scale = _coordinate_scale(vertices)
        corners = (vertices.T / self.scale)[:, faces.T]  # (coordinate, corner, triangle)
        p0, p1, p2 = corners[:, 0], corners[:, 1], corners[:, 2]  # (3, n) each
        edges = (p2 - p1, p0 - p2, p1 - p0)  # edge opposite each corner, (3, n)
        _, e1, e2 = edges
        normal = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                  e1[0] * e2[1] - e1[1] * e2[0])  # e1 x e2, of length twice the area
        self.doubled_areas = np.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
        self.squared_lengths = np.stack([np.einsum("ij,ij->j", e, e) for e in edges], axis=1)
        self.repeated = (
            (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
            | (faces[:, 2] == faces[:, 0])
        )

    def degenerate(self) -> np.ndarray:
        """Triangles that repeat a vertex or have (numerically) zero area."""
        longest = self.squared_lengths.max(axis=1, initial=0.0)
        return self.repeated | (self.doubled_areas <= _DEGENERATE_RTOL * longest)

    def min_angle_degrees(self, mask: np.ndarray) -> float:
        """Smallest corner angle of the triangles in ``mask``: ``atan2(|e x e'|, e . e')``.

        The dot products come from the squared edge lengths (law of cosines,
        ``e . e' = (|e|^2 + |e'|^2 - |e''|^2) / 2`` at the corner opposite ``e''``), which is
        exact enough at the smallest angle: it faces the shortest edge, so nothing cancels.
        The angle is the largest cotangent ``e . e' / |e x e'|``; one ``atan2`` is evaluated.
        """
        every = bool(mask.all())  # the usual case: no copies
        squared = self.squared_lengths if every else self.squared_lengths[mask]
        dots = 0.5 * (squared.sum(axis=1, keepdims=True) - 2.0 * squared)
        doubled = self.doubled_areas if every else self.doubled_areas[mask]
        cotangents = dots / doubled[:, None]
        face, corner = np.unravel_index(np.argmax(cotangents), cotangents.shape)
        return float(np.degrees(np.arctan2(doubled[face], dots[face, corner])))

    def area(self) -> float:
        return float(self.doubled_areas.sum() / 2.0) * self.scale * self.scale


class _HalfEdges:
    """The 3n directed edges ``tail -> head`` of n triangles, grouped by undirected edge.

    Half-edge ``c = 3 f + k`` runs from corner k of triangle f to corner (k + 1) % 3,
    so it is also the index of its tail's corner. ``pairs`` holds consecutive
    half-edges of the same undirected edge (i, j) (one pair for an edge of two
    triangles, ``u - 1`` pairs for an edge used u times).
    """

    def __init__(self, faces: np.ndarray, m: int):
        n = len(faces)
        self.n_faces = n
        self.tails = faces.ravel()
        self.heads = faces[:, [1, 2, 0]].ravel()
        keys = (np.minimum(self.tails, self.heads) * np.int64(m)
                + np.maximum(self.tails, self.heads))
        order = np.argsort(keys)  # within an edge the order is irrelevant: links are symmetric
        ordered = keys[order]
        same = ordered[1:] == ordered[:-1]
        starts = np.flatnonzero(np.r_[True, ~same])
        self.uses = np.diff(np.r_[starts, len(keys)])  # triangles per undirected edge
        self.pairs = np.stack([order[:-1][same], order[1:][same]], axis=1)
        # which pairs are the two sides of a manifold edge (used exactly twice)
        use_of_pair = np.repeat(self.uses, self.uses)[1:][same] if n else np.zeros(0, int)
        self.manifold = use_of_pair == 2
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        self.same_direction = self.tails[i] == self.tails[j]

    def head_corner(self, c: np.ndarray) -> np.ndarray:
        return c + np.where(c % 3 == 2, -2, 1)

    def fans_per_vertex(self, m: int) -> np.ndarray:
        """How many fans (sets of triangles joined through edges at the vertex) meet at
        each vertex: corners of one vertex are linked across every shared edge."""
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        same = self.same_direction
        if self.manifold.all() and not same.any():  # no edge of 3+ triangles, oriented
            return self._oriented_fans_per_vertex(i, j, m)
        hi, hj = self.head_corner(i), self.head_corner(j)
        n_corners = 3 * self.n_faces
        rows = np.concatenate([i, hi])
        cols = np.concatenate([np.where(same, j, hj), np.where(same, hj, j)])
        n_labels, labels = _connected(rows, cols, n_corners)
        vertex_of_label = np.zeros(n_labels, dtype=np.int64)
        vertex_of_label[labels] = self.tails
        return np.bincount(vertex_of_label, minlength=m)

    def _oriented_fans_per_vertex(self, i: np.ndarray, j: np.ndarray, m: int) -> np.ndarray:
        """:meth:`fans_per_vertex` when no edge has more than two triangles and those two
        traverse it in opposite directions (``i``, ``j``: the pairs of twin half-edges).

        The corner after corner c around its vertex is then ``around(c) =
        head_corner(twin(c))`` (c itself where c's outgoing edge is a boundary edge): a
        fan is a cycle of ``around``, or a path from a corner without predecessor to a
        fixed point. Pointer doubling: after s steps ``jump = around^(2^s)`` and
        ``label[c]`` is the minimum over ``c, around(c), ..., around^(2^s - 1)(c)``; once
        ``2^s`` reaches the longest fan (at most the corners of one vertex), a corner is on
        a path when ``jump`` took it to a fixed point, and each cycle has exactly one corner
        equal to its label. Fans = path starts + cycles.
        """
        n_corners = 3 * self.n_faces
        corner = np.arange(n_corners)
        twin = np.full(n_corners, -1, dtype=np.int64)
        twin[i], twin[j] = j, i
        shared = twin >= 0
        jump = np.where(shared, self.head_corner(twin), corner)
        has_predecessor = np.zeros(n_corners, dtype=bool)
        has_predecessor[jump[shared]] = True
        label = corner.copy()
        longest = int(np.bincount(self.tails, minlength=m).max())
        for _ in range(max(1, longest - 1).bit_length()):
            np.minimum(label, label[jump], out=label)
            jump = jump[jump]
        cycle_start = shared[jump] & (label == corner)
        return np.bincount(self.tails[~has_predecessor | cycle_start], minlength=m)

    @cached_property
    def orientation(self):
        """Consistent orientation through the manifold edges, by the orientation double
        cover: node f (triangle f as given) and node n + f (f flipped); across an edge
        two triangles must traverse in opposite directions. Returns ``flip`` (bool, n):
        the flips that orient every component like its lowest-numbered triangle,
        ``component`` (n,: the lowest triangle of each triangle's component) and
        ``orientable`` (n, bool, indexed by component)."""
        n = self.n_faces
        i, j = (self.pairs[self.manifold, k] // 3 for k in (0, 1))
        flip_pair = self.same_direction[self.manifold]
        rows = np.concatenate([i, i + n])
        cols = np.concatenate([np.where(flip_pair, j + n, j), np.where(flip_pair, j, j + n)])
        _, labels = _connected(rows, cols, 2 * n)
        lowest = np.full(2 * n, 2 * n, dtype=np.int64)
        np.minimum.at(lowest, labels, np.arange(2 * n))
        as_given, flipped = lowest[labels[:n]], lowest[labels[n:]]
        component = np.minimum(as_given, flipped)  # its lowest node: a triangle number
        orientable = np.ones(n, dtype=bool)
        orientable[component[as_given == flipped]] = False
        return flipped < as_given, component, orientable


def _orientation_problems(half: _HalfEdges) -> tuple[int, int]:
    """``(inconsistent, non_orientable)``: the fewest triangles whose flip makes each
    orientable component consistently oriented, and the number of components that
    cannot be oriented at all.

    When every manifold edge is already traversed in opposite directions by its two
    triangles, the given orientation is consistent (so every component is orientable) and
    the double cover is not built.
    """
    if not np.any(half.same_direction[half.manifold]):
        return 0, 0
    flip, component, orientable = half.orientation
    size = np.bincount(component, minlength=len(orientable))
    n_flipped = np.bincount(component, weights=flip, minlength=len(orientable))
    fewest = np.minimum(n_flipped, size - n_flipped)
    return int(fewest[orientable].sum()), int(np.count_nonzero(~orientable))


def _orientation_flips(vertices: np.ndarray, faces: np.ndarray,
                       half: _HalfEdges) -> np.ndarray:
    """Which triangles to flip for a consistent orientation: outward (positive signed
    volume) for a closed component, with the fewest flips for an open one. Triangles of
    non-orientable components are left as they are."""
    flip, component, orientable = half.orientation
    k = len(orientable)
    size = np.bincount(component, minlength=k)
    n_flipped = np.bincount(component, weights=flip, minlength=k)
    open_component = np.zeros(k, dtype=bool)
    open_component[component[_single_use_half_edges(half) // 3]] = True
    scale = _coordinate_scale(vertices)
    v0, v1, v2 = (vertices[faces[:, i]] / scale for i in range(3))
    signed = np.einsum("ij,ij->i", v0, np.cross(v1, v2)) * np.where(flip, -1.0, 1.0)
    volume = np.bincount(component, weights=signed, minlength=k)
    reverse = np.where(open_component, n_flipped > size - n_flipped, volume < 0)
    return (flip ^ reverse[component]) & orientable[component]


def _single_use_half_edges(half: _HalfEdges) -> np.ndarray:
    """The half-edges of boundary edges (used by one triangle)."""
    used_twice_or_more = np.zeros(3 * half.n_faces, dtype=bool)
    used_twice_or_more[half.pairs.ravel()] = True
    return np.flatnonzero(~used_twice_or_more)


def enclosed_volume(vertices: np.ndarray, faces: np.ndarray, name: str = "mesh") -> float:
    """Volume enclosed by a closed, consistently oriented triangle mesh (divergence theorem).

    ``V = |sum_f v0 . (v1 x v2)| / 6`` over the triangles ``f = (v0, v1, v2)``.

    Parameters
    ----------
    vertices : ndarray of shape (m, 3)
    faces : ndarray of shape (n, 3)
    name : str, default="mesh"
        Quoted in the error message.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If the mesh is open (some edge does not belong to exactly two triangles), or
        inconsistently oriented (some edge is traversed in the same direction by both
        of its triangles): the sum above is then not a volume (flipping every other
        triangle of a sphere gives nearly 0).
    """
    faces = np.asarray(faces, dtype=np.int64)
    half = _HalfEdges(faces, len(vertices))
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
    v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
    return float(abs(np.einsum("ij,ij->", v0, np.cross(v1, v2))) / 6.0)


def _connected(rows: np.ndarray, cols: np.ndarray, size: int):
    """``(n_labels, labels)`` of the connected components of the graph on ``size`` nodes
    with the links ``rows[i] - cols[i]`` (weak components of the directed links, which
    scipy finds without symmetrizing the matrix)."""
    graph = sp.csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(size, size))
    return connected_components(graph, directed=True, connection="weak")


def _component_labels(faces: np.ndarray, m: int):
    """Connected-component label of every vertex through the triangles' edges."""
    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    return _connected(rows, cols, m)[1]


def _duplicate_face_mask(faces: np.ndarray) -> np.ndarray:
    """True for each triangle whose vertex set already appeared in an earlier triangle."""
    keys = np.sort(faces, axis=1).astype(np.int64, copy=False)
    size = int(keys.max(initial=0)) + 1
    if size <= 2**21:  # one int64 key per vertex set: (i m + j) m + k < 2**63
        keys = ((keys[:, 0] * size + keys[:, 1]) * size + keys[:, 2])[:, None]
        order = np.argsort(keys[:, 0])
    else:
        order = np.lexsort(keys.T[::-1])
    ordered = keys[order]
    starts = np.ones(len(faces), dtype=bool)
    starts[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    # the sort need not be stable: the first of equal vertex sets is the lowest index
    mask = np.ones(len(faces), dtype=bool)
    mask[np.minimum.reduceat(order, np.flatnonzero(starts))] = False
    return mask


def validate_mesh(mesh: TriMesh) -> MeshReport:
    """List every defect of ``mesh``; never raises for the mesh's content.

    Parameters
    ----------
    mesh : TriMesh or mesh-like
        A :class:`TriMesh`, or anything :func:`sklearn_gsgw.io.as_mesh` accepts
        (``(vertices, faces)``, a dict, a path, a trimesh / pyvista / meshio object).

    Returns
    -------
    MeshReport
        ``problems`` lists, with counts: empty mesh, NaN/inf coordinates,
        negative or out-of-range face indices, zero-area triangles (including
        triangles that repeat a vertex), duplicate triangles (same vertex set),
        exact duplicate vertices, unreferenced vertices, non-manifold edges (used
        by more than 2 triangles), non-manifold vertices (whose triangles form
        several fans that share only the vertex, such as two spheres touching at
        one point), inconsistently oriented triangles, non-orientable components
        and more than one connected component. Open boundaries are not a problem.

    Notes
    -----
    Orientation: two triangles that share an edge are consistently oriented when
    they traverse it in opposite directions (``(a, b, c)`` and ``(b, a, d)``).
    The orientation is propagated through the edges used by exactly two
    triangles on the orientation double cover (node ``f`` for triangle f as
    given, node ``n + f`` for f flipped, linked so that consistent neighbours
    share a component); a component of triangles is orientable when f and
    ``n + f`` fall in different components, and the reported count is the
    smaller of the two ways to make it consistent.

    Non-manifold vertices: the corners of a vertex are linked across each edge
    they share; a vertex whose corners fall in more than one group (fan) is
    non-manifold. When every edge has at most two triangles, traversed in opposite
    directions (the usual case), the fans are the cycles and paths of the rotation
    around each vertex and are counted by pointer doubling; otherwise by connected
    components of the corner graph.

    All checks are vectorized (sorting, pointer doubling and up to three sparse
    connected-components passes), O((m + n) log(m + n)) for m vertices and n
    triangles.
    """
    mesh = _as_trimesh(mesh)
    vertices, faces, m = mesh.vertices, mesh.faces, mesh.n_vertices
    if m == 0 or mesh.n_faces == 0:
        return MeshReport(mesh.name, m, mesh.n_faces, (MeshProblem("empty", 1),))
    counts = {}
    finite_rows = np.isfinite(vertices).all(axis=1)
    counts["non_finite_vertices"] = m - int(finite_rows.sum())
    index_ok = ((faces >= 0) & (faces < m)).all(axis=1)
    counts["invalid_indices"] = mesh.n_faces - int(index_ok.sum())
    good = faces[index_ok]

    geometric = counts["non_finite_vertices"] == 0
    min_angle = area = None
    if geometric:
        geometry = _FaceGeometry(vertices, good)
        degenerate = geometry.degenerate()
        counts["degenerate_faces"] = int(degenerate.sum())
        counts["duplicate_vertices"] = int(np.count_nonzero(_duplicate_groups(vertices)
                                                            != np.arange(m)))
        if (~degenerate).any():
            min_angle = geometry.min_angle_degrees(~degenerate)
        area = geometry.area()
    duplicate_faces = _duplicate_face_mask(good)
    counts["duplicate_faces"] = int(duplicate_faces.sum())

    referenced = np.zeros(m, dtype=bool)
    referenced[good.ravel()] = True
    counts["unreferenced_vertices"] = m - int(referenced.sum())

    # edges of distinct triangles: a repeated triangle is a duplicate, not a non-manifold fin
    proper = good[(good[:, 0] != good[:, 1]) & (good[:, 1] != good[:, 2])
                  & (good[:, 2] != good[:, 0]) & ~duplicate_faces]
    edge_use = np.zeros(0, dtype=np.int64)
    if len(proper):
        half = _HalfEdges(proper, m)
        edge_use = half.uses
        counts["non_manifold_edges"] = int(np.count_nonzero(edge_use > 2))
        counts["non_manifold_vertices"] = int(np.count_nonzero(half.fans_per_vertex(m) > 1))
        counts["inconsistent_orientation"], counts["non_orientable"] = (
            _orientation_problems(half))
    labels = _component_labels(good, m)
    n_components = len(np.unique(labels[referenced]))
    if n_components > 1:
        counts["components"] = n_components

    problems = tuple(
        MeshProblem(kind, counts[kind]) for kind in _PROBLEM_PHRASES if counts.get(kind, 0) > 0
    )
    return MeshReport(
        mesh.name, m, mesh.n_faces, problems,
        n_components=n_components,
        n_boundary_edges=int(np.count_nonzero(edge_use == 1)),
        min_angle=min_angle,
        surface_area=area,
    )


# --------------------------------------------------------------------------------------
# Repair
# --------------------------------------------------------------------------------------

def repair_mesh(mesh: TriMesh) -> tuple[TriMesh, MeshReport]:
    """Fix the repairable defects of ``mesh`` and report every change.

    In this order: exact duplicate vertices are merged into their first
    occurrence; zero-area triangles (including those that now repeat a vertex)
    and duplicate triangles are removed; only the connected component with the
    most triangles is kept (ties: the one with the lowest vertex index); if the
    triangles are then inconsistently oriented, they are reoriented (``(a, b, c)``
    becomes ``(c, b, a)``) consistently: outward, to a positive enclosed volume,
    when the surface is closed, and with the fewest flips when it is open;
    unreferenced vertices are dropped. Surviving vertices keep their original
    relative order.

    Parameters
    ----------
    mesh : TriMesh or mesh-like
        As in :func:`validate_mesh`.

    Returns
    -------
    repaired : TriMesh
        ``mesh`` itself when nothing needed repair.
    report : MeshReport
        The problems found in ``mesh``, the changes (``repairs``), the old->new
        ``vertex_map`` and the facts of the repaired mesh. It is also logged at INFO
        level (the estimators warn with a ``MeshRepairWarning`` instead).

    Raises
    ------
    ValueError
        If the mesh is empty, has NaN/inf coordinates or out-of-range face
        indices: that is corrupt data, not something to repair by guessing.
    """
    mesh = _as_trimesh(mesh)
    repaired, report, _ = _repair(mesh, validate_mesh(mesh))
    return repaired, report


def _repair(mesh: TriMesh, found: MeshReport) -> tuple[TriMesh, MeshReport, MeshReport]:
    """:func:`repair_mesh` given the validation report ``found`` of ``mesh``; also returns
    the validation report of the repaired mesh (``found`` itself when nothing changed)."""
    if not {p.kind for p in found.problems} & REPAIRABLE:
        if not found.is_valid:
            logger.info("%s: nothing repairable; %s", mesh.name, found.problem_summary())
        else:
            logger.info("%s: valid, nothing to repair", mesh.name)
        return mesh, found, found
    if any(p.kind in _CORRUPT for p in found.problems):
        unrepairable = ", ".join(str(p) for p in found.problems if not p.repairable)
        raise ValueError(f"{mesh.name}: {unrepairable}; cannot repair corrupt mesh data")

    vertices, faces, m = mesh.vertices, mesh.faces, mesh.n_vertices
    repairs = {}
    first = _duplicate_groups(vertices)
    repairs["merged_duplicate_vertices"] = int(np.count_nonzero(first != np.arange(m)))
    faces = first[faces]

    degenerate = _FaceGeometry(vertices, faces).degenerate()
    repairs["removed_degenerate_faces"] = int(degenerate.sum())
    faces = faces[~degenerate]
    duplicate = _duplicate_face_mask(faces)
    repairs["removed_duplicate_faces"] = int(duplicate.sum())
    faces = faces[~duplicate]
    if len(faces) == 0:
        raise ValueError(f"{mesh.name}: all {mesh.n_faces} triangles are degenerate")

    labels = _component_labels(faces, m)
    face_labels = labels[faces[:, 0]]
    faces_per_label = np.bincount(face_labels, minlength=labels.max() + 1)
    keep_label = int(np.argmax(faces_per_label))  # first maximum: lowest label
    repairs["removed_components"] = int(np.count_nonzero(faces_per_label)) - 1
    in_kept = face_labels == keep_label
    repairs["removed_component_faces"] = int(np.count_nonzero(~in_kept))
    faces = faces[in_kept]
    half = _HalfEdges(faces, m)
    if _orientation_problems(half)[0]:
        flip = _orientation_flips(vertices, faces, half)
        repairs["reoriented_faces"] = int(np.count_nonzero(flip))
        faces = np.where(flip[:, None], faces[:, ::-1], faces)

    kept = np.zeros(m, dtype=bool)
    kept[faces.ravel()] = True
    new_index = np.where(kept, np.cumsum(kept) - 1, -1)
    vertex_map = new_index[first]
    repairs["removed_vertices"] = int(np.count_nonzero(vertex_map < 0))
    repaired = TriMesh(vertices[kept], new_index[faces], mesh.name)

    repairs = {kind: n for kind, n in repairs.items() if n}
    after = validate_mesh(repaired)
    vertex_map.flags.writeable = False
    report = MeshReport(
        mesh.name, repaired.n_vertices, repaired.n_faces, found.problems, repairs,
        vertex_map=vertex_map if repairs.keys() & {"merged_duplicate_vertices",
                                                   "removed_vertices"} else None,
        n_components=after.n_components, n_boundary_edges=after.n_boundary_edges,
        min_angle=after.min_angle, surface_area=after.surface_area,
    )
    logger.info(
        "%s: repaired (%s): %s; now %d vertices, %d triangles",
        mesh.name, found.problem_summary(), report.repair_summary(),
        repaired.n_vertices, repaired.n_faces,
    )
    return repaired, report, after


def check_mesh(mesh: TriMesh, on_invalid: str = "raise") -> tuple[TriMesh, MeshReport]:
    """Validate ``mesh`` and either raise on defects or repair them.

    Parameters
    ----------
    mesh : TriMesh or mesh-like
        As in :func:`validate_mesh`.
    on_invalid : {"raise", "repair"}, default="raise"
        ``"raise"``: any defect raises a ValueError naming the mesh and each
        problem with its count. ``"repair"``: :func:`repair_mesh` fixes what it
        can; defects it cannot fix (corrupt data, non-manifold edges or vertices, a
        non-orientable surface) still raise.

    Returns
    -------
    mesh : TriMesh
        The input object itself when it is a valid TriMesh (a valid mesh-like input is
        returned as its TriMesh), else the repaired mesh.
    report : MeshReport
        No problems and no repairs when the input is valid.

    Raises
    ------
    ValueError
        E.g. ``"capitate.vtk: 12 duplicate vertices, 3 zero-area triangles; pass
        on_invalid='repair' to fix them"``.
    """
    mesh = _as_trimesh(mesh)
    if on_invalid not in ("raise", "repair"):
        raise ValueError(f"on_invalid must be 'raise' or 'repair', got {on_invalid!r}")
    report = validate_mesh(mesh)
    if report.is_valid:
        return mesh, report
    if on_invalid == "raise":
        raise ValueError(f"{mesh.name}: {report.problem_summary()}; "
                         f"{_repair_hint(report.problems)}")
    repaired, repair_report, remaining = _repair(mesh, report)
    if not remaining.is_valid:
        done = repair_report.repair_summary()
        raise ValueError(
            f"{mesh.name}: {remaining.problem_summary()}"
            + (f" remain after repair ({done})" if done else "")
            + "; these cannot be repaired automatically"
        )
    return repaired, repair_report


def _repair_hint(problems, *, fix: str = "pass on_invalid='repair' to fix them",
                others: str = "on_invalid='repair' fixes the others") -> str:
    """What to do about ``problems`` (:class:`MeshProblem` s): ``fix`` when repair fixes all
    of them, else which cannot be repaired, and ``others`` when repair fixes the rest."""
    fixable = [p for p in problems if p.repairable]
    if len(fixable) == len(problems):
        return fix
    unfixable = ", ".join(p.kind.replace("_", " ") for p in problems if not p.repairable)
    hint = f"{unfixable} cannot be repaired automatically"
    if fixable and not any(p.kind in _CORRUPT for p in problems):
        hint += f"; {others}"  # repair refuses corrupt data outright
    return hint
