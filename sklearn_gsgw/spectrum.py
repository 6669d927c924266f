"""Laplace-Beltrami spectra: the :class:`Spectrum` value, the operators and :class:`LBOSpectrum`.

Sign convention: ``W = -igl.cotmatrix(V, F)`` is the symmetric positive
semi-definite cotangent stiffness matrix (libigl's ``cotmatrix`` itself is
negative semi-definite) and ``A`` the lumped (diagonal) mass matrix, so that
``W phi = lambda A phi`` has eigenvalues ``0 = lambda_1 <= lambda_2 <= ...``
and eigenvectors that are A-orthonormal, ``Phi^T A Phi = I`` (not Euclidean
orthonormal). On an open surface (the cut ulna shaft) this is the natural
Neumann problem.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, replace
from functools import partial
from numbers import Integral

import igl
import numpy as np
import scipy.sparse as sp
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions

from ._cache import cached, mesh_digest
from ._parallel import parallel_map
from .mesh import TriMesh, enclosed_volume
from .solvers import SOLVERS, solve_eigenpairs

__all__ = [
    "Spectrum",
    "SpectrumSummary",
    "LBOSpectrum",
    "compute_spectrum",
    "laplace_beltrami_operators",
]

MASS_TYPES = {
    "voronoi": igl.MASSMATRIX_TYPE_VORONOI,
    "barycentric": igl.MASSMATRIX_TYPE_BARYCENTRIC,
}
LAPLACIANS = ("cotan", "intrinsic_delaunay")

#: ``lambda * area`` at or below this counts as a zero eigenvalue (a connected component).
ZERO_EIGENVALUE_TOL = 1e-6

#: Smallest triangle angle (degrees) that ``laplacian="intrinsic_delaunay"`` accepts. Below it
#: the edge-flip test is decided by round-off, and libigl's flip loop was seen not to end
#: (memory grew past 16 GB) at 4e-8 degrees; needle triangles of real scans (0.7 degrees) pass.
MIN_INTRINSIC_DELAUNAY_ANGLE = 1e-4


def _readonly(array) -> np.ndarray:
    """A read-only float64 array that no one else can write: ``array`` itself if it
    already is one (it owns its data and is frozen), else a frozen copy."""
    if (isinstance(array, np.ndarray) and array.dtype == np.float64 and array.base is None
            and not array.flags.writeable):
        return array
    array = np.array(array, dtype=np.float64, copy=True)
    array.flags.writeable = False
    return array


def _set_frozen_state(obj, state: dict) -> None:
    """Unpickle a frozen container: its arrays are fresh copies, ours alone, so they are
    frozen in place rather than copied again."""
    for field, value in state.items():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
        object.__setattr__(obj, field, value)


@dataclass(frozen=True, eq=False, repr=False)
class Spectrum:
    """The first k Laplace-Beltrami eigenpairs of one mesh.

    Parameters
    ----------
    eigenvalues : ndarray of shape (k,)
        Ascending eigenvalues lambda_1 <= ... <= lambda_k of ``W phi = lambda A phi``;
        round-off negatives are clipped to 0.
    eigenvectors : ndarray of shape (m, k)
        A-orthonormal eigenvectors: ``Phi.T @ (vertex_areas[:, None] * Phi) = I``.
    vertex_areas : ndarray of shape (m,)
        Diagonal a of the lumped mass matrix A.
    name : str
        Name of the mesh the spectrum belongs to.
    mesh : TriMesh or None
        The mesh (after any area normalization) the operators were built on.
    """

    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    vertex_areas: np.ndarray
    name: str = "mesh"
    mesh: TriMesh | None = None

    def __post_init__(self):
        object.__setattr__(self, "eigenvalues", _readonly(self.eigenvalues))
        object.__setattr__(self, "eigenvectors", _readonly(self.eigenvectors))
        object.__setattr__(self, "vertex_areas", _readonly(self.vertex_areas))
        k, m = self.eigenvalues.shape[0], self.vertex_areas.shape[0]
        if self.eigenvalues.ndim != 1 or self.eigenvectors.shape != (m, k):
            raise ValueError(
                f"{self.name}: inconsistent spectrum shapes: eigenvalues {self.eigenvalues.shape}, "
                f"eigenvectors {self.eigenvectors.shape}, vertex_areas {self.vertex_areas.shape}"
            )

    def __setstate__(self, state):
        _set_frozen_state(self, state)

    @property
    def n_eigs(self) -> int:
        """Number of eigenpairs k."""
        return int(self.eigenvalues.shape[0])

    @property
    def n_vertices(self) -> int:
        """Number of mesh vertices m."""
        return int(self.vertex_areas.shape[0])

    @property
    def total_area(self) -> float:
        """Total surface area, the sum of the vertex areas."""
        return float(self.vertex_areas.sum())

    def truncate(self, k: int) -> Spectrum:
        """Return the spectrum of the first ``k`` eigenpairs (``1 <= k <= n_eigs``)."""
        if int(k) != k or not 1 <= k <= self.n_eigs:
            raise ValueError(
                f"{self.name}: cannot truncate a spectrum of {self.n_eigs} eigenpairs to {k!r}"
            )
        k = int(k)
        if k == self.n_eigs:
            return self
        return Spectrum(self.eigenvalues[:k], self.eigenvectors[:, :k], self.vertex_areas,
                        self.name, self.mesh)

    def summarize(self, *, volume: bool = False) -> SpectrumSummary:
        """The ``O(k)`` numbers of this spectrum that the global descriptors use.

        Parameters
        ----------
        volume : bool, default=False
            Also compute the volume enclosed by :attr:`mesh` (needs a closed mesh).

        Returns
        -------
        SpectrumSummary
            With ``area_moments = sum_j a_j phi_l(j)**2`` and
            ``cubed_area_moments = sum_j a_j**3 phi_l(j)**2``, each of shape (k,).
        """
        a = self.vertex_areas
        enclosed = None
        if volume:
            if self.mesh is None:
                raise ValueError(f"{self.name}: the volume needs the mesh, but the spectrum "
                                 "has none")
            enclosed = enclosed_volume(self.mesh.vertices, self.mesh.faces, self.name)
        moments = _weighted_squares(self.eigenvectors, np.column_stack([a, a**3]))
        return SpectrumSummary(
            eigenvalues=self.eigenvalues,
            area_moments=moments[:, 0],
            cubed_area_moments=moments[:, 1],
            total_area=self.total_area,
            n_vertices=self.n_vertices,
            name=self.name,
            volume=enclosed,
        )

    def __repr__(self) -> str:
        return f"Spectrum(name={self.name!r}, n_eigs={self.n_eigs}, n_vertices={self.n_vertices})"


def _weighted_squares(phi: np.ndarray, weights: np.ndarray, rows: int = 2048) -> np.ndarray:
    """``(phi**2).T @ weights``, shape (k, w), one pass over ``phi`` in blocks of rows
    (the temporary, ``rows * k`` floats, stays in cache: 1.6x faster than 8192 rows)."""
    out = np.zeros((phi.shape[1], weights.shape[1]))
    for start in range(0, phi.shape[0], rows):
        block = phi[start:start + rows]
        out += np.square(block).T @ weights[start:start + rows]
    return out


@dataclass(frozen=True, eq=False, repr=False)
class SpectrumSummary:
    """What the global descriptors need of one spectrum: ``O(k)`` numbers, no eigenvectors.

    Every global descriptor but SIHKS is a function of the eigenvalues, the area, the
    vertex count and two moments of each eigenvector:

    - ``area_moments[l] = sum_j a_j phi_l(j)**2`` (``= 1`` for A-orthonormal ``phi``;
      HKS, WKS use ``area_moments / A``),
    - ``cubed_area_moments[l] = sum_j a_j**3 phi_l(j)**2`` (GSGW: ``c_l = sum_j a_j w_j
      phi_l(j)**2`` is this for ``w_j = a_j**2``, and this divided by ``(A/m)**2`` for
      the normalized weights ``(a_j / mean(a))**2``).

    Descriptors accept lists of summaries wherever they accept spectra, so a batch of
    ``N`` meshes can be kept, searched over and re-described in ``O(N k)`` memory:
    ``LBOSpectrum().map_spectra(meshes, Spectrum.summarize)``.

    Parameters
    ----------
    eigenvalues : ndarray of shape (k,)
    area_moments : ndarray of shape (k,)
    cubed_area_moments : ndarray of shape (k,)
    total_area : float
        ``A = sum_j a_j``.
    n_vertices : int
        ``m``.
    name : str
    volume : float or None, default=None
        Enclosed volume, when it was asked for (Shape-DNA's volume normalization).
    """

    eigenvalues: np.ndarray
    area_moments: np.ndarray
    cubed_area_moments: np.ndarray
    total_area: float
    n_vertices: int
    name: str = "mesh"
    volume: float | None = None

    def __post_init__(self):
        for field in ("eigenvalues", "area_moments", "cubed_area_moments"):
            object.__setattr__(self, field, _readonly(getattr(self, field)))
        k = self.eigenvalues.shape[0]
        if not (self.eigenvalues.ndim == 1 and self.area_moments.shape == (k,)
                and self.cubed_area_moments.shape == (k,)):
            raise ValueError(
                f"{self.name}: inconsistent summary shapes: eigenvalues {self.eigenvalues.shape}"
                f", moments {self.area_moments.shape} and {self.cubed_area_moments.shape}"
            )

    def __setstate__(self, state):
        _set_frozen_state(self, state)

    @property
    def n_eigs(self) -> int:
        """Number of eigenvalues k."""
        return int(self.eigenvalues.shape[0])

    def truncate(self, k: int) -> SpectrumSummary:
        """The summary of the first ``k`` eigenpairs (``1 <= k <= n_eigs``)."""
        if int(k) != k or not 1 <= k <= self.n_eigs:
            raise ValueError(
                f"{self.name}: cannot truncate a summary of {self.n_eigs} eigenpairs to {k!r}"
            )
        if k == self.n_eigs:
            return self
        return replace(self, eigenvalues=self.eigenvalues[:k],
                       area_moments=self.area_moments[:k],
                       cubed_area_moments=self.cubed_area_moments[:k])

    def unit_area(self) -> SpectrumSummary:
        """The summary of the same surface scaled to unit area (no new eigen-solve).

        Scaling by ``s = A**-1/2`` maps ``lambda -> A lambda``, ``a -> a / A`` and
        ``phi -> sqrt(A) phi``, so ``area_moments`` stay and ``cubed_area_moments``
        become ``cubed_area_moments / A**2``; the volume becomes ``V / A**1.5``.
        """
        area = self.total_area
        return replace(self, eigenvalues=self.eigenvalues * area,
                       cubed_area_moments=self.cubed_area_moments / area**2, total_area=1.0,
                       volume=None if self.volume is None else self.volume / area**1.5)

    def __repr__(self) -> str:
        return (f"SpectrumSummary(name={self.name!r}, n_eigs={self.n_eigs}, "
                f"n_vertices={self.n_vertices})")


def laplace_beltrami_operators(mesh: TriMesh, *, mass: str = "voronoi", laplacian: str = "cotan"):
    """Stiffness ``W`` and lumped mass diagonal ``a`` of ``mesh``.

    Parameters
    ----------
    mesh : TriMesh
    mass : {"voronoi", "barycentric"}, default="voronoi"
        ``igl.massmatrix`` type: mixed Voronoi areas (Meyer et al. 2003, the
        paper's choice) or one third of the incident triangle areas.
    laplacian : {"cotan", "intrinsic_delaunay"}, default="cotan"
        ``W = -igl.cotmatrix(V, F)``, or the cotangent matrix of the intrinsic
        Delaunay triangulation of the same surface
        (``igl.intrinsic_delaunay_cotmatrix``), whose weights are non-negative
        and robust to needle triangles. The mass matrix is built on the input
        triangles in both cases. The intrinsic Delaunay flips need triangles whose
        smallest angle is at least ``MIN_INTRINSIC_DELAUNAY_ANGLE`` (1e-4 degrees, a
        scale-invariant bound); a mesh with a flatter triangle is refused.

    Returns
    -------
    W : scipy.sparse.csr_matrix of shape (m, m)
        Symmetric positive semi-definite, ``W @ 1 = 0``:
        ``W_ij = -(cot alpha_ij + cot beta_ij) / 2`` for each edge ``ij``.
    a : ndarray of shape (m,)
        Vertex areas, the diagonal of ``A``; ``a.sum()`` is the surface area.

    Raises
    ------
    ValueError
        With ``laplacian="intrinsic_delaunay"``, if a triangle has an angle below
        ``MIN_INTRINSIC_DELAUNAY_ANGLE`` degrees (the message names the mesh, the
        triangle and its angle).
    """
    if mass not in MASS_TYPES:
        raise ValueError(f"mass must be one of {sorted(MASS_TYPES)}, got {mass!r}")
    if laplacian not in LAPLACIANS:
        raise ValueError(f"laplacian must be one of {LAPLACIANS}, got {laplacian!r}")
    V, F = mesh.vertices, mesh.faces
    if laplacian == "cotan":
        L = igl.cotmatrix(V, F)
    else:
        _check_flippable(mesh)
        L = igl.intrinsic_delaunay_cotmatrix(V, F)[0]
    W = sp.csr_matrix(-L)
    W = ((W + W.T) * 0.5).tocsr()  # exact symmetry; libigl's is symmetric up to round-off
    a = np.asarray(igl.massmatrix(V, F, MASS_TYPES[mass]).diagonal(), dtype=np.float64)
    return W, a


def _smallest_angle(vertices, faces) -> tuple[float, int]:
    """Smallest interior angle of the triangles (degrees) and its triangle's index."""
    corners = vertices[faces]
    smallest = np.full(faces.shape[0], np.pi)
    for corner in range(3):
        u = corners[:, (corner + 1) % 3] - corners[:, corner]
        w = corners[:, (corner + 2) % 3] - corners[:, corner]
        angle = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
        np.minimum(smallest, angle, out=smallest)
    face = int(np.argmin(smallest))
    return float(np.degrees(smallest[face])), face


def _check_flippable(mesh: TriMesh) -> None:
    """Refuse triangles too flat for the intrinsic Delaunay flips (scale-invariant)."""
    angle, face = _smallest_angle(mesh.vertices, mesh.faces)
    if not angle >= MIN_INTRINSIC_DELAUNAY_ANGLE:
        raise ValueError(
            f"{mesh.name}: laplacian='intrinsic_delaunay' needs triangles with angles of at "
            f"least {MIN_INTRINSIC_DELAUNAY_ANGLE:g} degrees, but triangle {face} has a minimum "
            f"angle of {angle:.3g} degrees; remove the near-degenerate triangles (e.g. collapse "
            "their shortest edge) or use laplacian='cotan'"
        )


def compute_spectrum(
    mesh: TriMesh,
    n_eigs: int = 31,
    *,
    mass: str = "voronoi",
    laplacian: str = "cotan",
    normalize_area: bool = False,
    solver: str = "auto",
    on_invalid: str = "raise",
) -> Spectrum:
    """First ``n_eigs`` verified eigenpairs of ``W phi = lambda A phi`` for one mesh.

    Parameters
    ----------
    mesh : TriMesh
        A valid mesh (see :func:`sklearn_gsgw.mesh.check_mesh`); used as is.
    n_eigs : int, default=31
        Number of eigenpairs k, including ``lambda_1 = 0``.
    mass, laplacian : str
        Operators, see :func:`laplace_beltrami_operators`.
    normalize_area : bool, default=False
        Scale the mesh by ``1 / sqrt(area)`` (about the origin) before solving,
        so that it has unit area and the eigenvalues are scale-invariant.
        Otherwise scaling a mesh by ``s`` scales the eigenvalues by ``1 / s**2``.
    solver : {"auto", "cholespy", "superlu"}, default="auto"
        Factorization backend tried first, see :mod:`sklearn_gsgw.solvers`.
    on_invalid : {"raise", "repair"}, default="raise"
        What to do when more than one eigenvalue is zero (several connected
        components): raise a ValueError, or only warn with "repair".

    Returns
    -------
    Spectrum
        ``eigenvalues`` (k,) ascending with round-off negatives clipped to 0,
        ``eigenvectors`` (m, k) with ``Phi^T A Phi = I`` and the sign of each
        column fixed so that its largest-magnitude entry is positive,
        ``vertex_areas`` (m,) and ``mesh`` (the area-normalized mesh when
        ``normalize_area``).
    """
    params = {"n_eigs": int(n_eigs), "mass": mass, "laplacian": laplacian,
              "normalize_area": bool(normalize_area), "solver": solver, "on_invalid": on_invalid}
    return _spectrum_of_mesh(mesh, params, memory=None)


def _spectrum_of_mesh(mesh: TriMesh, params: dict, memory, name: str | None = None) -> Spectrum:
    """Solve (or fetch from ``memory``, keyed by mesh content) and wrap as a Spectrum
    named ``name`` (default: the mesh's name)."""
    solve = cached(memory, _eigenpairs, ignore=("vertices", "faces", "name"))
    values, vectors, areas, scale = solve(
        mesh_digest(mesh.vertices, mesh.faces), mesh.vertices, mesh.faces, params["n_eigs"],
        params["mass"], params["laplacian"], params["normalize_area"], params["solver"],
        params["on_invalid"], mesh.name,
    )
    if scale != 1.0:
        mesh = mesh.with_vertices(mesh.vertices * scale)
    return Spectrum(values, vectors, areas, name or mesh.name, mesh)


def _eigenpairs(digest, vertices, faces, n_eigs, mass, laplacian, normalize_area, solver,
                on_invalid, name):
    """Plain-array core of :func:`compute_spectrum`; cached by ``digest`` and the parameters.

    Returns (eigenvalues, eigenvectors, vertex_areas, scale) where ``scale`` is the
    factor applied to the vertices (1.0 without area normalization).
    """
    mesh = TriMesh(vertices, faces, name)
    W, a = laplace_beltrami_operators(mesh, mass=mass, laplacian=laplacian)
    scale = 1.0
    if normalize_area:
        # cotangent weights are scale-invariant, areas scale with scale**2
        area = float(a.sum())
        scale = 1.0 / np.sqrt(area)
        a = a / area
    result = solve_eigenpairs(W, a, n_eigs, solver=solver, name=name)
    _check_components(result.eigenvalues, float(a.sum()), name, on_invalid)
    return result.eigenvalues, result.eigenvectors, a, scale


def _check_components(eigenvalues, area, name, on_invalid):
    n_zero = int(np.count_nonzero(eigenvalues * area <= ZERO_EIGENVALUE_TOL))
    if n_zero <= 1:
        return
    message = (f"{name}: {n_zero} zero Laplace-Beltrami eigenvalues, so the mesh has "
               f"{n_zero} connected components")
    if on_invalid == "raise":
        raise ValueError(message + "; pass on_invalid='repair' to keep the largest one")
    warnings.warn(message + "; their spectra are interleaved", RuntimeWarning, stacklevel=3)


def _spectrum_of_item(indexed_item, *, params, memory, func=None):
    """Coerce, check and solve one input item, then apply ``func`` (runs inside a joblib worker)."""
    from .io import as_mesh
    from .mesh import check_mesh

    index, item = indexed_item
    mesh = as_mesh(item, name=f"X[{index}]")
    mesh, _ = check_mesh(mesh, on_invalid=params["on_invalid"])
    spectrum = _spectrum_of_mesh(mesh, params, memory,
                                 name=f"X[{index}]" if mesh.name == "mesh" else mesh.name)
    return spectrum if func is None else func(spectrum)


class LBOSpectrum(TransformerMixin, BaseEstimator):
    """Laplace-Beltrami eigenpairs of each mesh: meshes in, :class:`Spectrum` objects out.

    Solves ``W phi = lambda A phi`` with ``W = -cotmatrix`` (positive
    semi-definite) and the lumped mass ``A``, for the first ``n_eigs`` pairs,
    with a shift-invert Krylov method on one sparse factorization per mesh.
    Every result is verified (``||W phi - lambda A phi|| / ((1 + lambda)
    ||A phi||) <= 1e-6`` per pair and ``||Phi^T A Phi - I||_max <= 1e-8``);
    failures retry with a fallback method or raise.

    Parameters
    ----------
    n_eigs : int, default=31
        Number of eigenpairs k, including ``lambda_1 = 0`` (the paper's 31).
    mass : {"voronoi", "barycentric"}, default="voronoi"
        Lumped mass matrix type.
    laplacian : {"cotan", "intrinsic_delaunay"}, default="cotan"
        Cotangent Laplacian of the input triangles, or of their intrinsic
        Delaunay triangulation (robust to needle triangles).
    normalize_area : bool, default=False
        Rescale each mesh to unit surface area before solving, so that spectra
        compare across sizes.
    solver : {"auto", "cholespy", "superlu"}, default="auto"
        Sparse factorization backend; "auto" uses cholespy when installed,
        else SuperLU. The other backend serves as a fallback.
    on_invalid : {"raise", "repair"}, default="raise"
        Passed to :func:`sklearn_gsgw.mesh.check_mesh`; with "repair", a mesh
        that still has several zero eigenvalues only warns.
    n_jobs : int or None, default=None
        Meshes solved in parallel with joblib (BLAS limited to one thread per
        worker). None means 1 unless in a :func:`joblib.parallel_config` context.
    verbose : int, default=0
        ``> 0`` shows a progress bar over meshes.
    memory : None, str, os.PathLike or joblib.Memory, default=None
        Cache of spectra keyed by mesh content (vertex and face bytes, not the
        name) and the spectrum parameters.

    Attributes
    ----------
    n_meshes_seen_ : int
        Number of meshes passed to :meth:`fit` (bookkeeping only; the
        transformer is stateless).

    Examples
    --------
    >>> from sklearn_gsgw import LBOSpectrum, make_icosphere
    >>> spectra = LBOSpectrum(n_eigs=4).fit_transform([make_icosphere(3)])
    >>> spectra[0].eigenvalues.round(2)
    array([0., 2., 2., 2.])
    """

    _parameter_constraints: dict = {
        "n_eigs": [Interval(Integral, 1, None, closed="left")],
        "mass": [StrOptions(set(MASS_TYPES))],
        "laplacian": [StrOptions(set(LAPLACIANS))],
        "normalize_area": ["boolean"],
        "solver": [StrOptions(set(SOLVERS))],
        "on_invalid": [StrOptions({"raise", "repair"})],
        "n_jobs": [Integral, None],
        "verbose": ["verbose"],
        "memory": [None, str, os.PathLike, HasMethods(["cache"])],
    }

    def __init__(
        self,
        n_eigs=31,
        *,
        mass="voronoi",
        laplacian="cotan",
        normalize_area=False,
        solver="auto",
        on_invalid="raise",
        n_jobs=None,
        verbose=0,
        memory=None,
    ):
        self.n_eigs = n_eigs
        self.mass = mass
        self.laplacian = laplacian
        self.normalize_area = normalize_area
        self.solver = solver
        self.on_invalid = on_invalid
        self.n_jobs = n_jobs
        self.verbose = verbose
        self.memory = memory

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X=None, y=None):
        """Validate the parameters; the spectra themselves are computed in :meth:`transform`.

        Parameters
        ----------
        X : list of meshes or None
            Ignored apart from its length.
        y : ignored

        Returns
        -------
        self
        """
        self.n_meshes_seen_ = 0 if X is None else len(X)
        return self

    def transform(self, X):
        """Spectra of the meshes in ``X``, in input order.

        Parameters
        ----------
        X : list of meshes
            Anything :func:`sklearn_gsgw.io.as_mesh` accepts: TriMesh, path,
            ``(V, F)`` tuple, dict, trimesh/pyvista/meshio objects. Item ``i`` is
            named ``"X[i]"`` in error messages unless it carries a name.

        Returns
        -------
        spectra : list of Spectrum, length len(X)

        Notes
        -----
        All ``len(X)`` spectra, eigenvectors included (``8 m k`` bytes each), are
        held at once. When only a reduction of each spectrum is needed (a global
        descriptor), :meth:`map_spectra` keeps just the reductions.
        """
        return self.map_spectra(X)

    def map_spectra(self, X, func=None):
        """Compute the spectrum of each mesh and hand it to ``func`` in the worker.

        Each spectrum is dropped as soon as ``func`` returns, so peak memory is
        that of ``n_jobs`` spectra plus the results, whatever ``len(X)``. The
        descriptors use this to stream meshes into ``O(k)`` numbers per mesh.

        Parameters
        ----------
        X : list of meshes
            As in :meth:`transform`.
        func : callable or None, default=None
            Function of one :class:`Spectrum`; it must be picklable for
            process-based joblib backends (loky, dask). ``None`` returns the
            spectra themselves (:meth:`transform`).

        Returns
        -------
        results : list, length len(X)
            ``[func(spectrum_i) for each mesh i]``, in input order.
        """
        self._validate_params()
        if isinstance(X, (TriMesh, dict, str)) or not hasattr(X, "__len__"):
            raise TypeError(
                f"LBOSpectrum expects a list of meshes, got {type(X).__name__}; wrap a single "
                "mesh in a list"
            )
        params = {name: getattr(self, name) for name in
                  ("n_eigs", "mass", "laplacian", "normalize_area", "solver", "on_invalid")}
        task = partial(_spectrum_of_item, params=params, memory=self.memory, func=func)
        return parallel_map(task, list(enumerate(X)), n_jobs=self.n_jobs, verbose=self.verbose,
                            desc="LBO spectra")

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = False
        tags.input_tags.two_d_array = False
        tags.non_deterministic = False
        return tags

    def _more_tags(self):
        return {"requires_fit": False, "X_types": ["meshes"], "stateless": True}
