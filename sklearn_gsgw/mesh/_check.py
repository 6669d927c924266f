"""check_mesh: validate, then raise on defects (:class:`MeshCheckError`) or repair them;
and the hint of what to do."""

from __future__ import annotations

from .._trimesh import TriMesh
from ._coerce import as_trimesh
from ._repair import repair
from ._report import CORRUPT, MeshReport
from ._validate import validate_mesh


def check_mesh(mesh: TriMesh, on_invalid: str = "raise") -> tuple[TriMesh, MeshReport]:
    """Validate ``mesh`` and either raise on defects or repair them.

    Parameters
    ----------
    mesh : TriMesh or mesh-like
        As in :func:`validate_mesh`.
    on_invalid : {"raise", "repair"}, default="raise"
        ``"raise"``: any defect raises a ValueError naming the mesh and each
        problem with its count. ``"repair"``: :func:`repair_mesh` fixes what it
        can; defects it cannot fix (corrupt data, non-manifold edges that are not
        fins, non-manifold vertices, a non-orientable surface) and repairs it refuses
        (a change of topology) still raise.

    Returns
    -------
    mesh : TriMesh
        The input object itself when it is a valid TriMesh (a valid mesh-like input is
        returned as its TriMesh), else the repaired mesh.
    report : MeshReport
        No problems and no repairs when the input is valid.

    Raises
    ------
    MeshCheckError
        A ValueError, e.g. ``"capitate.vtk: 12 duplicate vertices, 3 zero-area
        triangles; pass on_invalid='repair' to fix them"``. A defect repair cannot fix is
        named with its first three sites (vertex indices and coordinates) and how many
        more. The error carries the mesh's name and the problems, so that a caller with
        other ways to repair can word its own hint (:meth:`MeshCheckError.message`).

    See Also
    --------
    validate_mesh : The checks.
    repair_mesh : The repair.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.mesh import check_mesh
    >>> mesh = make_icosphere(2)
    >>> checked, report = check_mesh(mesh)
    >>> checked is mesh, report.is_valid
    (True, True)
    >>> faces = np.vstack([mesh.faces, mesh.faces[:2], [[0, 0, 1]]])
    >>> try:
    ...     check_mesh((mesh.vertices, faces))
    ... except ValueError as error:
    ...     print(error)
    mesh: 1 zero-area triangle, 2 duplicate triangles; pass on_invalid='repair' to fix them
    >>> repaired, report = check_mesh((mesh.vertices, faces), on_invalid="repair")
    >>> repaired.n_faces, report.changed
    (320, True)
    """
    mesh = as_trimesh(mesh)
    if on_invalid not in ("raise", "repair"):
        raise ValueError(f"on_invalid must be 'raise' or 'repair', got {on_invalid!r}")
    report = validate_mesh(mesh)
    if report.is_valid:
        return mesh, report
    if on_invalid == "raise":
        raise MeshCheckError(mesh.name, report.problem_summary(), report.problems)
    repaired, repair_report, after = repair(mesh, report)
    if not after.is_valid:
        left = repair_report.remaining or after.problems
        done = repair_report.repair_summary()
        raise MeshCheckError(
            mesh.name, ", ".join(str(p) for p in left)
            + (f" remain after repair ({done})" if done else ""), left,
            "these cannot be repaired automatically" + _sites(left))
    return repaired, repair_report


class MeshCheckError(ValueError):
    """A mesh that fails a check: ``"{name}: {found}; {hint}"``.

    Parameters
    ----------
    name : str
        The mesh's name, which leads the message.
    found : str
        What is wrong, e.g. ``"12 duplicate vertices, 3 zero-area triangles"``.
    problems : tuple of MeshProblem, default=()
        The problems the hint is about.
    hint : str or None, default=None
        What to do. None: the default of :func:`repair_hint` for ``problems``
        (``on_invalid='repair'``), which :meth:`message` words with a caller's own ways
        to repair; a given hint (defects left after a repair) is kept by
        :meth:`message`.

    Examples
    --------
    >>> from sklearn_gsgw.mesh import MeshCheckError, MeshProblem
    >>> error = MeshCheckError("capitate.vtk", "2 duplicate triangles",
    ...                        (MeshProblem("duplicate_faces", 2),))
    >>> print(error)
    capitate.vtk: 2 duplicate triangles; pass on_invalid='repair' to fix them
    >>> print(error.message(fix="pass --repair to repair them"))
    capitate.vtk: 2 duplicate triangles; pass --repair to repair them
    """

    def __init__(self, name: str, found: str, problems=(), hint: str | None = None):
        self.name, self.found, self.problems, self.hint = name, found, tuple(problems), hint
        super().__init__(self.message())

    def message(self, *, fix: str | None = None, others: str | None = None) -> str:
        """The message with the hint :func:`repair_hint` words from ``fix`` and ``others``
        (where not None) when the error has no fixed ``hint``."""
        hint = self.hint
        if hint is None:
            routes = {key: text for key, text in (("fix", fix), ("others", others)) if text}
            hint = repair_hint(self.problems, **routes)
        return f"{self.name}: {self.found}; {hint}"

    def __reduce__(self):  # rebuilt from its fields, e.g. when sent back from a worker
        return type(self), (self.name, self.found, self.problems, self.hint)


def repair_hint(problems, *, fix: str = "pass on_invalid='repair' to fix them",
                others: str = "on_invalid='repair' fixes the others") -> str:
    """What to do about ``problems`` (:class:`MeshProblem` s): ``fix`` when repair fixes all
    of them, else which cannot be repaired and where, and ``others`` when repair fixes the
    rest."""
    fixable = [p for p in problems if p.repairable]
    if len(fixable) == len(problems):
        return fix
    unfixable = [p for p in problems if not p.repairable]
    hint = (", ".join(p.kind.replace("_", " ") for p in unfixable)
            + " cannot be repaired automatically" + _sites(unfixable))
    if fixable and not any(p.kind in CORRUPT for p in problems):
        hint += f"; {others}"  # repair refuses corrupt data outright
    return hint


def _sites(problems) -> str:
    """`` (edge (1, 2) at ...; vertex 7 at ...)`` for the problems that carry their sites,
    else empty."""
    where = "; ".join(p.where + (f"; {p.why}" if p.why else "") for p in problems if p.where)
    return f" ({where})" if where else ""
