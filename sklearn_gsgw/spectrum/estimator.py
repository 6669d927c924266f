"""The entry points of the spectrum stage: :func:`compute_spectrum` for one mesh and the
:class:`LBOSpectrum` transformer for a list of meshes (in parallel, cached).

Both check their parameters against the same constraints (those of :class:`LBOSpectrum`)
and run the per-mesh job of :mod:`sklearn_gsgw.spectrum.job`; :class:`MeshRepairWarning`
is what the transformer warns with for each mesh it repaired.

The module is longer than 500 lines for its docstrings (the parameters, Examples and
References of the public entry points, about two thirds of it); its code, under 200
lines, is one concept, and splitting the two entry points apart would separate
:func:`compute_spectrum` from the constraints it shares with :class:`LBOSpectrum`.
"""

from __future__ import annotations

import os
from functools import partial
from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin

from .._cache import spectrum_cache
from .._parallel import parallel_map
from .._params import HasMethods, Interval, InvalidParameterError, Options, check_params
from .._warnings import warn
from ..io import as_mesh
from ..mesh import TriMesh
from ..solvers import SOLVERS
from ..solvers.backends import backend_order
from .inputs import check_shape_list
from .job import (
    _cache_key,
    _check_operator_defects,
    _renamed,
    _spectrum_of_item,
    _spectrum_of_mesh,
    solve_mesh,
)
from .operators import LAPLACIANS, MASS_TYPES
from .values import Spectrum, SpectrumSummary

__all__ = ["LBOSpectrum", "MeshRepairWarning", "compute_spectrum"]


class MeshRepairWarning(UserWarning):
    """A mesh was repaired (``on_invalid="repair"``) before its spectrum was computed.

    The message names the mesh and what changed; the spectrum keeps the
    :class:`~sklearn_gsgw.mesh.MeshReport` as :attr:`Spectrum.repair_report`, whose
    ``vertex_map`` maps the input vertices to the repaired mesh's when vertices were
    merged or removed (None when only triangles changed).

    See Also
    --------
    sklearn_gsgw.mesh.repair_mesh : What the repair does.

    Examples
    --------
    An icosphere with one triangle given twice:

    >>> import warnings
    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.spectrum import LBOSpectrum
    >>> mesh = make_icosphere(2)
    >>> faces = np.vstack([mesh.faces, mesh.faces[:1]])
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     spectra = LBOSpectrum(n_eigs=4, on_invalid="repair").fit_transform(
    ...         [(mesh.vertices, faces)])
    >>> print(caught[0].message)
    X[0]: the mesh was repaired before its spectrum was computed: 1 duplicate triangle
    removed (now 162 vertices, 320 triangles); its vertices are unchanged
    >>> spectra[0].repair_report.repairs
    {'removed_duplicate_faces': 1}
    """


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
    mesh : TriMesh or mesh-like
        A :class:`TriMesh` or anything :func:`sklearn_gsgw.io.as_mesh` accepts
        (``(vertices, faces)``, a dict, a path, ...). Used as is, never repaired: it
        is validated first (:func:`sklearn_gsgw.mesh.validate_mesh`), and any defect
        that changes or breaks the operators (zero-area or duplicate triangles,
        duplicate or unreferenced vertices, non-manifold edges or vertices, corrupt
        data) raises a ValueError naming the mesh; repair such a mesh first with
        ``check_mesh(mesh, on_invalid="repair")`` or use :class:`LBOSpectrum` with
        ``on_invalid="repair"``. Several connected components are left to
        ``on_invalid``, and the orientation, on which the operators do not depend, is
        not checked.
    n_eigs : int, default=31
        Number of eigenpairs k, including the constant one (``lambda_1``, 0 to
        rounding), ``1 <= k <= m``. Like the other parameters, checked against
        :class:`LBOSpectrum`'s constraints (an ``InvalidParameterError`` naming the mesh
        and the parameter).
    mass : {"voronoi", "barycentric"}, default="voronoi"
        Lumped mass matrix, see :func:`laplace_beltrami_operators`.
    laplacian : {"cotan", "intrinsic_delaunay"}, default="cotan"
        Stiffness matrix, see :func:`laplace_beltrami_operators`.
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

    Raises
    ------
    ValueError
        Naming the mesh: a defect of the mesh (see ``mesh``), several connected
        components with ``on_invalid="raise"``, ``n_eigs`` above the number of
        vertices, or an :class:`~sklearn_gsgw.solvers.EigenSolveError` when no
        eigensolver produced verified eigenpairs.

    See Also
    --------
    LBOSpectrum : The same for a list of meshes, in parallel and cached.
    laplace_beltrami_operators : The matrices ``W`` and ``A``.
    sklearn_gsgw.solvers.solve_eigenpairs : The verified eigen-solve.

    Notes
    -----
    The discretization is the cotangent Laplacian of Pinkall & Polthier [1]_ with the
    mixed Voronoi areas of Meyer et al. [2]_ as lumped mass; its spectrum is the
    Shape-DNA of Reuter et al. [3]_. The pencil is solved by shift-and-invert around a
    small negative shift, as for the manifold harmonics of Vallet & Levy [4]_.

    References
    ----------
    .. [1] U. Pinkall and K. Polthier, "Computing discrete minimal surfaces and their
       conjugates", Experimental Mathematics 2(1):15-36, 1993.
    .. [2] M. Meyer, M. Desbrun, P. Schroeder and A. H. Barr, "Discrete
       differential-geometry operators for triangulated 2-manifolds", in Visualization
       and Mathematics III, Springer, 35-57, 2003.
    .. [3] M. Reuter, F.-E. Wolter and N. Peinecke, "Laplace-Beltrami spectra as
       'Shape-DNA' of surfaces and solids", Computer-Aided Design 38(4):342-366, 2006.
    .. [4] B. Vallet and B. Levy, "Spectral geometry processing with manifold
       harmonics", Computer Graphics Forum 27(2):251-260, 2008.

    Examples
    --------
    The unit sphere's eigenvalues are ``l(l + 1)`` with multiplicity ``2l + 1``; an
    icosphere of 162 vertices gives ``2`` to 5e-6 and ``5.865`` for ``6``:

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.spectrum import compute_spectrum
    >>> spectrum = compute_spectrum(make_icosphere(2), n_eigs=6)
    >>> spectrum
    Spectrum(name='icosphere2', n_eigs=6, n_vertices=162)
    >>> np.round(spectrum.eigenvalues, 3)
    array([0.   , 2.   , 2.   , 2.   , 5.865, 5.865])

    Scaling a mesh by ``s`` divides the eigenvalues by ``s**2``, unless the area is
    normalized:

    >>> big = make_icosphere(2, radius=10.0)
    >>> np.round(compute_spectrum(big, n_eigs=5).eigenvalues, 4)
    array([0.    , 0.02  , 0.02  , 0.02  , 0.0587])
    >>> unit = compute_spectrum(big, n_eigs=5, normalize_area=True)
    >>> np.round(unit.eigenvalues, 3), round(unit.total_area, 6)
    (array([ 0.   , 24.66 , 24.66 , 24.66 , 72.318]), 1.0)
    """
    mesh = as_mesh(mesh)
    params = {"n_eigs": n_eigs, "mass": mass, "laplacian": laplacian,
              "normalize_area": normalize_area, "solver": solver, "on_invalid": on_invalid}
    _check_function_params(params, mesh.name)
    _check_operator_defects(mesh)
    params["n_eigs"], params["normalize_area"] = int(n_eigs), bool(normalize_area)
    return _spectrum_of_mesh(mesh, params, memory=None)


def _check_function_params(params: dict, name: str) -> None:
    """Check :func:`compute_spectrum`'s parameters against :class:`LBOSpectrum`'s constraints
    (the same parameters, one set of rules); the message names the mesh and the function."""
    try:
        check_params(LBOSpectrum(**params))
    except InvalidParameterError as exc:
        message = str(exc).replace(" of LBOSpectrum ", " of compute_spectrum ")
        raise InvalidParameterError(f"{name}: {message}") from None


def _repair_message(name: str, report) -> str:
    message = (f"{name}: the mesh was repaired before its spectrum was computed: "
               f"{report.repair_summary()} (now {report.n_vertices} vertices, "
               f"{report.n_faces} triangles)")
    if report.vertex_map is None:
        return message + "; its vertices are unchanged"
    return message + ("; Spectrum.repair_report.vertex_map maps the input vertices to the "
                      "repaired ones")


class LBOSpectrum(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Laplace-Beltrami eigenpairs of each mesh: meshes in, :class:`Spectrum` objects out.

    Solves ``W phi = lambda A phi`` with ``W = -cotmatrix`` (positive
    semi-definite) and the lumped mass ``A``, for the first ``n_eigs`` pairs,
    with a shift-invert Krylov method on one sparse factorization per mesh.
    The pencil is solved at unit area and mapped back, and every result is
    verified with scale-invariant checks: ``||W phi - lambda A phi|| / ((1/|A| +
    lambda) ||A phi||) <= 1e-6`` per pair (``|A|`` the total area) and
    ``||Phi^T A Phi - I||_max <= 1e-8``; failures retry with a fallback method
    or raise.

    Parameters
    ----------
    n_eigs : int, default=31
        Number of eigenpairs k, including the constant one (``lambda_1``, 0 to
        rounding); the paper's 31.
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
        Passed to :func:`sklearn_gsgw.mesh.check_mesh`. With "repair", each
        repaired mesh gives a :class:`MeshRepairWarning` naming it and what
        changed, its spectrum keeps the report (:attr:`Spectrum.repair_report`,
        with the ``vertex_map`` back to the input vertices), and a mesh that still
        has several zero eigenvalues only warns.
    n_jobs : int or None, default=None
        Meshes solved in parallel with joblib (BLAS limited to one thread per
        worker). None means 1 unless in a :func:`joblib.parallel_config` context.
    verbose : int, default=0
        ``> 0`` shows a progress bar over meshes.
    memory : None, str, os.PathLike or joblib.Memory, default=None
        Cache of spectra on disk, keyed by mesh content (vertex and face bytes,
        not the name) and the spectrum parameters.
    cache : bool, default=True
        Keep the spectra in the process-wide in-memory cache
        :data:`sklearn_gsgw.spectrum_cache` (least recently used entries evicted
        beyond ``spectrum_cache.max_bytes``, 1 GiB by default), keyed by the mesh
        content (the file's bytes and path, or the vertex and face bytes) and the
        parameters above but ``n_jobs``, ``verbose`` and ``memory``. A grid search
        over a pipeline that starts with this transformer then solves each mesh
        once: every candidate's clone, refit and scorer finds the spectra there.
        ``False`` solves every mesh at every call.

    Attributes
    ----------
    n_meshes_seen_ : int
        Number of meshes passed to :meth:`fit` (bookkeeping only; the
        transformer is stateless).

    See Also
    --------
    compute_spectrum : One mesh, as given.
    Spectrum : The output for each mesh.
    sklearn_gsgw.descriptors.GSGWTransformer : The descriptor the spectra feed.

    Notes
    -----
    The output is a list of :class:`Spectrum` objects, not an array:
    :meth:`set_output` accepts any configuration and leaves it unchanged (as
    scikit-learn documents for transformers with non-array output), so that
    ``pipeline.set_output(transform="pandas")`` configures the steps after it.

    The operators and the solver are those of :func:`compute_spectrum` (cotangent
    stiffness [1]_, mixed Voronoi mass [2]_, shift-and-invert [3]_).

    References
    ----------
    .. [1] U. Pinkall and K. Polthier, "Computing discrete minimal surfaces and their
       conjugates", Experimental Mathematics 2(1):15-36, 1993.
    .. [2] M. Meyer, M. Desbrun, P. Schroeder and A. H. Barr, "Discrete
       differential-geometry operators for triangulated 2-manifolds", in Visualization
       and Mathematics III, Springer, 35-57, 2003.
    .. [3] B. Vallet and B. Levy, "Spectral geometry processing with manifold
       harmonics", Computer Graphics Forum 27(2):251-260, 2008.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_gsgw import LBOSpectrum, make_icosphere
    >>> spectra = LBOSpectrum(n_eigs=4).fit_transform([make_icosphere(3)])
    >>> spectra[0].eigenvalues.round(2)
    array([0., 2., 2., 2.])

    In a pipeline, the spectra go straight to a descriptor:

    >>> from sklearn.pipeline import make_pipeline
    >>> from sklearn_gsgw import GPSEmbedding
    >>> pipe = make_pipeline(LBOSpectrum(n_eigs=5), GPSEmbedding())
    >>> meshes = [make_icosphere(2), make_icosphere(2, radius=3.0)]
    >>> np.round(pipe.fit_transform(meshes), 4)
    array([[0.2014, 0.2014, 0.2014, 0.1176],
           [0.2014, 0.2014, 0.2014, 0.1176]])
    """

    _constraints: dict = {
        "n_eigs": [Interval(Integral, 1, None, closed="left")],
        "mass": [Options(MASS_TYPES)],
        "laplacian": [Options(LAPLACIANS)],
        "normalize_area": ["boolean"],
        "solver": [Options(SOLVERS)],
        "on_invalid": [Options({"raise", "repair"})],
        "n_jobs": [Integral, None],
        "verbose": ["verbose"],
        "memory": [None, str, os.PathLike, HasMethods(["cache"])],
        "cache": ["boolean"],
    }

    def __init__(
        self,
        *,
        n_eigs=31,
        mass="voronoi",
        laplacian="cotan",
        normalize_area=False,
        solver="auto",
        on_invalid="raise",
        n_jobs=None,
        verbose=0,
        memory=None,
        cache=True,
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
        self.cache = cache

    def fit(self, X=None, y=None):
        """Validate the parameters and the input list; the spectra are computed in
        :meth:`transform`.

        Parameters
        ----------
        X : list of meshes or None
            Checked as in :meth:`transform` (a non-empty list), not solved. None
            validates the parameters only.
        y : None
            Ignored.

        Returns
        -------
        self : LBOSpectrum
            This transformer.
        """
        check_params(self)
        self.n_meshes_seen_ = 0 if X is None else len(self._meshes(X))
        return self

    def transform(self, X):
        """Spectra of the meshes in ``X``, in input order.

        Parameters
        ----------
        X : list of meshes
            Anything :func:`sklearn_gsgw.io.as_mesh` accepts: TriMesh, path,
            ``(V, F)`` tuple, dict, trimesh/pyvista/meshio objects (a single mesh,
            even a bare ``(V, F)`` pair, must be wrapped in a list). Item ``i`` is
            named ``"X[i]"`` in error messages unless it carries a name; a file's
            messages quote its path as given, its spectrum is named after the file.

        Returns
        -------
        spectra : list of Spectrum, length len(X)
            Each with :attr:`Spectrum.settings` ``{"mass", "laplacian",
            "normalize_area"}`` of this transformer.

        Notes
        -----
        All ``len(X)`` spectra, eigenvectors included (``8 m k`` bytes each), are
        held at once. When only a reduction of each spectrum is needed (a global
        descriptor), :meth:`map_spectra` keeps just the reductions.
        """
        return self._map_spectra(X, None)

    def fit_transform(self, X, y=None):
        """:meth:`fit`, then :meth:`transform`, on the same meshes.

        ``X`` is read once, so a generator or an iterator works as a list does
        (scikit-learn's default would exhaust it in :meth:`fit`).

        Parameters
        ----------
        X : iterable of meshes
            As in :meth:`transform`.
        y : None
            Ignored.

        Returns
        -------
        spectra : list of Spectrum
            One per mesh, in input order.
        """
        items = self._meshes(X)
        return self.fit(items).transform(items)

    def map_spectra(self, X, func=None):
        """Compute the spectrum of each mesh and hand it to ``func`` in the worker.

        Each spectrum is dropped as soon as ``func`` returns (apart from the copy
        in :data:`sklearn_gsgw.spectrum_cache` with ``cache=True``, bounded by its
        ``max_bytes``), so peak memory is that of ``n_jobs`` spectra plus the
        results and the cache, whatever ``len(X)``. The descriptors use this to
        stream meshes into ``O(k)`` numbers per mesh.

        Parameters
        ----------
        X : list of meshes
            As in :meth:`transform`.
        func : callable or None, default=None
            Function of one :class:`Spectrum`; it must be picklable for
            process-based joblib backends (loky, dask). ``None`` returns the
            spectra themselves (:meth:`transform`). Spectra found in the cache are
            handed to ``func`` in the calling process.

        Returns
        -------
        results : list, length len(X)
            ``[func(spectrum_i) for each mesh i]``, in input order.

        Warns
        -----
        MeshRepairWarning
            Once per mesh that ``on_invalid="repair"`` changed.

        See Also
        --------
        Spectrum.summarize : The reduction the descriptors stream meshes into.

        Examples
        --------
        >>> from sklearn_gsgw.datasets import make_icosphere
        >>> from sklearn_gsgw.spectrum import LBOSpectrum
        >>> meshes = [make_icosphere(2), make_icosphere(2, radius=3.0)]
        >>> LBOSpectrum(n_eigs=6).map_spectra(meshes, lambda s: round(float(s.eigenvalues[1]), 4))
        [2.0, 0.2222]
        """
        return self._map_spectra(X, func)

    def _map_spectra(self, X, func):
        """:meth:`map_spectra`, called by the public methods."""
        check_params(self)
        items = self._meshes(X)
        params = self._spectrum_params()
        use_cache = bool(self.cache) and spectrum_cache.max_bytes > 0
        results, repairs, pending, repeats, pending_keys = [None] * len(items), {}, [], [], set()
        for index, item in enumerate(items):
            key = name = None
            if use_cache:
                item, key, name = _cache_key(item, index, params)
                if key in pending_keys:  # a repeat within X: solved once, below
                    repeats.append((index, item, key, name))
                    continue
                hit = None if key is None else spectrum_cache.get(key)
                if hit is not None:
                    self._take(_renamed(hit, name or hit.name), index, func, results, repairs)
                    continue
                if key is not None:
                    pending_keys.add(key)
            pending.append((index, item, key))
        task = partial(_spectrum_of_item, params=params, memory=self.memory, func=func,
                       keep_bytes=spectrum_cache.max_bytes if use_cache else 0)
        if pending:
            self._resolve_backend()
        outputs = parallel_map(task, [(index, item) for index, item, _ in pending],
                               n_jobs=self.n_jobs, verbose=self.verbose, desc="LBO spectra")
        for (index, _, key), (result, spectrum, report, name) in zip(pending, outputs,
                                                                      strict=True):
            results[index] = result
            if spectrum is not None and key is not None:
                spectrum_cache.put(key, spectrum, spectrum.nbytes)
            repairs[index] = (name, report)
        for index, item, key, name in repeats:
            hit = spectrum_cache.get(key)
            if hit is None:  # too large for the cache: solve it again
                result, _, report, name = task((index, item))
                results[index], repairs[index] = result, (name, report)
            else:
                self._take(_renamed(hit, name or hit.name), index, func, results, repairs)
        for index in sorted(repairs):
            name, report = repairs[index]
            if report is not None:
                warn(_repair_message(name, report), MeshRepairWarning)
        return results

    def mesh_solver(self):
        """The per-mesh job of this transformer, for a caller that runs its own workers.

        Checks the parameters and imports the factorization backend here, in the
        caller (a missing one is reported at once, and its libraries are loaded before
        a pool of workers inspects the BLAS thread pools), so call it before the
        workers start.

        Returns
        -------
        solve : callable
            Picklable; ``solve(mesh)`` checks (or, with ``on_invalid="repair"``,
            repairs) one :class:`~sklearn_gsgw.mesh.TriMesh` and solves it with this
            transformer's parameters and ``memory``, in the process it is called in,
            and returns ``(spectrum, repair_report)``: the :class:`Spectrum`, named
            after the mesh, and the :class:`~sklearn_gsgw.mesh.MeshReport` of what the
            repair changed (None when nothing changed). Unlike :meth:`transform`, it
            issues no :class:`MeshRepairWarning` and does not use the in-memory
            :data:`~sklearn_gsgw.spectrum_cache`. Its errors are led by the mesh's
            name; a defect is a :class:`~sklearn_gsgw.mesh.MeshCheckError`.

        Examples
        --------
        >>> from sklearn_gsgw.datasets import make_icosphere
        >>> from sklearn_gsgw.spectrum import LBOSpectrum
        >>> solve = LBOSpectrum(n_eigs=4).mesh_solver()
        >>> spectrum, repair_report = solve(make_icosphere(2))
        >>> spectrum.name, spectrum.eigenvalues.round(2), repair_report
        ('icosphere2', array([0., 2., 2., 2.]), None)
        """
        check_params(self)
        self._resolve_backend()
        return partial(solve_mesh, params=self._spectrum_params(), memory=self.memory)

    def _resolve_backend(self) -> None:
        """Import the factorization backend in the caller, before any mesh is processed: a
        missing one is reported at once, and its libraries are loaded before
        :func:`~sklearn_gsgw._parallel.parallel_map` inspects the BLAS pools."""
        backend_order(self.solver)

    @staticmethod
    def _take(spectrum, index, func, results, repairs) -> None:
        """File a spectrum found in the cache: its result and its repair report."""
        results[index] = spectrum if func is None else func(spectrum)
        repairs[index] = (spectrum.name, spectrum.repair_report)

    def _spectrum_params(self) -> dict:
        return {name: getattr(self, name) for name in
                ("n_eigs", "mass", "laplacian", "normalize_area", "solver", "on_invalid")}

    @staticmethod
    def _meshes(X) -> list:
        items = check_shape_list(X, who="LBOSpectrum", what="meshes")
        for index, item in enumerate(items):
            if isinstance(item, (Spectrum, SpectrumSummary)):
                raise ValueError(
                    f"X[{index}]: LBOSpectrum expects meshes, got a {type(item).__name__}; "
                    "pass spectra straight to the descriptors"
                )
        return items

    def set_output(self, *, transform=None):
        """Accept an output configuration and leave the output unchanged.

        The output is a list of :class:`Spectrum` objects, which no container
        (pandas, polars) holds as columns; so, as scikit-learn documents for
        transformers with non-array output, this is a pass-through that lets
        ``Pipeline.set_output`` configure the steps that follow.

        Parameters
        ----------
        transform : {"default", "pandas", "polars"} or None, default=None
            Ignored.

        Returns
        -------
        self : LBOSpectrum
            This transformer, unchanged.
        """
        return self

    def get_feature_names_out(self, input_features=None):
        """The one output "column": ``["spectrum"]``.

        Each row of the output is one :class:`Spectrum` object, not numbers, so
        there are no feature names to propagate; this single name lets
        ``pipeline[:-1].get_feature_names_out()`` reach the descriptor after this
        step, which names its own features.

        Parameters
        ----------
        input_features : None
            Meshes have no input feature names; anything else raises.

        Returns
        -------
        ndarray of str objects, shape (1,)
            ``["spectrum"]``.
        """
        if input_features is not None:
            raise ValueError(
                "LBOSpectrum takes meshes, which have no input feature names; its output is "
                "one Spectrum per mesh (named 'spectrum' here), not feature columns. Ask the "
                "descriptor after it for feature names"
            )
        return np.asarray(["spectrum"], dtype=object)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = False
        tags.input_tags.two_d_array = False
        tags.non_deterministic = False
        return tags
