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
from ._check import MeshCheckError, check_mesh
from ._check import repair_hint as repair_hint
from ._geometry import coordinate_scale as coordinate_scale
from ._geometry import min_angle_degrees as min_angle_degrees
from ._repair import repair_mesh
from ._report import REPAIRABLE as REPAIRABLE
from ._report import MeshProblem, MeshReport
from ._surface import enclosed_volume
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
    "MeshCheckError",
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
