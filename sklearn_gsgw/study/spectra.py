"""The study's spectra: one Laplace-Beltrami solve per mesh, a bad mesh failing or skipped.

Each mesh is one task (:class:`MeshTask`): read it, take its content digest, mirror it
(a left bone of a pooled study), check or repair it, solve. The study keeps the ``O(k)``
:class:`~sklearn_gsgw.spectrum.SpectrumSummary` of each spectrum and the
:class:`MeshFacts` of each mesh (for the QC table), both streamed back from the workers,
plus the full spectrum of one example mesh for the report's figures; only with SIHKS
among the descriptors does it keep every spectrum.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import partial

from .._cache import mesh_digest
from .._parallel import WorkerDiedError, parallel_map
from ..io import as_mesh, load_mesh
from ..mesh import MeshCheckError, TriMesh, min_angle_degrees
from ..mesh.geometry import mirror_mesh
from ..spectrum import ConnectedComponentsError, LBOSpectrum

__all__ = ["MESH_ERRORS", "MeshFacts", "MeshTask", "example_spectrum", "spectrum_estimator",
           "study_spectra", "task_mesh"]

#: The errors of a mesh that cannot be read or solved, which ``on_error="skip"`` records.
MESH_ERRORS = (ValueError, OSError)


@dataclass(frozen=True)
class MeshTask:
    """One mesh of the study: its row ``index``, the ``item`` of the table's ``mesh``
    column (a path or an in-memory mesh), its ``label`` in messages (the file, else
    ``"row i"``) and whether it is mirrored (``x -> -x``) before it is solved."""

    index: int
    item: object
    label: str
    mirror: bool = False


@dataclass(frozen=True)
class MeshFacts:
    """What the QC table shows of one solved mesh, taken in the worker that solved it.

    ``digest`` is the :func:`~sklearn_gsgw._cache.mesh_digest` of the mesh as read
    (before any repair or mirroring); the sizes, the surface ``area`` (the sum of the
    Voronoi areas) and the smallest triangle angle ``min_angle`` (degrees) are those of
    the mesh solved; ``repairs`` says what ``on_invalid="repair"`` changed (``""``:
    nothing).
    """

    digest: str
    n_vertices: int
    n_faces: int
    area: float
    min_angle: float
    repairs: str


def spectrum_estimator(n_eigs, *, n_jobs, cache, verbose, on_invalid="raise"):
    """The study's LBOSpectrum (cotangent Laplacian, Voronoi mass: the package defaults)."""
    return LBOSpectrum(n_eigs=n_eigs, n_jobs=n_jobs, verbose=verbose, memory=cache,
                       on_invalid=on_invalid)


#: The routes a study has to repair a mesh (the hints of a MeshCheckError in a study).
_REPAIR_ROUTES = dict(
    fix="repair it in the study (gsgw study --repair, run_study(on_invalid='repair')), or "
    "write a repaired copy (gsgw describe FILE --repair --out FIXED.vtk, or "
    "sklearn_gsgw.repair_mesh then sklearn_gsgw.io.save_mesh), or leave it out (gsgw study "
    "--on-error skip, on_error='skip')",
    others="the others are fixed by gsgw study --repair (run_study(on_invalid='repair'))")

#: What a study does about a mesh whose spectrum has several zero eigenvalues.
_COMPONENTS_ROUTES = dict(
    fix="keep its largest component (gsgw study --repair, run_study(on_invalid='repair')), "
    "or leave it out (gsgw study --on-error skip, on_error='skip')")


def _named(exc: Exception, label: str) -> str:
    """The message of ``exc`` led by ``label`` (the full path instead of a bare file name),
    the hint of a :class:`~sklearn_gsgw.mesh.MeshCheckError` naming the study's routes."""
    if isinstance(exc, MeshCheckError):
        routes = (_COMPONENTS_ROUTES if isinstance(exc, ConnectedComponentsError)
                  else _REPAIR_ROUTES)
        message = exc.message(**routes)
    else:
        message = str(exc)
    # a mesh named by its label (or a mirrored one), a bare file name
    for prefix in (f"{label} (mirrored)", label, os.path.basename(label)):
        if message.startswith(prefix + ":"):
            message = message[len(prefix) + 1:].lstrip()
            if prefix.endswith("(mirrored)"):
                label = prefix
            break
    return f"{label}: {message}"


def task_mesh(task: MeshTask):
    """``(mesh, digest)``: the task's mesh read (named by its label), mirrored when asked,
    and the digest of its content as read."""
    if isinstance(task.item, (str, os.PathLike)):
        mesh = load_mesh(task.item, name=task.label)
    else:
        mesh = as_mesh(task.item, name=task.label)
        if mesh.name == "mesh":  # an unnamed TriMesh: messages name its row
            mesh = TriMesh(mesh.vertices, mesh.faces, task.label)
    digest = mesh_digest(mesh.vertices, mesh.faces)
    if task.mirror:
        mesh = mirror_mesh(mesh, name=f"{task.label} (mirrored)")
    return mesh, digest


def _solved(task: MeshTask, solve):
    """``(spectrum, facts)`` of one task, in this process, ``solve`` being the study's
    :meth:`LBOSpectrum.mesh_solver <sklearn_gsgw.spectrum.LBOSpectrum.mesh_solver>` (no
    repair warning: the study lists the repairs in its QC table)."""
    mesh, digest = task_mesh(task)
    spectrum, report = solve(mesh)
    solved = spectrum.mesh
    facts = MeshFacts(digest=digest, n_vertices=solved.n_vertices, n_faces=solved.n_faces,
                      area=float(spectrum.total_area),
                      min_angle=min_angle_degrees(solved.vertices, solved.faces)[0],
                      repairs="" if report is None else report.repair_summary())
    return spectrum, facts


def _spectrum_or_error(task: MeshTask, *, solve, keep_all, on_error):
    """``(spectrum or its summary, facts, None)`` of one mesh, or ``(None, None,
    message)`` when it cannot be read or solved and ``on_error="skip"``; with ``"fail"``
    the error is raised again, led by the mesh's full path (runs in a worker)."""
    try:
        spectrum, facts = _solved(task, solve)
        return (spectrum if keep_all else spectrum.summarize()), facts, None
    except MESH_ERRORS as exc:
        message = _named(exc, task.label)
        if on_error == "skip":
            return None, None, message
        try:
            named = type(exc)(message)
        except TypeError:  # an error class with a richer constructor
            named = ValueError(message)
        raise named from exc


def study_spectra(lbo, tasks, *, keep_all, on_error):
    """Per mesh its summary (or whole spectrum when ``keep_all``), its facts, or its error.

    Each :class:`MeshTask` is one task of :func:`~sklearn_gsgw._parallel.parallel_map`
    with ``lbo.n_jobs`` workers, solved with ``lbo``'s parameters (its ``on_invalid``
    among them), so that one bad mesh neither stops the others (``on_error="skip"``) nor
    hides which file it was (``"fail"``: its error is raised led by the full path). A mesh
    whose worker process dies (killed by the out-of-memory killer, a crash in compiled
    code) is such a bad mesh too: with ``"skip"`` it is listed with the signal and its
    likely cause, and the other meshes go on in a fresh pool of workers; with ``"fail"``
    its :class:`~sklearn_gsgw._parallel.WorkerDiedError` (a ValueError) is raised.

    Returns
    -------
    spectra : list, length len(tasks)
        The summary or spectrum of each mesh; None where it failed.
    facts : list of (MeshFacts or None), length len(tasks)
    errors : list of (str or None), length len(tasks)
        The message of each mesh that cannot be read or solved, else None.
    """
    lbo.fit([task.item for task in tasks])
    task = partial(_spectrum_or_error, solve=lbo.mesh_solver(), keep_all=keep_all,
                   on_error=on_error)
    try:
        outcomes = parallel_map(task, list(tasks), n_jobs=lbo.n_jobs, verbose=lbo.verbose,
                                desc="LBO spectra",
                                on_worker_death="return" if on_error == "skip" else "raise")
    except WorkerDiedError as exc:
        raise exc.relabelled(tasks[exc.position].label) from None
    spectra, facts, errors = [], [], []
    for position, outcome in enumerate(outcomes):
        if isinstance(outcome, WorkerDiedError):
            outcome = None, None, str(outcome.relabelled(tasks[position].label))
        spectra.append(outcome[0])
        facts.append(outcome[1])
        errors.append(outcome[2])
    return spectra, facts, errors


def example_spectrum(lbo, spectra, task: MeshTask, position: int, *, keep_all):
    """The full spectrum of one solved mesh (``spectra[position]``, of ``task``): kept
    already with ``keep_all``, else solved once more, read, mirrored and repaired as in
    the study (a cache hit with ``memory``)."""
    if keep_all:
        return spectra[position]
    return _solved(task, lbo.mesh_solver())[0]
