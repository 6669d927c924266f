"""Reader for legacy VTK ``DATASET POLYDATA`` files (``.vtk``), ascii and binary.

Written by hand because meshio reads only UNSTRUCTURED_GRID and libigl no ``.vtk``.

Supported: file versions up to 4.2 (``POLYGONS n size`` followed by ``[k, i_1..i_k]``
cell lists) and 5.x (``POLYGONS n_offsets n_connectivity`` followed by ``OFFSETS`` and
``CONNECTIVITY`` arrays); binary data is big-endian, as the format prescribes. Polygons
are fan-triangulated and ``TRIANGLE_STRIPS`` converted to triangles; ``VERTICES`` and
``LINES`` are skipped, as are ``FIELD`` arrays and ``METADATA`` blocks of the dataset
section. Everything from ``POINT_DATA``/``CELL_DATA`` on holds attributes, not geometry,
and is not read. An ascii file that ends inside a number is refused as truncated.
"""

from __future__ import annotations

import re

import numpy as np

from ._polygons import (
    as_integers,
    check_text_end,
    counts_to_offsets,
    fan_triangulate,
    parse_int,
    parse_numbers,
    strip_bom,
    strip_triangulate,
)
from .vtk_write import decode_name

__all__ = ["read_vtk_legacy", "read_vtk_legacy_point_data", "read_vtk_legacy_title"]

_TYPES = {
    "bit": None,
    "unsigned_char": ">u1", "char": ">i1",
    "unsigned_short": ">u2", "short": ">i2",
    "unsigned_int": ">u4", "int": ">i4",
    "unsigned_long": ">u8", "long": ">i8",
    "float": ">f4", "double": ">f8",
    "vtktypeint8": ">i1", "vtktypeuint8": ">u1",
    "vtktypeint16": ">i2", "vtktypeuint16": ">u2",
    "vtktypeint32": ">i4", "vtktypeuint32": ">u4",
    "vtktypeint64": ">i8", "vtktypeuint64": ">u8",
    "vtkidtype": ">i4",  # VTK writes vtkIdType arrays as 32-bit int in legacy files
}

_CELL_SECTIONS = ("VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS")
# A line that starts a new section in the dataset part (data lines start with a number).
_KEYWORD_LINE = re.compile(rb"^[ \t]*[A-Z][A-Z_]+(?:[ \t\r]|$)", re.MULTILINE)


class _Cursor:
    """Position in the file; text lines, then data blocks in ascii or big-endian binary."""

    def __init__(self, data: bytes, name: str):
        self.data, self.name, self.pos = data, name, 0
        self.binary = False
        self.title = ""

    def error(self, message: str) -> ValueError:
        return ValueError(f"{self.name}: {message}")

    def raw_line(self) -> str | None:
        if self.pos >= len(self.data):
            return None
        end = self.data.find(b"\n", self.pos)
        end = len(self.data) if end < 0 else end
        line = self.data[self.pos:end]
        self.pos = end + 1
        return line.decode("latin-1").strip()  # every byte kept: names may be UTF-8

    def line(self) -> str | None:
        """Next non-blank line, stripped; None at the end of the file."""
        while True:
            line = self.raw_line()
            if line is None or line:
                return line

    def values(self, n: int, type_name: str, what: str) -> np.ndarray:
        """Read ``n`` values of the VTK type ``type_name``."""
        dtype = _TYPES.get(type_name.lower(), "missing")
        if dtype == "missing" or dtype is None:
            raise self.error(f"{what}: unsupported data type {type_name!r}")
        dtype = np.dtype(dtype)
        if self.binary:
            nbytes = n * dtype.itemsize
            if self.pos + nbytes > len(self.data):
                raise self.error(
                    f"{what}: file is truncated (needs {nbytes} bytes, "
                    f"{max(len(self.data) - self.pos, 0)} left)"
                )
            values = np.frombuffer(self.data, dtype, n, self.pos)
            self.pos += nbytes
            return values.astype(dtype.newbyteorder("="))
        match = _KEYWORD_LINE.search(self.data, self.pos)
        end = match.start() if match else len(self.data)
        tokens = self.data[self.pos:end].split()
        if len(tokens) != n:
            state = "file is truncated" if match is None and len(tokens) < n else "wrong count"
            raise self.error(f"{what}: expected {n} values, found {len(tokens)} ({state})")
        self.pos = end
        kind = np.float64 if dtype.kind == "f" else np.int64
        return parse_numbers(tokens, kind, self.name, what)

    def counted_values(self, n: int, type_name: str, what: str) -> np.ndarray:
        """Like :meth:`values`, but for ascii data followed by free text (FIELD arrays)."""
        if self.binary:
            return self.values(n, type_name, what)
        tokens = []
        while len(tokens) < n:
            line = self.raw_line()
            if line is None:
                raise self.error(f"{what}: file is truncated")
            tokens.extend(line.encode("latin-1").split())
        if len(tokens) != n:
            raise self.error(f"{what}: expected {n} values, found {len(tokens)}")
        return parse_numbers(tokens, self.ascii_kind(type_name, what), self.name, what)

    def ascii_kind(self, type_name: str, what: str):
        """float64 for the VTK float types, int64 for the integer types."""
        dtype = _TYPES.get(type_name.lower(), "missing")
        if dtype == "missing" or dtype is None:
            raise self.error(f"{what}: unsupported data type {type_name!r}")
        return np.float64 if np.dtype(dtype).kind == "f" else np.int64

    def skip_metadata(self) -> None:
        """Skip a METADATA block, which ends at a blank line."""
        while True:
            line = self.raw_line()
            if line is None or line == "":
                return


def _ints(words: list[str], count: int, cursor: _Cursor, line: str) -> list[int]:
    try:
        values = [parse_int(w) for w in words[1:1 + count]]
    except ValueError:
        values = []
    if len(values) != count or any(v < 0 for v in values):
        raise cursor.error(f"malformed line {line[:60]!r}")
    return values


def _read_header(cursor: _Cursor) -> tuple[int, int]:
    first = cursor.raw_line()
    match = re.match(r"#\s*vtk DataFile Version\s+(\d+)\.(\d+)", first or "", re.IGNORECASE)
    if not match:
        raise cursor.error(
            "not a legacy VTK file (the first line must be '# vtk DataFile Version x.y')"
        )
    start = cursor.pos
    cursor.raw_line()
    # the title as VTK reads it: at most 255 characters of the line
    cursor.title = cursor.data[start:cursor.pos].rstrip(b"\n")[:255].decode("latin-1")
    encoding = (cursor.line() or "").upper()
    if encoding not in ("ASCII", "BINARY"):
        raise cursor.error(f"expected ASCII or BINARY on line 3, got {encoding[:40]!r}")
    cursor.binary = encoding == "BINARY"
    dataset = (cursor.line() or "").split()
    if len(dataset) != 2 or dataset[0].upper() != "DATASET":
        raise cursor.error("missing 'DATASET' line (file is truncated or malformed)")
    if dataset[1].upper() != "POLYDATA":
        raise cursor.error(
            f"DATASET {dataset[1]} is not supported; only POLYDATA surfaces can be read"
        )
    return int(match.group(1)), int(match.group(2))


def _read_field(cursor: _Cursor, words: list[str], line: str) -> dict:
    """The arrays of a FIELD block: name (as written) -> (n_tuples, n_components)."""
    (n_arrays,) = _ints(words[1:], 1, cursor, line)
    arrays = {}
    for _ in range(n_arrays):
        header = cursor.line()
        parts = (header or "").split()
        if len(parts) != 4:
            raise cursor.error(f"malformed FIELD array line {str(header)[:60]!r}")
        n_components, n_tuples = _ints(parts, 2, cursor, header)
        values = cursor.counted_values(n_components * n_tuples, parts[3],
                                       f"FIELD array {parts[0]}")
        arrays[parts[0]] = values.reshape(n_tuples, n_components)
        _skip_following_metadata(cursor)
    return arrays


def _skip_following_metadata(cursor: _Cursor) -> None:
    saved = cursor.pos
    if cursor.line() == "METADATA":
        cursor.skip_metadata()
    else:
        cursor.pos = saved


def _read_cells(cursor: _Cursor, words, line, modern: bool, section: str):
    """Return (connectivity, offsets) of one cell section."""
    n_first, n_second = _ints(words, 2, cursor, line)
    if not modern:
        flat = cursor.values(n_second, "int", section)
        return counts_to_offsets(flat, n_first, cursor.name, section)
    arrays = {}
    for expected, count in (("OFFSETS", n_first), ("CONNECTIVITY", n_second)):
        header = (cursor.line() or "").split()
        if len(header) != 2 or header[0].upper() != expected:
            raise cursor.error(f"{section}: expected an {expected} array (file is truncated?)")
        what = f"{section} {expected}"
        arrays[expected] = as_integers(cursor.values(count, header[1], what), cursor.name, what)
        _skip_following_metadata(cursor)
    offsets = arrays["OFFSETS"] if n_first else np.zeros(1, dtype=np.int64)
    return arrays["CONNECTIVITY"], offsets


def _geometry(cursor: _Cursor, modern: bool):
    """Read the dataset part: ``(points, triangles, n_cells, line)``, ``line`` the
    ``POINT_DATA``/``CELL_DATA`` line that ends it (None at the end of the file)."""
    points, triangles, seen, n_cells = None, [], set(), 0
    while (line := cursor.line()) is not None:
        words = line.split()
        keyword = words[0].upper()
        if keyword in ("POINT_DATA", "CELL_DATA"):
            break
        if keyword in seen and keyword in ("POINTS", *_CELL_SECTIONS):
            raise cursor.error(f"the file has two {keyword} sections; VTK would keep only "
                               "the last (corrupt or concatenated file?)")
        seen.add(keyword)
        if keyword == "POINTS":
            if len(words) != 3:
                raise cursor.error(f"malformed line {line[:60]!r}")
            (n_points,) = _ints(words, 1, cursor, line)
            points = cursor.values(3 * n_points, words[2], "POINTS").reshape(-1, 3)
            _skip_following_metadata(cursor)
        elif keyword in _CELL_SECTIONS:
            connectivity, offsets = _read_cells(cursor, words, line, modern, keyword)
            n_cells += len(offsets) - 1
            if keyword == "POLYGONS":
                triangles.append(fan_triangulate(connectivity, offsets, cursor.name))
            elif keyword == "TRIANGLE_STRIPS":
                triangles.append(strip_triangulate(connectivity, offsets, cursor.name))
        elif keyword == "FIELD":
            _read_field(cursor, words, line)
        elif keyword == "METADATA":
            cursor.skip_metadata()
        else:
            raise cursor.error(f"unexpected line {line[:60]!r} in the POLYDATA section")
    if points is None:
        raise cursor.error("no POINTS section (file is truncated or not a surface)")
    return points, triangles, n_cells, line


def _open(data: bytes, name: str):
    data = strip_bom(data)  # before the header, which is text even in a binary file
    cursor = _Cursor(data, name)
    major, _ = _read_header(cursor)
    if not cursor.binary:
        check_text_end(data, name)
    return cursor, major >= 5


def read_vtk_legacy_title(data: bytes, name: str) -> str:
    """The title (second) line of a legacy VTK POLYDATA file, as VTK reads it (its first
    255 characters); the header is checked as :func:`read_vtk_legacy` checks it, the
    data are not read."""
    cursor = _Cursor(strip_bom(data), name)
    _read_header(cursor)
    return cursor.title


def read_vtk_legacy(data: bytes, name: str):
    """Parse a legacy VTK POLYDATA file; return ``(vertices (m, 3), faces (n, 3))``."""
    cursor, modern = _open(data, name)
    points, triangles, _, _ = _geometry(cursor, modern)
    if not triangles:
        raise cursor.error("no POLYGONS or TRIANGLE_STRIPS section: the file holds no surface")
    return points.astype(np.float64), np.concatenate(triangles)


# attributes of a fixed number of components: KEYWORD name type
_FIXED = {"VECTORS": 3, "NORMALS": 3, "TENSORS": 9, "TENSORS6": 6, "GLOBAL_IDS": 1,
          "PEDIGREE_IDS": 1, "EDGE_FLAGS": 1}
_ATTRIBUTES = frozenset({*_FIXED, "SCALARS", "TEXTURE_COORDINATES", "COLOR_SCALARS",
                         "LOOKUP_TABLE"})


def _attribute(cursor: _Cursor, words: list[str], line: str, n_tuples: int):
    """One attribute of a POINT_DATA/CELL_DATA section: ``(name, values (n, c))``, or
    None for a lookup table, which holds no per-point values."""
    keyword = words[0].upper()
    if len(words) not in {"SCALARS": (3, 4), "TEXTURE_COORDINATES": (4,)}.get(keyword, (3,)):
        raise cursor.error(f"malformed line {line[:60]!r}")
    if keyword in _FIXED:
        n_components, type_name = _FIXED[keyword], words[2]
    elif keyword == "SCALARS":  # SCALARS name type [components]
        n_components = _ints(words[2:], 1, cursor, line)[0] if len(words) == 4 else 1
        type_name = words[2]
        saved = cursor.pos
        if (cursor.line() or "").split()[:1] != ["LOOKUP_TABLE"]:
            cursor.pos = saved  # the table line is optional
    elif keyword == "TEXTURE_COORDINATES":  # TEXTURE_COORDINATES name dimension type
        (n_components,), type_name = _ints(words[1:], 1, cursor, line), words[3]
    else:  # COLOR_SCALARS name n, LOOKUP_TABLE name size: ascii floats or binary bytes
        (n_components,) = _ints(words[1:], 1, cursor, line)
        type_name = "unsigned_char" if cursor.binary else "float"
        if keyword == "LOOKUP_TABLE":
            n_tuples, n_components = n_components, 4
    if n_components < 1:
        raise cursor.error(f"malformed line {line[:60]!r} (no components)")
    values = cursor.values(n_tuples * n_components, type_name, f"{keyword} {words[1]}")
    _skip_following_metadata(cursor)
    return None if keyword == "LOOKUP_TABLE" else (words[1], values.reshape(n_tuples, -1))


def _attributes(cursor: _Cursor, n_tuples: int) -> tuple[dict, str | None]:
    """The arrays of one POINT_DATA or CELL_DATA section, and the line that ends it."""
    arrays = {}
    while (line := cursor.line()) is not None:
        words = line.split()
        keyword = words[0].upper()
        if keyword in ("POINT_DATA", "CELL_DATA"):
            break
        if keyword == "FIELD":
            found = _read_field(cursor, words, line)
        elif keyword == "METADATA":
            cursor.skip_metadata()
            continue
        elif keyword in _ATTRIBUTES:
            pair = _attribute(cursor, words, line, n_tuples)
            found = {} if pair is None else dict([pair])
        else:
            raise cursor.error(f"unexpected line {line[:60]!r} in the attribute data")
        for code, values in found.items():
            name = decode_name(code)
            if name in arrays:
                raise cursor.error(f"two point data arrays are named {name!r}")
            if len(values) != n_tuples:
                raise cursor.error(f"array {name!r} has {len(values)} tuples, not {n_tuples}")
            arrays[name] = values[:, 0] if values.shape[1] == 1 else values
    return arrays, line


def read_vtk_legacy_point_data(data: bytes, name: str) -> dict:
    """The ``POINT_DATA`` arrays of a legacy VTK POLYDATA file: name (decoded as
    :func:`~sklearn_gsgw.io.vtk_write.decode_name`) -> (m,) or (m, c) values."""
    cursor, modern = _open(data, name)
    points, _, n_cells, line = _geometry(cursor, modern)
    point_data = {}
    while line is not None:
        words = line.split()
        section = words[0].upper()
        (n_tuples,) = _ints(words, 1, cursor, line)
        expected = len(points) if section == "POINT_DATA" else n_cells
        if n_tuples != expected:
            raise cursor.error(f"{section} {n_tuples}: the file has {expected} "
                               f"{'points' if section == 'POINT_DATA' else 'cells'}")
        arrays, line = _attributes(cursor, n_tuples)
        if section == "POINT_DATA":
            point_data.update(arrays)
    return point_data
