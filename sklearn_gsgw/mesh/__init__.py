"""Triangle meshes: the immutable :class:`TriMesh` value, its checks and its repair.

Every mesh that enters the library passes through :func:`sklearn_gsgw.io.as_mesh`
(coercion) and :func:`check_mesh` (validation, or repair on request) before any
operator is built from it.

One job per module: ``_geometry`` (areas, angles, the degeneracy test, vertices at one
point), ``_topology`` (half-edges, fans, orientation, components), ``_surface``
(Euler characteristic and boundary loops, fins, enclosed volume), ``_report``
(:class:`MeshProblem`, :class:`MeshReport`), ``_validate``, ``_repair`` and
``_check``. The value itself lives in :mod:`sklearn_gsgw._trimesh`, which imports
nothing, so that the readers in :mod:`sklearn_gsgw.io` build meshes without importing
the checks (which coerce their input through io).

The public module ``geometry`` holds the surface geometry the layers above share (areas,
signed volume, normals, principal axes, :func:`mirror_mesh`).
"""

from .._trimesh import TriMesh
from ._check import check_mesh, repair_hint
from ._coerce import as_trimesh
from ._repair import repair_mesh
from ._report import REPAIRABLE as REPAIRABLE
from ._report import MeshProblem, MeshReport
from ._surface import enclosed_volume
from ._topology import duplicate_face_mask
from ._validate import validate_mesh
from .geometry import (
    face_areas,
    face_normals,
    mirror_mesh,
    principal_axes,
    signed_volume,
    vertex_areas,
    vertex_normals,
)

__all__ = [
    "MeshProblem",
    "MeshReport",
    "TriMesh",
    "check_mesh",
    "enclosed_volume",
    "face_areas",
    "face_normals",
    "mirror_mesh",
    "principal_axes",
    "repair_mesh",
    "signed_volume",
    "validate_mesh",
    "vertex_areas",
    "vertex_normals",
]

# names other modules of the package import
_as_trimesh = as_trimesh
_repair_hint = repair_hint
_duplicate_face_mask = duplicate_face_mask
