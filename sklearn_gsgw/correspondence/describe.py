"""The correspondence checks of one mesh against a template, as text (``gsgw describe``)."""

from __future__ import annotations

from .estimator import BoneCorrespondence
from .qc import MAX_AMBIGUITY, MAX_RESIDUAL, MIN_COVERAGE, qc_failures

__all__ = ["describe_correspondence"]


def describe_correspondence(mesh, template, **options) -> str:
    """The QC of mapping ``template`` onto ``mesh``, one line per check with its limit.

    Parameters
    ----------
    mesh : mesh-like
        A closed surface (a path, a TriMesh, ...).
    template : mesh-like
        The template (e.g. the mean bone of a study's ``maps/<side>_<bone>.vtp``).
    **options
        Other parameters of :class:`~sklearn_gsgw.correspondence.BoneCorrespondence`.

    Returns
    -------
    str
        The residual, ambiguity, orientation and coverage (see
        :mod:`~sklearn_gsgw.correspondence.qc`), each with ``ok`` or ``FAILED``, and the
        similarity found.
    """
    model = BoneCorrespondence(template=template, qc_warning=False, **options).fit([mesh])
    row, failed = model.qc_.iloc[0], qc_failures(model.qc_).iloc[0]

    def verdict(check: str) -> str:
        return "FAILED" if failed[check] else "ok"

    mirrored = ("the mirror image fits clearly better: a left bone given as a right one "
                "(or the reverse)? mirror it first (mirror_mesh); or a bone other than the "
                "template's?" if failed["orientation"]
                else "the mirror image does not fit better")
    return "\n".join([
        f"correspondence QC of {row['mesh']} against {model.template_.name} "
        f"({model.n_vertices_:,} template vertices):",
        f"  residual     {row['residual']:.4f}  {verdict('residual')} (limit {MAX_RESIDUAL:g}: "
        f"RMS distance of the corresponding points from the moved template / sqrt(area))",
        f"  ambiguity    {row['ambiguity']:.4f}  {verdict('ambiguity')} (limit "
        f"{MAX_AMBIGUITY:g}: residual of the pose over that of the best other pose)",
        f"  orientation  {verdict('orientation')} ({mirrored})",
        f"  coverage     {row['coverage']:.4f}  {verdict('coverage')} (limit {MIN_COVERAGE:g}: "
        f"share of the template reached by the inverse map)",
        f"  pose: frame {row['frame']}, scale {row['scale']:.4g}, rotation "
        f"{row['rotation_degrees']:.1f} degrees (template -> mesh)",
    ])
