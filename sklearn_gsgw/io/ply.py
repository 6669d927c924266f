"""Reader for PLY files (``.ply``): ascii, binary little-endian and binary big-endian.

Written by hand, although libigl has a PLY reader, because libigl 2.6 returns polygon
faces untriangulated, silently reads past the end of a truncated binary file, and
aborts the Python process on some truncated files. Vertices are the ``x, y, z``
properties of the ``vertex`` element; faces are the ``vertex_indices`` (or
``vertex_index``) list of the ``face`` element, fan-triangulated. Other elements and
properties are skipped. Element blocks with a constant list length (the usual
all-triangle mesh) are decoded by numpy in one step; for lists of varying lengths, one
pass over the items records only the lengths (each item starts where the previous one
ends), then numpy gathers every property at once.

Declared element counts are compared with the data: before anything is allocated, an
element must fit in what is left of the file (each item takes at least its scalars and
list counts), and after the last element nothing but a line end may follow (data left
over means a count lower than the data). An ascii file that ends inside a number is
refused as truncated.
"""

from __future__ import annotations

import re
import struct
from array import array
from typing import NamedTuple

import numpy as np

from ._polygons import (
    as_integers,
    check_text_end,
    fan_triangulate,
    parse_int,
    parse_numbers,
    strip_bom,
)

__all__ = ["read_ply", "read_ply_comments"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_FACE_LISTS = ("vertex_indices", "vertex_index")
_END_HEADER = re.compile(rb"^[ \t]*end_header[ \t\r]*$", re.MULTILINE)  # a line, not a word


class _Element:
    def __init__(self, name: str, count: int):
        self.name, self.count = name, count
        self.properties = []  # (name, dtype, list count dtype or None)

    @property
    def has_lists(self) -> bool:
        return any(p[2] is not None for p in self.properties)


def _parse_header(data: bytes, name: str):
    match = _END_HEADER.search(data)
    if not data.startswith(b"ply") or match is None:
        raise ValueError(f"{name}: not a PLY file (no 'ply' ... 'end_header' header)")
    end = match.start()
    newline = data.find(b"\n", end)
    body_start = len(data) if newline < 0 else newline + 1
    fmt, elements, comments = None, [], []
    for raw in data[:end].decode("ascii", errors="replace").splitlines()[1:]:
        words = raw.split()
        if words[:1] == ["comment"]:
            comments.append(raw.split(None, 1)[1] if len(words) > 1 else "")
        if not words or words[0] in ("comment", "obj_info"):
            continue
        try:
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                if parse_int(words[2]) < 0:
                    raise ValueError
                elements.append(_Element(words[1], parse_int(words[2])))
            elif words[0] == "property" and words[1] == "list":
                elements[-1].properties.append(
                    (words[4], np.dtype(_TYPES[words[3]]), np.dtype(_TYPES[words[2]]))
                )
            elif words[0] == "property":
                elements[-1].properties.append((words[2], np.dtype(_TYPES[words[1]]), None))
            else:
                raise ValueError
        except (IndexError, KeyError, ValueError):
            raise ValueError(f"{name}: malformed PLY header line {raw[:60]!r}") from None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"{name}: unknown PLY format {fmt!r}")
    _check_unique(elements, name)
    return fmt, elements, body_start, comments


def _check_unique(elements, name: str) -> None:
    """One vertex and one face element, and distinct property names in each element: of
    two, one would be dropped without a word."""
    for kind in ("vertex", "face"):
        n = sum(e.name == kind for e in elements)
        if n > 1:
            raise ValueError(f"{name}: the PLY header declares {n} '{kind}' elements; a mesh "
                             "file has one")
    for element in elements:
        names = [p[0] for p in element.properties]
        twice = next((p for i, p in enumerate(names) if p in names[:i]), None)
        if twice is not None:
            raise ValueError(f"{name}: the PLY element '{element.name}' declares the property "
                             f"'{twice}' twice")


class _Lists(NamedTuple):
    """A list property of varying lengths: item i is ``values[offsets[i]:offsets[i + 1]]``."""

    values: np.ndarray
    offsets: np.ndarray


class _Body:
    """Item-by-item reading, for elements whose list lengths vary (the start of each item
    depends on the previous one). One pass over the items records only the list lengths;
    then each property is gathered from the element's data at once, so memory stays a
    small multiple of the data. Subclasses give the size of a value in their units (1 for
    ascii values, the byte size for binary), a reader of list counts and the data."""

    def _read_items(self, element: _Element) -> dict:
        plan = [(self._size(dtype), None, 0) if count_type is None else
                (self._size(count_type), self._counter(count_type), self._size(dtype))
                for _, dtype, count_type in element.properties]
        lengths, pos, end = array("q"), self.pos, self._end()
        for _ in range(element.count):
            for size, count, value_size in plan:
                if count is not None:
                    if pos + size > end:
                        raise _truncated(self.name, element)
                    k = count(pos)
                    if pos + size + k * value_size > end:  # also keeps k within int64
                        raise _truncated(self.name, element)
                    lengths.append(k)
                    pos += k * value_size
                pos += size
        if pos > end:
            raise _truncated(self.name, element)
        columns = self._gather(element, np.frombuffer(lengths, np.int64), pos)
        self.pos = pos
        return columns

    def _gather(self, element: _Element, lengths: np.ndarray, stop: int) -> dict:
        """Label each unit of the element's data with its property (the counts of the lists
        with one more label), then take each property's units in order."""
        props, n = element.properties, element.count
        lengths = lengths.reshape(n, sum(p[2] is not None for p in props))
        labels, sizes, j = [], [], 0  # per item: label and size in units of each segment
        for i, (_, dtype, count_type) in enumerate(props):
            if count_type is None:
                labels.append(i)
                sizes.append(self._size(dtype))
            else:
                labels += [len(props), i]
                sizes += [self._size(count_type), (j, self._size(dtype))]
                j += 1
        segments = np.empty((n, len(sizes)), dtype=np.int64)
        for column, size in enumerate(sizes):
            segments[:, column] = size if isinstance(size, int) else lengths[:, size[0]] * size[1]
        labels = np.array(labels, dtype=np.min_scalar_type(len(props)))
        unit_labels = np.repeat(np.tile(labels, n), segments.ravel())
        del segments
        data, columns, j = self._units(stop), {}, 0
        for i, (prop, dtype, count_type) in enumerate(props):
            values = self._values(data[unit_labels == i], dtype)
            if count_type is None:
                columns[prop] = values
            else:
                columns[prop] = _Lists(values, np.concatenate([[0], np.cumsum(lengths[:, j])]))
                j += 1
        return columns


class _AsciiBody(_Body):
    def __init__(self, data: bytes, name: str):
        self.values = parse_numbers(data.split(), np.float64, name, "PLY data")
        self.pos, self.name = 0, name

    def check_fits(self, element: _Element) -> None:
        """Each item takes at least one value per property."""
        if element.count * len(element.properties) > len(self.values) - self.pos:
            raise _truncated(self.name, element)

    def leftover(self) -> str | None:
        extra = len(self.values) - self.pos
        return f"{extra} values" if extra else None

    def read(self, element: _Element) -> dict:
        n_props = len(element.properties)
        if not element.has_lists:
            block = self._take(element.count * n_props, element)
            table = block.reshape(element.count, n_props)
            return {p[0]: table[:, i] for i, p in enumerate(element.properties)}
        if n_props == 1 and element.count:
            k = self._peek()
            block = self.values[self.pos:self.pos + element.count * (k + 1)]
            if len(block) == element.count * (k + 1) and np.all(block[:: k + 1] == k):
                self.pos += len(block)
                table = block.reshape(element.count, k + 1)[:, 1:]
                return {element.properties[0][0]: table}
        return self._read_items(element)

    def _size(self, dtype) -> int:
        return 1

    def _end(self) -> int:
        return len(self.values)

    def _counter(self, count_type):
        values, name = self.values, self.name
        return lambda pos: _list_length(values[pos], name)

    def _units(self, stop: int) -> np.ndarray:
        return self.values[self.pos:stop]

    def _values(self, units: np.ndarray, dtype) -> np.ndarray:
        return units

    def _peek(self) -> int:
        if self.pos >= len(self.values):
            raise ValueError(f"{self.name}: PLY data is truncated")
        return _list_length(self.values[self.pos], self.name)

    def _take(self, n: int, element: _Element) -> np.ndarray:
        block = self.values[self.pos:self.pos + n]
        if len(block) < n:
            raise ValueError(
                f"{self.name}: PLY data is truncated in element '{element.name}' "
                f"({element.count} declared)"
            )
        self.pos += n
        return block


class _BinaryBody(_Body):
    def __init__(self, data: bytes, order: str, name: str):
        self.data, self.order, self.pos, self.name = data, order, 0, name

    def check_fits(self, element: _Element) -> None:
        """Each item takes at least its scalars and its list counts."""
        least = sum((p[2] or p[1]).itemsize for p in element.properties)
        if element.count * least > len(self.data) - self.pos:
            raise _truncated(self.name, element)

    def leftover(self) -> str | None:
        extra = self.data[self.pos:]
        return f"{len(extra)} bytes" if extra not in (b"", b"\n", b"\r\n") else None

    def _dtype(self, dtype: np.dtype) -> np.dtype:
        return dtype.newbyteorder(self.order)

    def read(self, element: _Element) -> dict:
        if not element.has_lists:
            return self._structured(element, None)
        if element.count:
            counts = self._first_list_counts(element)
            if counts is not None:
                block = self._structured(element, counts, check=True)
                if block is not None:
                    return block
        return self._read_items(element)

    def _size(self, dtype: np.dtype) -> int:
        return dtype.itemsize

    def _end(self) -> int:
        return len(self.data)

    def _counter(self, count_type: np.dtype):
        unpack, data, name = struct.Struct(self.order + count_type.char).unpack_from, \
            self.data, self.name
        if count_type.kind == "u":
            return lambda pos: unpack(data, pos)[0]
        return lambda pos: _list_length(unpack(data, pos)[0], name)

    def _units(self, stop: int) -> np.ndarray:
        return np.frombuffer(self.data, np.uint8, stop - self.pos, self.pos)

    def _values(self, units: np.ndarray, dtype: np.dtype) -> np.ndarray:
        return np.frombuffer(units, self._dtype(dtype)).astype(dtype.newbyteorder("="))

    def _first_list_counts(self, element: _Element):
        """List lengths of the first item, assuming they hold for every item; None when the
        first item does not fit in the file (or in a numpy record)."""
        pos, counts = self.pos, {}
        for prop, dtype, count_type in element.properties:
            if count_type is None:
                pos += dtype.itemsize
                continue
            if pos + count_type.itemsize > len(self.data):
                return None
            k = _list_length(np.frombuffer(self.data, self._dtype(count_type), 1, pos)[0],
                             self.name)
            counts[prop] = k
            pos += count_type.itemsize + k * dtype.itemsize
        if pos > len(self.data) or pos - self.pos > np.iinfo(np.int32).max:
            return None  # the item loop says where the data is truncated
        return counts

    def _structured(self, element: _Element, counts, check: bool = False):
        fields = []
        for prop, dtype, count_type in element.properties:
            if count_type is None:
                fields.append((prop, self._dtype(dtype)))
            else:
                fields.append((prop + "#count", self._dtype(count_type)))
                fields.append((prop, self._dtype(dtype), (counts[prop],)))
        record = np.dtype(fields)
        nbytes = record.itemsize * element.count
        if self.pos + nbytes > len(self.data):
            if check:
                return None  # maybe variable list lengths; the item loop says if truncated
            raise ValueError(
                f"{self.name}: PLY data is truncated in element '{element.name}' "
                f"({element.count} declared)"
            )
        table = np.frombuffer(self.data, record, element.count, self.pos)
        if check and any(np.any(table[p + "#count"] != k) for p, k in counts.items()):
            return None
        self.pos += nbytes
        return {p[0]: table[p[0]].astype(p[1].newbyteorder("=")) for p in element.properties}


def _list_length(value, name: str) -> int:
    """A list's length: a non-negative whole number (ascii values are parsed as floats)."""
    try:
        k = int(value)
    except (ValueError, OverflowError):  # NaN, infinity
        k = -1
    if k < 0 or k != value:
        shown = value.item() if isinstance(value, np.generic) else value
        raise ValueError(f"{name}: PLY list length {shown!r} is not a non-negative "
                         "integer (corrupt file?)")
    return k


def _truncated(name: str, element: _Element) -> ValueError:
    return ValueError(
        f"{name}: PLY data is truncated in element '{element.name}' ({element.count} declared)"
    )


def _faces(lists, name: str) -> np.ndarray:
    """Triangulate a list property: a (n, k) array (constant length) or :class:`_Lists`."""
    if isinstance(lists, _Lists):
        return fan_triangulate(_integers(lists.values, name), lists.offsets, name)
    offsets = np.arange(len(lists) + 1, dtype=np.int64) * lists.shape[1]
    return fan_triangulate(_integers(lists, name).ravel(), offsets, name)


def _integers(values: np.ndarray, name: str) -> np.ndarray:
    """Face indices as int64; ascii PLY values are parsed as floats and must be whole."""
    return as_integers(values, name, "PLY face indices")


def read_ply_comments(data: bytes, name: str) -> list[str]:
    """The ``comment`` lines of a PLY header, each the text after the keyword, in order;
    the header is checked as :func:`read_ply` checks it, the data are not read."""
    return _parse_header(strip_bom(data), name)[3]


def read_ply(data: bytes, name: str):
    """Parse a PLY file; return ``(vertices (m, 3), faces (n, 3))``."""
    data = strip_bom(data)  # before the header, which is text even in a binary file
    fmt, elements, body_start, _ = _parse_header(data, name)
    body = data[body_start:]
    if fmt == "ascii":
        check_text_end(data, name)
        reader = _AsciiBody(body, name)
    else:
        reader = _BinaryBody(body, "<" if fmt == "binary_little_endian" else ">", name)
    vertices = faces = None
    for element in elements:
        reader.check_fits(element)
        columns = reader.read(element) if element.properties else {}
        if element.name == "vertex":
            missing = [c for c in "xyz" if c not in columns]
            if missing:
                raise ValueError(f"{name}: PLY vertex element has no {', '.join(missing)}")
            lists = [p[0] for p in element.properties if p[0] in ("x", "y", "z")
                     and p[2] is not None]
            if lists:
                raise ValueError(f"{name}: PLY vertex coordinates {', '.join(lists)} are "
                                 "declared as lists, not scalars")
            vertices = np.stack([np.asarray(columns[c], dtype=np.float64) for c in "xyz"], axis=1)
        elif element.name == "face":
            key = next((k for k in _FACE_LISTS if k in columns), None)
            declared = {p[0]: p[2] for p in element.properties}
            if key is None or declared[key] is None:
                raise ValueError(f"{name}: PLY face element has no vertex_indices list")
            if element.count == 0:
                raise ValueError(f"{name}: the PLY header declares 0 faces: the file holds no "
                                 "surface")
            faces = _faces(columns[key], name)
    if vertices is None or faces is None:
        raise ValueError(f"{name}: PLY file has no vertex or no face element")
    extra = reader.leftover()
    if extra:
        counts = ", ".join(f"{e.count} {e.name}" for e in elements)
        raise ValueError(
            f"{name}: {extra} of data follow the declared elements ({counts}): "
            "a count lower than the data, or trailing garbage"
        )
    return vertices, faces
