"""The anatomical coordinate system of a mesh file, by 3D Slicer's rules.

A mesh file declares its coordinate system with the tag ``SPACE=RAS`` or ``SPACE=LPS``
(RAS: x increases towards the patient's Right, y Anterior, z Superior; LPS: x Left, y
Posterior, z Superior). The two differ by ``(x, y, z) -> (-x, -y, z)``, a half turn about
the superior axis. 3D Slicer (since 4.11) writes LPS and reads a file without a tag as LPS.

=======  ===========================================================================
format   where 3D Slicer writes the tag, and where it reads it
=======  ===========================================================================
.vtk     the title (second) line, ``3D Slicer output. SPACE=RAS``; VTK keeps its first
         255 characters
.vtp     a ``String`` array named ``SPACE`` in the dataset's ``FieldData``, value ``RAS``
.stl     the header: the name after ``solid`` (ascii), the 80-byte header up to its first
         NUL byte (binary)
.ply     a header line ``comment SPACE=RAS``; the first comment holding a tag counts
.obj     the comment lines that open the file (``#  3D Slicer output. SPACE=RAS``)
=======  ===========================================================================

In a text (a title, a header, comments) the tag is found as Slicer finds it: ``SPACE=RAS``
anywhere in it gives RAS, else ``SPACE=LPS`` anywhere gives LPS, else none; in the
``SPACE`` field a value containing ``RAS`` gives RAS, else one containing ``LPS`` gives LPS.
"""

from __future__ import annotations

__all__ = ["COORDINATE_SYSTEMS", "TAG", "check_coordinate_system", "space_tag",
           "system_in_comments", "system_in_field", "system_in_text"]

#: The coordinate systems a file can declare.
COORDINATE_SYSTEMS = ("LPS", "RAS")
#: The name of the tag (NRRD's word for the coordinate system).
TAG = "SPACE"


def space_tag(system: str) -> str:
    """``"SPACE=RAS"``: the tag of ``system`` as 3D Slicer writes it in text."""
    return f"{TAG}={system}"


def system_in_text(text: str | None) -> str | None:
    """The system a title, header or comment declares: RAS if it holds ``SPACE=RAS``, else
    LPS if it holds ``SPACE=LPS``, else None (case-sensitive, anywhere in the text)."""
    for system in ("RAS", "LPS"):
        if text and space_tag(system) in text:
            return system
    return None


def system_in_comments(comments) -> str | None:
    """The system the first of ``comments`` that declares one declares (PLY)."""
    return next((system for system in map(system_in_text, comments) if system), None)


def system_in_field(value: str | None) -> str | None:
    """The system a ``SPACE`` field value declares: RAS if it holds ``RAS``, else LPS if it
    holds ``LPS``, else None."""
    for system in ("RAS", "LPS"):
        if value and system in value:
            return system
    return None


def check_coordinate_system(value, where: str) -> str | None:
    """``value`` if it is None, ``"LPS"`` or ``"RAS"``; else a ValueError starting with
    ``where``."""
    if value is None or (isinstance(value, str) and value in COORDINATE_SYSTEMS):
        return value
    raise ValueError(f"{where}: coordinate_system must be None, 'LPS' or 'RAS' (3D Slicer's "
                     f"names, upper case), got {value!r}")
