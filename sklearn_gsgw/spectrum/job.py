"""The per-mesh job of the spectrum stage: coerce and check one input, solve, name it.

:func:`solve_mesh` is the job of one :class:`TriMesh`: check or repair it
(:func:`sklearn_gsgw.mesh.check_mesh`), build the operators, solve and verify the pencil
(:func:`sklearn_gsgw.solvers.solve_eigenpairs`, on the disk cache ``memory`` when one is
given) and wrap the result as a :class:`Spectrum`; a caller with its own workers gets it
from :meth:`LBOSpectrum.mesh_solver <sklearn_gsgw.spectrum.LBOSpectrum.mesh_solver>`.
:func:`_spectrum_of_item` is what :class:`~sklearn_gsgw.spectrum.LBOSpectrum` runs for
each item of its input (in a joblib worker): read or coerce it (:mod:`sklearn_gsgw.io`),
name it, then the same job. :func:`_cache_key` gives the content key of an item in the
in-memory :data:`~sklearn_gsgw.spectrum_cache`.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from .._cache import cached, file_digest, mesh_digest
from .._warnings import warn
from ..io import as_mesh, load_mesh
from ..mesh import (
    MeshCheckError,
    MeshProblem,
    MeshReport,
    TriMesh,
    check_mesh,
    min_angle_degrees,
    repair_hint,
    validate_mesh,
)
from ..solvers import EigenSolveError, solve_eigenpairs
from .inputs import shape_name
from .operators import MIN_INTRINSIC_DELAUNAY_ANGLE, laplace_beltrami_operators
from .values import SETTINGS_KEYS, Spectrum

#: ``lambda * area`` at or below this counts as a zero eigenvalue (a connected component).
ZERO_EIGENVALUE_TOL = 1e-6

#: Smallest triangle angle (degrees) below which a failed solve is blamed on needle triangles.
NEEDLE_ANGLE = 1.0

#: Problems of :func:`~sklearn_gsgw.mesh.validate_mesh` that :func:`compute_spectrum` lets
#: through: several components (``on_invalid`` decides, from the zero eigenvalues) and the
#: orientation (the cotangent weights and Voronoi areas do not depend on it).
_ACCEPTED_AS_GIVEN = frozenset({"components", "inconsistent_orientation", "non_orientable"})


def _check_operator_defects(mesh: TriMesh) -> None:
    """Refuse a mesh whose defects change or break the Laplace-Beltrami operators.

    A duplicate triangle doubles its cotangent weights and areas, a duplicated vertex
    cuts the surface along a seam, a non-manifold edge or vertex glues sheets together,
    and an unreferenced vertex has no area: each gives a wrong spectrum or an error
    from deep inside libigl. The message names the mesh, each defect with its count,
    and the way to repair it.
    """
    problems = [p for p in validate_mesh(mesh).problems if p.kind not in _ACCEPTED_AS_GIVEN]
    if not problems:
        return
    repair = "check_mesh(mesh, on_invalid='repair')"
    raise MeshCheckError(mesh.name, ", ".join(str(p) for p in problems), problems, repair_hint(
        problems, others=f"{repair} fixes the others",
        fix=("compute_spectrum uses a mesh as given (its on_invalid decides only about "
             f"several components): repair it first with {repair}, or use "
             "LBOSpectrum(on_invalid='repair')")))


class ConnectedComponentsError(MeshCheckError):
    """More than one zero Laplace-Beltrami eigenvalue with ``on_invalid="raise"``: the
    mesh has several connected components.

    A :class:`~sklearn_gsgw.mesh.MeshCheckError` whose one problem is the
    ``"components"`` found from the eigenvalues; its default hint is to keep the largest
    component (``on_invalid='repair'``).
    """

    def message(self, *, fix: str | None = None, others: str | None = None) -> str:
        """As :meth:`MeshCheckError.message`, the default ``fix`` keeping the largest
        component."""
        return super().message(fix=fix or "pass on_invalid='repair' to keep the largest one",
                               others=others)


def _spectrum_of_mesh(mesh: TriMesh, params: dict, memory, name: str | None = None,
                      repair_report=None) -> Spectrum:
    """Solve (or fetch from ``memory``, keyed by mesh content) and wrap as a Spectrum
    named ``name`` (default: the mesh's name) that records its settings."""
    solve = cached(memory, _eigenpairs, ignore=("vertices", "faces", "name"), label="name")
    digest = None if memory is None else mesh_digest(mesh.vertices, mesh.faces)
    values, vectors, areas, scale = solve(
        digest, mesh.vertices, mesh.faces, params["n_eigs"],
        params["mass"], params["laplacian"], params["normalize_area"], params["solver"],
        params["on_invalid"], mesh.name,
    )
    if scale != 1.0:
        mesh = mesh.with_vertices(mesh.vertices * scale)
    settings = {key: params[key] for key in SETTINGS_KEYS}
    return Spectrum(values, vectors, areas, name or mesh.name, mesh, settings=settings,
                    repair_report=repair_report)


def _eigenpairs(digest, vertices, faces, n_eigs, mass, laplacian, normalize_area, solver,
                on_invalid, name):
    """Plain-array core of :func:`_spectrum_of_mesh`; cached by ``digest`` and the parameters.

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
    try:
        result = solve_eigenpairs(W, a, n_eigs, solver=solver, name=name)
    except EigenSolveError as exc:
        raise EigenSolveError(f"{exc}; {_unsolvable_hint(mesh, laplacian)}") from None
    _check_components(result.eigenvalues, float(a.sum()), name, on_invalid)
    return result.eigenvalues, result.eigenvectors, a, scale


def _unsolvable_hint(mesh: TriMesh, laplacian: str) -> str:
    """What to do about a mesh whose pencil no solver could solve to the verified accuracy.

    The usual cause is needle triangles: a cotangent weight grows like ``1 / angle``, so
    the round-off of ``W phi`` outgrows the ``1e-6`` residual bound. The hint quotes the
    smallest angle (degrees, scale-invariant) and its triangle.
    """
    angle, face = min_angle_degrees(mesh.vertices, mesh.faces)
    if not angle < NEEDLE_ANGLE:
        return (f"its smallest triangle angle is {angle:.3g} degrees, so needle triangles are "
                "not the cause: try fewer eigenpairs (n_eigs) or the other solver")
    hint = (f"the mesh has needle triangles (smallest angle {angle:.2g} degrees, triangle "
            f"{face}), which make the cotangent operator too ill-conditioned to verify; ")
    if laplacian == "cotan" and angle >= MIN_INTRINSIC_DELAUNAY_ANGLE:
        hint += "try laplacian='intrinsic_delaunay', or "
    return hint + "remesh the surface or collapse its shortest edges to remove them"


def _check_components(eigenvalues, area, name, on_invalid):
    n_zero = int(np.count_nonzero(eigenvalues * area <= ZERO_EIGENVALUE_TOL))
    if n_zero <= 1:
        return
    # all k eigenvalues zero: there may be more components than pairs computed
    at_least = "at least " if n_zero == len(eigenvalues) else ""
    found = (f"{n_zero} zero Laplace-Beltrami eigenvalues, so the mesh has "
             f"{at_least}{n_zero} connected components")
    if on_invalid == "raise":
        raise ConnectedComponentsError(name, found, (MeshProblem("components", n_zero),))
    warn(f"{name}: {found}; their spectra are interleaved", RuntimeWarning)


def solve_mesh(mesh: TriMesh, params: dict, memory=None) -> tuple[Spectrum, MeshReport | None]:
    """Check or repair ``mesh``, then solve it: the job of one mesh, in this process.

    Parameters
    ----------
    mesh : TriMesh
        Named: the spectrum and every message are named after ``mesh.name``.
    params : dict
        The parameters of :class:`~sklearn_gsgw.spectrum.LBOSpectrum` that a spectrum
        depends on: ``n_eigs``, ``mass``, ``laplacian``, ``normalize_area``, ``solver``
        and ``on_invalid`` (see :meth:`LBOSpectrum.mesh_solver
        <sklearn_gsgw.spectrum.LBOSpectrum.mesh_solver>`).
    memory : None, str, os.PathLike or joblib.Memory, default=None
        Disk cache of the eigenpairs, keyed by the mesh content and the parameters.

    Returns
    -------
    spectrum : Spectrum
        Of the mesh checked (repaired with ``on_invalid="repair"``). No
        :class:`MeshRepairWarning` is issued: the report says what changed.
    repair_report : MeshReport or None
        What ``on_invalid="repair"`` changed; None when nothing changed.

    Raises
    ------
    ValueError
        Led by the mesh's name: a :class:`~sklearn_gsgw.mesh.MeshCheckError` for a
        defect (:class:`ConnectedComponentsError` for several zero eigenvalues), an
        :class:`~sklearn_gsgw.solvers.EigenSolveError`, or running out of memory.
    """
    try:
        return _checked_spectrum(mesh, params, memory, mesh.name)
    except MemoryError:
        raise _out_of_memory(mesh.name, params, mesh) from None


def _checked_spectrum(mesh: TriMesh, params: dict, memory, name: str):
    """:func:`solve_mesh` with the spectrum named ``name``, a MemoryError left as it is."""
    given = mesh
    mesh, report = check_mesh(mesh, on_invalid=params["on_invalid"])
    report = report if report.changed else None
    try:
        spectrum = _spectrum_of_mesh(mesh, params, memory, name=name, repair_report=report)
    except ValueError as exc:
        if report is None:
            raise
        raise _after_repair(exc, report, given) from exc
    return spectrum, report


def _out_of_memory(label: str, params: dict, mesh: TriMesh | None) -> ValueError:
    size = "" if mesh is None else f" ({mesh.n_vertices} vertices, {mesh.n_faces} triangles)"
    return ValueError(
        f"{label}: out of memory computing {params['n_eigs']} eigenpairs of the mesh{size}; "
        "decimate the mesh, lower n_eigs or use fewer parallel jobs (n_jobs)")


def _spectrum_of_item(indexed_item, *, params, memory, func=None, keep_bytes=0):
    """Coerce, check and solve one input item, then apply ``func`` (runs inside a joblib worker).

    Returns ``(result, spectrum_to_cache, repair_report, name)``: ``result`` is
    ``func(spectrum)`` (the spectrum itself when ``func`` is None), ``spectrum_to_cache``
    the spectrum when it takes at most ``keep_bytes`` bytes (else None),
    ``repair_report`` what ``on_invalid="repair"`` changed (None when nothing changed)
    and ``name`` the item's name.
    """
    index, item = indexed_item
    name = label = f"X[{index}]"
    mesh = None
    try:
        if isinstance(item, (str, os.PathLike)):
            # checked and solved under the path as given, so that the messages tell
            # subjA/capitate.vtk from subjB/capitate.vtk; the spectrum keeps the file's name
            label = os.fspath(item)
            mesh = load_mesh(item, name=label)
            name = Path(label).name
        else:
            mesh = as_mesh(item, name=name)
            name = label = shape_name(mesh, index)
            if mesh.name != name:  # an unnamed TriMesh: its check errors say X[i] too
                mesh = replace(mesh, name=name)
        spectrum, report = _checked_spectrum(mesh, params, memory, name)
        result = spectrum if func is None else func(spectrum)
    except MemoryError:
        raise _out_of_memory(label, params, mesh) from None
    keep = spectrum if 0 < spectrum.nbytes <= keep_bytes else None
    return result, keep, report, name


def _after_repair(exc: ValueError, report, given: TriMesh) -> ValueError:
    """``exc`` (same type) saying that the mesh it is about was repaired first: its
    counts are the repaired mesh's, and the repair warning, issued after the solves,
    never comes when one fails."""
    message = (f"{exc} (the mesh was repaired first: {report.repair_summary()}; the input "
               f"had {given.n_vertices} vertices and {given.n_faces} triangles)")
    try:
        return type(exc)(message)
    except TypeError:  # an exception type that takes other arguments
        return ValueError(message)


def _renamed(spectrum: Spectrum, name: str) -> Spectrum:
    """A cached spectrum under the name of the item that asked for it."""
    return spectrum if spectrum.name == name else replace(spectrum, name=name)


def _cache_key(item, index: int, params: dict):
    """``(item, key, name)``: the item to solve (an in-memory mesh is coerced here, once),
    its content key for :data:`~sklearn_gsgw._cache.spectrum_cache` and the name its
    spectrum gets (None for a file: its name comes with the cached spectrum, as the
    key holds the path). Files are keyed by their bytes and path, meshes by their
    vertex and face bytes."""
    settings = tuple((key, params[key]) for key in sorted(params))
    if isinstance(item, (str, os.PathLike)):
        try:
            return item, ("file", os.path.realpath(item), file_digest(item), settings), None
        except (OSError, ValueError):  # let the loader report it (a NUL byte is a ValueError)
            return item, None, None
    mesh = as_mesh(item, name=f"X[{index}]")
    key = ("mesh", mesh_digest(mesh.vertices, mesh.faces), settings)
    return mesh, key, shape_name(mesh, index)
