"""Dense correspondence of bone surfaces: a template's vertices found on every subject.

:class:`BoneCorrespondence` maps a template onto each bone (similarity ICP from the common
frame with several starts, an optional smooth deformation, a projection onto the surface)
and reports per-mesh quality checks; :func:`mirror_mesh` turns a left bone into a right one.
The corresponding points feed the shape model (:class:`~sklearn_gsgw.shape_model.ShapeModel`)
and the vertex-wise test (:class:`~sklearn_gsgw.stats.VertexwiseGroupTest`). Modules:
``rigid`` (Procrustes, ICP, starts), ``nonrigid`` (smooth deformation), ``pairwise`` (one
template-subject map), ``qc``, ``template`` (given, medoid, mean), ``estimator``. The maths
is in ``docs/correspondence.md``.
"""

from ..mesh.geometry import mirror_mesh
from .estimator import BoneCorrespondence, CorrespondenceWarning

__all__ = ["BoneCorrespondence", "CorrespondenceWarning", "mirror_mesh"]
