"""Writers of VTK's two PolyData formats, laid out as 3D Slicer and ParaView read them.

- **legacy** ``.vtk``: ``# vtk DataFile Version 4.2``, ``DATASET POLYDATA``,
  ``POINTS m double``, ``POLYGONS n 4n`` (``3 a b c`` cell lists of 32-bit integers), then
  ``POINT_DATA m``: the first array of 1 to 4 components as ``SCALARS name double c`` (with
  ``LOOKUP_TABLE default``; VTK makes it the active scalars) and every other array in one
  ``FIELD FieldData k`` block (``name c m double``), which VTK's reader reads with its
  default settings (it reads only the first ``SCALARS`` unless told to read all). Binary
  data are big-endian, as the format prescribes. Version 4.2 is what 3D Slicer writes (VTK
  9 reads it; readers older than VTK 9 do not read the 5.1 layout).
- **XML** ``.vtp``: ``<VTKFile type="PolyData" version="1.0">``, little-endian,
  ``header_type="UInt64"``; Float64 ``Points``, Int64 ``connectivity`` and ``offsets`` and
  Float64 ``PointData`` arrays, each ``format="binary"`` (inline base64 of the 8-byte size
  followed by the data) or ``format="ascii"``.

Array names: a legacy VTK name cannot hold white space, so :func:`encode_name` writes each
byte of the name's UTF-8 that is white space, a control or non-ascii character, ``"`` or
``%`` as ``%XX`` (two hex digits), VTK's own encoding, which its legacy reader and
:func:`~sklearn_gsgw.io.load_point_data` decode (``"effect mm"`` is written
``effect%20mm`` and read back as ``"effect mm"``). In ``.vtp`` files names are kept as
they are (XML-escaped).
"""

from __future__ import annotations

import base64
import struct
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

if TYPE_CHECKING:
    from .._trimesh import TriMesh

__all__ = ["decode_name", "encode_name", "write_vtk_legacy", "write_vtk_xml"]

_PLAIN = frozenset(range(33, 127)) - {ord('"'), ord("%")}


def encode_name(name: str) -> str:
    """VTK's legacy encoding of an array name: bytes outside ``!``..``~``, ``"`` and ``%``
    become ``%XX``."""
    return "".join(chr(b) if b in _PLAIN else f"%{b:02X}" for b in name.encode())


def decode_name(code: str) -> str:
    """The inverse of :func:`encode_name` (a ``%`` not followed by two hex digits is kept)."""
    raw, i = bytearray(), 0
    data = code.encode("latin-1", errors="replace")
    while i < len(data):
        pair = data[i + 1:i + 3]
        if data[i] == ord("%") and len(pair) == 2 and all(c in b"0123456789abcdefABCDEF"
                                                           for c in pair):
            raw.append(int(pair, 16))
            i += 3
        else:
            raw.append(data[i])
            i += 1
    return raw.decode(errors="replace")


def _legacy_block(values: np.ndarray, binary: bool, dtype: str) -> bytes:
    """A data block: big-endian ``dtype`` bytes, or one ascii line per row."""
    if binary:
        return np.ascontiguousarray(values, dtype=dtype).tobytes() + b"\n"
    return "".join(" ".join(map(repr, row)) + "\n" for row in values.tolist()).encode()


def _title(mesh: TriMesh, space: str | None) -> str:
    """``<name> written by sklearn-gsgw`` and the tag ``SPACE=<space>``, in the 255
    characters VTK reads (the name shortened); ``SPACE=`` in the name becomes ``SPACE_``,
    which declares nothing."""
    name = "".join(c if c.isprintable() and c.isascii() else "_" for c in str(mesh.name))
    signature = " written by sklearn-gsgw" + (f" SPACE={space}" if space else "")
    return name.replace("SPACE=", "SPACE_")[:255 - len(signature)] + signature


def write_vtk_legacy(mesh: TriMesh, point_data: dict, binary: bool, where: str,
                     space: str | None) -> bytes:
    """Legacy VTK 4.2 POLYDATA; ``point_data``: name -> float64 (m, c); ``space``: the
    coordinate system of the title line (None: none)."""
    m, n = mesh.n_vertices, mesh.n_faces
    out = [f"# vtk DataFile Version 4.2\n{_title(mesh, space)}\n"
           f"{'BINARY' if binary else 'ASCII'}\n"
           f"DATASET POLYDATA\nPOINTS {m} double\n".encode(),
           _legacy_block(mesh.vertices, binary, ">f8"),
           f"POLYGONS {n} {4 * n}\n".encode(),
           _legacy_block(np.c_[np.full(n, 3), mesh.faces], binary, ">i4")]
    names = list(point_data)
    first = next((k for k in names if point_data[k].shape[1] <= 4), None)
    if point_data:
        out.append(f"POINT_DATA {m}\n".encode())
    if first is not None:
        values = point_data[first]
        out += [f"SCALARS {encode_name(first)} double {values.shape[1]}\n"
                "LOOKUP_TABLE default\n".encode(), _legacy_block(values, binary, ">f8")]
    rest = [k for k in names if k != first]
    if rest:
        out.append(f"FIELD FieldData {len(rest)}\n".encode())
        for name in rest:
            values = point_data[name]
            out += [f"{encode_name(name)} {values.shape[1]} {m} double\n".encode(),
                    _legacy_block(values, binary, ">f8")]
    return b"".join(out)


def _xml_array(values: np.ndarray, vtk_type: str, attributes: str, binary: bool) -> str:
    if binary:
        raw = np.ascontiguousarray(values, dtype="<f8" if vtk_type == "Float64" else "<i8")
        text = base64.b64encode(struct.pack("<Q", raw.nbytes) + raw.tobytes()).decode()
    else:
        text = " ".join(map(repr, values.ravel().tolist()))
    encoding = "binary" if binary else "ascii"
    return (f'<DataArray type="{vtk_type}" {attributes} format="{encoding}">'
            f"{text}</DataArray>\n")


def _field_data(space: str | None) -> str:
    """The dataset's ``FieldData`` with the ``String`` array ``SPACE`` (its bytes as
    numbers, ending in 0), as 3D Slicer writes the coordinate system; ``""`` for None."""
    if not space:
        return ""
    codes = " ".join(str(b) for b in space.encode() + b"\0")
    return ('<FieldData>\n<Array type="String" Name="SPACE" NumberOfTuples="1" '
            f'format="ascii">{codes}</Array>\n</FieldData>\n')


def write_vtk_xml(mesh: TriMesh, point_data: dict, binary: bool, where: str,
                  space: str | None) -> bytes:
    """VTK XML PolyData, one piece; ``point_data``: name -> float64 (m, c); ``space``: the
    coordinate system of the ``FieldData`` (None: none)."""
    m, n = mesh.n_vertices, mesh.n_faces
    arrays = "".join(
        _xml_array(values, "Float64", f"Name={quoteattr(name)} "
                   f'NumberOfComponents="{values.shape[1]}"', binary)
        for name, values in point_data.items())
    offsets = np.arange(3, 3 * n + 1, 3, dtype=np.int64)
    return (
        '<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" '
        'byte_order="LittleEndian" header_type="UInt64">\n<PolyData>\n' + _field_data(space)
        + f'<Piece NumberOfPoints="{m}" NumberOfVerts="0" NumberOfLines="0" '
        f'NumberOfStrips="0" NumberOfPolys="{n}">\n'
        + (f"<PointData>\n{arrays}</PointData>\n" if point_data else "")
        + "<Points>\n" + _xml_array(mesh.vertices, "Float64", 'Name="Points" '
                                    'NumberOfComponents="3"', binary) + "</Points>\n"
        + "<Polys>\n" + _xml_array(mesh.faces, "Int64", 'Name="connectivity"', binary)
        + _xml_array(offsets, "Int64", 'Name="offsets"', binary) + "</Polys>\n"
        "</Piece>\n</PolyData>\n</VTKFile>\n"
    ).encode()
