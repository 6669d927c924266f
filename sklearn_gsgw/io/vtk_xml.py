"""Reader for VTK XML PolyData files (``.vtp``).

Written by hand because meshio reads no PolyData and libigl no VTK. Reads the ``Points``
and the ``Polys`` (and ``Strips``) ``connectivity``/``offsets`` arrays of every
``Piece``, in any of the three encodings VTK writes:

- ``format="ascii"``: whitespace-separated numbers;
- ``format="binary"``: base64 of a byte-count header (``header_type`` UInt32 or UInt64)
  and the data, either encoded together or separately, optionally compressed
  (``compressor="vtkZLibDataCompressor"`` or ``vtkLZMADataCompressor``: block header
  ``[n_blocks, block_size, last_block_size, compressed sizes...]``);
- ``format="appended"``: the same blocks, raw or base64, in ``<AppendedData>`` at the
  array's ``offset``.

Byte order follows the file's ``byte_order``. Pieces are concatenated; an index past its
own piece's points becomes -1, which validation reports as out of range.

Sizes are checked before memory is spent on them: every array must hold exactly the
number of values its piece declares (``3 NumberOfPoints`` coordinates,
``NumberOfPolys`` offsets, as many corners as the last offset), a compressed array's
block header must declare that many bytes and at most :data:`MAX_INFLATION` times its
compressed size, and each block is inflated incrementally up to its declared size, never
past it. Two bounds hold for the whole file before any block is inflated: its geometry
arrays (points and cells) inflate to at most :data:`MAX_FILE_INFLATION` times the file's
size, and all its arrays together to at most ``max_inflated_bytes`` (default
:data:`DEFAULT_MAX_INFLATED_BYTES`, 1 GiB). A ``<Polys>`` or ``<Strips>`` element holding
cells while its ``NumberOfPolys``/``NumberOfStrips`` is 0 or missing is refused, as is a
count without its element: no cells are dropped. Entity declarations (``<!ENTITY``),
which VTK never writes, are refused.
"""

from __future__ import annotations

import base64
import binascii
import lzma
import xml.etree.ElementTree as ET
import zlib

import numpy as np

from ._polygons import (
    as_integers,
    fan_triangulate,
    parse_int,
    parse_numbers,
    strip_triangulate,
    to_global_indices,
)

__all__ = ["DEFAULT_MAX_INFLATED_BYTES", "MAX_FILE_INFLATION", "MAX_INFLATION",
           "MAX_STRING_BYTES", "read_vtk_xml", "read_vtk_xml_point_data", "read_vtk_xml_space"]

_TYPES = {
    "Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4",
    "UInt32": "u4", "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8",
}
_DECOMPRESSORS = {
    "vtkZLibDataCompressor": zlib.decompressobj,
    "vtkLZMADataCompressor": lzma.LZMADecompressor,
}

#: Largest accepted ratio of a compressed array's declared size to its compressed size:
#: deflate cannot exceed about 1032, and real mesh arrays compress less than 20 times.
MAX_INFLATION = 1032
#: Largest accepted ratio of a file's inflated geometry arrays (points, cells) to the file's
#: size: real meshes compress less than 12 times (a planar integer grid with lzma), so a
#: larger ratio is a decompression bomb whose mesh would cost memory out of proportion.
MAX_FILE_INFLATION = 100
#: Most bytes a ``String`` array of the dataset's ``FieldData`` may hold when its
#: coordinate system is read (a name such as ``"RAS"`` takes 4).
MAX_STRING_BYTES = 1 << 16
#: Default of ``max_inflated_bytes``: the most bytes all compressed arrays of one file may
#: inflate to (1 GiB); ``load_mesh(path, max_inflated_bytes=...)`` overrides it per call.
DEFAULT_MAX_INFLATED_BYTES = 1 << 30


class _File:
    """The parsed XML tree plus what is needed to decode its binary data arrays."""

    def __init__(self, data: bytes, name: str, max_inflated_bytes: int | None, *,
                 header_only: bool = False):
        self.name, self.file_size, self.max_inflated = name, len(data), max_inflated_bytes
        self.inflated = self.geometry_inflated = 0
        self.geometry = True  # whether the array being read counts against the file ratio
        self.appended, xml_bytes = _split_appended(data, name)
        if b"<!ENTITY" in xml_bytes:
            raise ValueError(f"{name}: the XML declares entities, which a VTK file never "
                             "does; refused")
        self.root = _parse_xml(xml_bytes, name, header_only)
        if self.root.tag != "VTKFile":
            raise ValueError(f"{name}: not a VTK XML file (root element <{self.root.tag}>)")
        kind = self.root.get("type")
        if kind != "PolyData":
            raise ValueError(f"{name}: VTK XML type {kind!r} is not supported; only PolyData")
        self.order = ">" if self.root.get("byte_order") == "BigEndian" else "<"
        header = self.root.get("header_type", "UInt32")
        if header not in ("UInt32", "UInt64"):
            raise ValueError(f"{name}: unsupported header_type {header!r}")
        self.header = np.dtype(self.order + _TYPES[header])
        compressor = self.root.get("compressor")
        if compressor and compressor not in _DECOMPRESSORS:
            raise ValueError(f"{name}: unsupported compressor {compressor!r}")
        self.decompress = _DECOMPRESSORS.get(compressor) if compressor else None
        appended = self.root.find("AppendedData")
        if appended is None and self.appended is not None:  # after the part parsed
            appended = _appended_tag(xml_bytes, name)
        self.appended_base64 = appended is not None and appended.get("encoding") == "base64"

    def error(self, message: str) -> ValueError:
        return ValueError(f"{self.name}: {message}")

    def count(self, element: ET.Element, key: str) -> int:
        """A non-negative integer attribute (0 when absent)."""
        text = element.get(key, "0")
        try:
            value = parse_int(text)
        except ValueError:
            value = -1
        if value < 0:
            raise self.error(f"{key}={text[:40]!r} is not a non-negative integer")
        return value

    def array(self, element: ET.Element, what: str, n_values: int, *,
              geometry: bool = True) -> np.ndarray:
        """The ``n_values`` values of a DataArray; anything else is an error. ``geometry``:
        whether the array counts against :data:`MAX_FILE_INFLATION` (points and cells do,
        point data arrays only against ``max_inflated_bytes``)."""
        self.geometry = geometry
        type_name = element.get("type")
        if type_name not in _TYPES:
            raise self.error(f"{what}: unsupported data type {type_name!r}")
        dtype = np.dtype(self.order + _TYPES[type_name])
        fmt = element.get("format", "ascii")
        if fmt == "ascii":
            tokens = (element.text or "").encode().split()
            if len(tokens) != n_values:
                raise self._wrong_count(what, n_values, len(tokens))
            kind = np.float64 if dtype.kind == "f" else np.int64
            return parse_numbers(tokens, kind, self.name, what)
        nbytes = n_values * dtype.itemsize
        raw = self._encoded(element, fmt, what, nbytes)
        if len(raw) != nbytes:
            raise self._wrong_count(what, n_values, len(raw) / dtype.itemsize)
        return np.frombuffer(raw, dtype).astype(dtype.newbyteorder("="))

    def first_string(self, element: ET.Element, what: str) -> str:
        """The first value of a ``String`` array (its bytes up to the first NUL, UTF-8);
        compressed, the array may inflate to at most :data:`MAX_STRING_BYTES`, ascii only
        its first :data:`MAX_STRING_BYTES` numbers are read."""
        self.geometry = False
        fmt = element.get("format", "ascii")
        if fmt == "ascii":  # the bytes as numbers, each string ending in a 0
            tokens = (element.text or "").encode().split()[:MAX_STRING_BYTES]
            codes = parse_numbers(tokens, np.int64, self.name, what)
            bad = codes[(codes < 0) | (codes > 255)]
            if len(bad):
                raise self.error(f"{what}: a String array holds bytes (0 to 255), not {bad[0]}")
            raw = codes.astype(np.uint8).tobytes()
        else:
            raw = self._encoded(element, fmt, what, None)
        return raw.split(b"\0", 1)[0].decode(errors="replace")

    def _encoded(self, element: ET.Element, fmt: str, what: str, nbytes: int | None) -> bytes:
        """The bytes of a ``binary`` or ``appended`` array; ``nbytes`` the size its piece
        needs (None: the size its header declares, at most :data:`MAX_STRING_BYTES` when
        compressed)."""
        if fmt == "binary":
            return self._inline_binary((element.text or "").strip().encode(), what, nbytes)
        if fmt == "appended":
            return self._appended(self.count(element, "offset"), what, nbytes)
        raise self.error(f"{what}: unknown format {fmt!r}")

    def _wrong_count(self, what: str, expected: int, found) -> ValueError:
        found = f"{found:g}" if isinstance(found, float) else found
        return self.error(f"{what}: expected {expected} values, found {found} "
                          "(truncated file, or a count that does not match the data)")

    # --- binary blocks -------------------------------------------------------------------
    def _b64(self, text: bytes, what: str) -> bytes:
        try:
            return base64.b64decode(text, validate=False)
        except (binascii.Error, ValueError):
            raise self.error(f"{what}: invalid base64 data (truncated file?)") from None

    def _header_chars(self, n_values: int) -> int:
        return 4 * -(-n_values * self.header.itemsize // 3)

    def _inline_binary(self, text: bytes, what: str, nbytes: int) -> bytes:
        size = self.header.itemsize
        if self.decompress is None:
            joint = self._b64(text, what)
            if len(joint) >= size:
                declared = int(np.frombuffer(joint, self.header, 1)[0])
                if len(joint) - size == declared:
                    return joint[size:]
            # header and data encoded separately
            cut = self._header_chars(1)
            head = self._exact(self._b64(text[:cut], what), size, what)
            declared = int(np.frombuffer(head, self.header, 1)[0])
            return self._exact(self._b64(text[cut:], what), declared, what)
        return self._compressed_base64(text, what, nbytes)

    def _compressed_base64(self, text: bytes, what: str, nbytes: int) -> bytes:
        """Base64 block header, then the base64 of the concatenated compressed blocks."""
        first = self._b64(text[: self._header_chars(1)], what)
        if len(first) < self.header.itemsize:
            raise self.error(f"{what}: compressed data has no header (truncated file?)")
        n_blocks = int(np.frombuffer(first, self.header, 1)[0])
        cut = self._header_chars(3 + n_blocks)
        header = np.frombuffer(self._exact(self._b64(text[:cut], what),
                                           (3 + n_blocks) * self.header.itemsize, what),
                               self.header)
        data_chars = 4 * -(-sum(int(v) for v in header[3:]) // 3)
        return self._decompress_blocks(self._b64(text[cut:cut + data_chars], what), header,
                                       what, nbytes)

    def _appended(self, offset: int, what: str, nbytes: int) -> bytes:
        if self.appended is None:
            raise self.error(f"{what}: format='appended' but the file has no <AppendedData>")
        size = self.header.itemsize
        if self.appended_base64:
            text = self.appended[offset:].split(maxsplit=1)[0] if offset < len(self.appended) \
                else b""
            return self._appended_base64(text, what, nbytes)
        block = self.appended[offset:]
        if self.decompress is None:
            if len(block) < size:
                raise self.error(f"{what}: appended data is truncated")
            declared = int(np.frombuffer(block, self.header, 1)[0])
            return self._exact(block[size:size + declared], declared, what)
        if len(block) < 3 * size:
            raise self.error(f"{what}: appended data is truncated")
        n_blocks = int(np.frombuffer(block, self.header, 1)[0])
        if len(block) < (3 + n_blocks) * size:
            raise self.error(f"{what}: compressed block header is truncated (it declares "
                             f"{n_blocks} blocks)")
        header = np.frombuffer(block, self.header, 3 + n_blocks)
        return self._decompress_blocks(block[(3 + n_blocks) * size:], header, what, nbytes)

    def _appended_base64(self, text: bytes, what: str, nbytes: int) -> bytes:
        """Appended base64: arrays back to back, the size header and the data encoded
        separately (the header's base64 ends in ``=`` padding) or together, as VTK does."""
        if self.decompress is not None:
            return self._compressed_base64(text, what, nbytes)
        size, cut = self.header.itemsize, self._header_chars(1)
        header = self._exact(self._b64(text[:cut], what), size, what)
        declared = int(np.frombuffer(header, self.header, 1)[0])
        if text[cut - 1:cut] == b"=":
            data_chars = 4 * -(-declared // 3)
            return self._exact(self._b64(text[cut:cut + data_chars], what), declared, what)
        joint_chars = 4 * -(-(size + declared) // 3)
        return self._exact(self._b64(text[:joint_chars], what)[size:], declared, what)

    def _decompress_blocks(self, data: bytes, header: np.ndarray, what: str,
                           nbytes: int) -> bytes:
        """Inflate the blocks one by one, each up to its declared size and never past it,
        after checking that the declared sizes add up to the ``nbytes`` the piece needs."""
        n_blocks, block_size, last_size = (int(v) for v in header[:3])
        sizes = [int(v) for v in header[3:3 + n_blocks]]
        expected = block_size * (n_blocks - 1) + (last_size or block_size) if n_blocks else 0
        if nbytes is None and expected > MAX_STRING_BYTES:
            raise self.error(f"{what}: the compressed block header declares {expected} bytes, "
                             f"more than the {MAX_STRING_BYTES} a String array may hold here")
        if nbytes is not None and expected != nbytes:
            raise self.error(
                f"{what}: the compressed block header declares {expected} bytes, but the "
                f"piece's counts need {nbytes} (corrupt header or counts)"
            )
        if sum(sizes) > len(data):
            raise self.error(f"{what}: compressed data is truncated")
        if expected > MAX_INFLATION * sum(sizes) + 64:
            raise self.error(
                f"{what}: {sum(sizes)} compressed bytes cannot hold the declared {expected} "
                f"bytes (more than {MAX_INFLATION} times as many: corrupt header?)"
            )
        self._count_inflated(expected, what)
        blocks, start = [], 0
        for i, size in enumerate(sizes):
            limit = last_size if i == n_blocks - 1 and last_size else block_size
            blocks.append(self._inflate(data[start:start + size], limit, what))
            start += size
        return b"".join(blocks)

    def _count_inflated(self, nbytes: int, what: str) -> None:
        """Add an array's ``nbytes`` to the file's inflated total, before inflating it."""
        self.inflated += nbytes
        if self.max_inflated is not None and self.inflated > self.max_inflated:
            raise self.error(
                f"{what}: the file's compressed arrays inflate to more than "
                f"max_inflated_bytes={self.max_inflated} bytes ({self.inflated} so far); "
                "if the file is genuine, pass a larger max_inflated_bytes (or None)"
            )
        if self.geometry:
            self.geometry_inflated += nbytes
            if self.geometry_inflated > MAX_FILE_INFLATION * self.file_size:
                raise self.error(
                    f"{what}: the geometry arrays inflate to more than {MAX_FILE_INFLATION} "
                    f"times the file's {self.file_size} bytes ({self.geometry_inflated} so "
                    "far), far beyond what mesh data compress (under 12 times): refused as "
                    "a decompression bomb"
                )

    def _inflate(self, compressed: bytes, limit: int, what: str) -> bytes:
        """One block, inflated to exactly ``limit`` bytes: the output stops one byte past
        the declared size, so a block that inflates further is caught without more memory."""
        decompressor = self.decompress()
        try:
            raw = decompressor.decompress(compressed, limit + 1)
        except (zlib.error, lzma.LZMAError) as exc:
            raise self.error(f"{what}: cannot decompress data ({exc})") from None
        if len(raw) > limit:
            raise self.error(f"{what}: a compressed block inflates past its declared "
                             f"{limit} bytes (corrupt data)")
        if len(raw) < limit or not decompressor.eof:
            raise self.error(f"{what}: a compressed block inflates to {len(raw)} bytes, "
                             f"not its declared {limit} (truncated or corrupt data)")
        return raw

    def _exact(self, raw: bytes, nbytes: int, what: str) -> bytes:
        if len(raw) < nbytes:
            raise self.error(f"{what}: data is truncated ({len(raw)} of {nbytes} bytes)")
        return raw[:nbytes]


def _parse_xml(xml_bytes: bytes, name: str, header_only: bool) -> ET.Element:
    """The XML tree; with ``header_only`` only what comes before the first ``<Piece`` (the
    dataset's ``FieldData``), unless a ``<FieldData`` follows it."""
    try:
        cut = xml_bytes.find(b"<Piece") if header_only else -1
        if cut < 0 or xml_bytes.find(b"<FieldData", cut) >= 0:
            return ET.fromstring(xml_bytes)
        parser = ET.XMLPullParser(events=("start",))
        parser.feed(xml_bytes[:cut])
        root = next((element for _, element in parser.read_events()), None)
    except ET.ParseError as exc:
        raise ValueError(f"{name}: not a valid VTK XML file ({exc})") from None
    if root is None:
        raise ValueError(f"{name}: not a valid VTK XML file (no element before <Piece>)")
    return root


def _appended_tag(xml_bytes: bytes, name: str) -> ET.Element:
    """The ``<AppendedData ...>`` start tag alone, as an element (for its encoding)."""
    start = xml_bytes.find(b"<AppendedData")
    tag = xml_bytes[start:xml_bytes.find(b">", start)].rstrip(b"/")
    try:
        return ET.fromstring(tag + b"/>")
    except ET.ParseError as exc:
        raise ValueError(f"{name}: not a valid VTK XML file ({exc})") from None


def _split_appended(data: bytes, name: str):
    """Cut the raw ``<AppendedData>`` payload (after its ``_`` marker) out of the XML text."""
    start = data.find(b"<AppendedData")
    if start < 0:
        return None, data
    marker = data.find(b"_", data.find(b">", start))
    end = data.rfind(b"</AppendedData>")
    if marker < 0 or end < marker:
        raise ValueError(f"{name}: <AppendedData> is not closed (file is truncated?)")
    # raw payload may end in whitespace before the closing tag; offsets count from after '_'
    return data[marker + 1:end], data[:marker] + data[end:]


def _data_array(parent: ET.Element | None, array_name: str | None):
    if parent is None:
        return None
    arrays = parent.findall("DataArray")
    if array_name is None:
        return arrays[0] if arrays else None
    return next((a for a in arrays if a.get("Name") == array_name), None)


def _piece_cells(vtk: _File, piece: ET.Element, number: int, section: str):
    """``(connectivity, offsets)`` of a piece's ``Polys`` or ``Strips``, or None when it has
    none. Cells whose count is 0 or missing, and a count without cells, are refused."""
    key = f"NumberOf{section}"
    n_cells = vtk.count(piece, key)
    cells = piece.find(section)
    if cells is None:
        if n_cells:
            raise vtk.error(f"Piece {number}: {key}={n_cells} but the piece has no "
                            f"<{section}> element (truncated or corrupt file?)")
        return None
    connectivity = _data_array(cells, "connectivity")
    offsets = _data_array(cells, "offsets")
    if connectivity is None or offsets is None:
        if n_cells == 0 and len(cells) == 0:
            return None
        raise vtk.error(f"{section} needs 'connectivity' and 'offsets' DataArrays")
    if n_cells == 0:
        try:
            vtk.array(offsets, f"{section} offsets", 0)
            vtk.array(connectivity, f"{section} connectivity", 0)
        except ValueError:
            stated = f"{key}=0" if key in piece.attrib else f"no {key} attribute"
            raise vtk.error(
                f"Piece {number}: <{section}> holds cells but the piece has {stated}; "
                f"reading it would drop them (set {key} to the number of cells)"
            ) from None
        return None
    ends = as_integers(vtk.array(offsets, f"{section} offsets", n_cells), vtk.name,
                       f"{section} offsets")
    if ends[0] < 0 or np.any(np.diff(ends) < 0):
        raise vtk.error(f"{section} offsets: not a non-decreasing list of "
                        "non-negative ends (corrupt file?)")
    corners = as_integers(vtk.array(connectivity, f"{section} connectivity", int(ends[-1])),
                          vtk.name, f"{section} connectivity")
    return corners, np.concatenate([[0], ends])


def read_vtk_xml(data: bytes, name: str, *,
                 max_inflated_bytes: int | None = DEFAULT_MAX_INFLATED_BYTES):
    """Parse a VTK XML PolyData file; return ``(vertices (m, 3), faces (n, 3))``.

    ``max_inflated_bytes``: the most bytes the file's compressed arrays may inflate to
    (None: no absolute cap; :data:`MAX_FILE_INFLATION` still holds).
    """
    vtk = _File(data, name, max_inflated_bytes)
    pieces = vtk.root.findall("./PolyData/Piece")
    if not pieces:
        raise vtk.error("no <PolyData><Piece> element")
    vertices, faces, n_before = [], [], 0
    for number, piece in enumerate(pieces):
        points_array = _data_array(piece.find("Points"), None)
        if points_array is None:
            raise vtk.error(f"Piece {number} has no Points DataArray")
        n_points = vtk.count(piece, "NumberOfPoints")
        points = vtk.array(points_array, "Points", 3 * n_points)
        vertices.append(points.reshape(-1, 3).astype(np.float64))
        for section, triangulate in (("Polys", fan_triangulate), ("Strips", strip_triangulate)):
            cells = _piece_cells(vtk, piece, number, section)
            if cells is not None:
                local = triangulate(*cells, name)
                faces.append(to_global_indices(local, n_before, n_points))
        n_before += n_points
    if not faces:
        raise vtk.error("no Polys or Strips: the file holds no surface")
    return np.concatenate(vertices), np.concatenate(faces)


def read_vtk_xml_space(data: bytes, name: str, *,
                       max_inflated_bytes: int | None = DEFAULT_MAX_INFLATED_BYTES):
    """The first value of the ``String`` array named ``SPACE`` in the dataset's
    ``<FieldData>`` (``<VTKFile><PolyData><FieldData>``, where 3D Slicer writes the
    coordinate system), or None when there is none (or it is not a ``String`` array, or
    has no value). The XML up to the first ``<Piece>`` is parsed (the whole of it only
    when a ``<FieldData>`` comes later); the geometry is not read."""
    vtk = _File(data, name, max_inflated_bytes, header_only=True)
    fields = vtk.root.find("PolyData/FieldData")
    arrays = [] if fields is None else [a for a in fields if a.tag in ("Array", "DataArray")]
    found = next((a for a in arrays if a.get("Name") == "SPACE"), None)
    if found is None or found.get("type") != "String" or vtk.count(found, "NumberOfTuples") < 1:
        return None
    return vtk.first_string(found, "FieldData 'SPACE'")


def _piece_point_data(vtk: _File, piece: ET.Element, number: int) -> dict:
    n_points = vtk.count(piece, "NumberOfPoints")
    arrays, section = {}, piece.find("PointData")
    for element in [] if section is None else section.findall("DataArray"):
        array_name = element.get("Name")
        if not array_name:
            raise vtk.error(f"Piece {number}: a PointData DataArray has no Name")
        if array_name in arrays:
            raise vtk.error(f"Piece {number}: two PointData arrays are named {array_name!r}")
        n_components = vtk.count(element, "NumberOfComponents") if \
            "NumberOfComponents" in element.attrib else 1
        if n_components < 1:
            raise vtk.error(f"PointData {array_name!r}: NumberOfComponents is 0")
        values = vtk.array(element, f"PointData {array_name!r}", n_points * n_components,
                           geometry=False)
        arrays[array_name] = values.reshape(n_points, n_components)
    return arrays


def read_vtk_xml_point_data(data: bytes, name: str, *,
                            max_inflated_bytes: int | None = DEFAULT_MAX_INFLATED_BYTES) -> dict:
    """The ``PointData`` arrays of a VTK XML PolyData file, pieces concatenated: name ->
    (m,) or (m, c) values of the stored type. Every piece must hold the same arrays."""
    vtk = _File(data, name, max_inflated_bytes)
    pieces = vtk.root.findall("./PolyData/Piece")
    if not pieces:
        raise vtk.error("no <PolyData><Piece> element")
    per_piece = [_piece_point_data(vtk, piece, number) for number, piece in enumerate(pieces)]
    names = list(per_piece[0])
    for number, arrays in enumerate(per_piece):
        if sorted(arrays) != sorted(names):
            raise vtk.error(f"Piece {number} holds the point data arrays {sorted(arrays)}, "
                            f"piece 0 {sorted(names)}: they cannot be joined")
    joined = {key: np.concatenate([arrays[key] for arrays in per_piece]) for key in names}
    return {key: values[:, 0] if values.shape[1] == 1 else values
            for key, values in joined.items()}
