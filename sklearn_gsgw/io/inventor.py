"""Reader for Open Inventor / VRML 1.0 ascii files (``.iv``), as in the Brown wrist database.

Written by hand because neither libigl nor meshio nor trimesh reads them. The geometry
is ``Coordinate3 { point [x y z, ...] }`` followed by ``IndexedFaceSet { coordIndex
[a, b, c, -1, ...] }``; each face set indexes the most recent ``Coordinate3``, and
several shapes are concatenated (an index past its own ``Coordinate3`` becomes -1, which
validation reports as out of range). Commas are optional, ``#`` starts a comment, faces
with more than 3 corners are fan-triangulated and a missing final ``-1`` is accepted.
Parsing is vectorized: the file is tokenized once and numbers are converted by numpy.
"""

from __future__ import annotations

import re

import numpy as np

from ._polygons import fan_triangulate, parse_numbers, strip_bom, to_global_indices

__all__ = ["read_inventor"]

_HEADER = re.compile(rb"\A\s*#\s*(VRML V1\.0|Inventor V[12]\.\d+)\s+ascii", re.IGNORECASE)
_COMMENT = re.compile(rb"#[^\n]*")
# node name, then the field name, then the bracketed list (lists hold no nested brackets)
_FIELD = re.compile(
    rb"\b(Coordinate3|IndexedFaceSet)\s*\{[^{}]*?"
    rb"\b(point|coordIndex)\s*(\[[^\]]*\]?|[-+\d.eE\s,]+)"
)
_SEPARATORS = bytes.maketrans(b",[]", b"   ")


def _numbers(block: bytes, dtype, name: str, what: str) -> np.ndarray:
    if block.startswith(b"[") and not block.rstrip().endswith(b"]"):
        raise ValueError(f"{name}: {what}: the list has no closing ']' (file is truncated?)")
    tokens = block.translate(_SEPARATORS).split()
    return parse_numbers(tokens, dtype, name, what)


def _faces_from_index(index: np.ndarray, name: str) -> np.ndarray:
    """Split a ``coordIndex`` list at its ``-1`` separators and triangulate the polygons."""
    if len(index) and index[-1] != -1:
        index = np.append(index, -1)
    ends = np.flatnonzero(index == -1)
    corners = np.delete(index, ends)
    starts = np.concatenate([[0], ends[:-1] + 1])
    sizes = ends - starts
    empty = sizes == 0  # tolerate "-1, -1"
    offsets = np.concatenate([[0], np.cumsum(sizes[~empty])])
    if np.any(corners < 0):
        raise ValueError(f"{name}: coordIndex holds negative indices other than -1")
    return fan_triangulate(corners, offsets, name)


def read_inventor(data: bytes, name: str):
    """Parse an Open Inventor / VRML 1.0 ascii file; return ``(vertices, faces)``."""
    data = strip_bom(data)
    if not _HEADER.match(data):
        raise ValueError(
            f"{name}: not an Open Inventor / VRML 1.0 ascii file "
            "(the first line must be '#VRML V1.0 ascii' or '#Inventor V2.1 ascii')"
        )
    text = _COMMENT.sub(b"", data)
    coordinates, faces, current = [], [], None  # current: start of the latest Coordinate3
    n_points = 0
    for match in _FIELD.finditer(text):
        node, field, block = match.group(1), match.group(2), match.group(3)
        if node == b"Coordinate3" and field == b"point":
            points = _numbers(block, np.float64, name, "Coordinate3 point")
            if len(points) % 3:
                raise ValueError(
                    f"{name}: Coordinate3 point holds {len(points)} numbers, not a multiple of 3"
                )
            current = n_points
            coordinates.append(points.reshape(-1, 3))
            n_points += len(coordinates[-1])
        elif node == b"IndexedFaceSet" and field == b"coordIndex":
            if current is None:
                raise ValueError(f"{name}: IndexedFaceSet before any Coordinate3 node")
            index = _numbers(block, np.int64, name, "IndexedFaceSet coordIndex")
            local = _faces_from_index(index, name)
            faces.append(to_global_indices(local, current, len(coordinates[-1])))
    if not coordinates:
        raise ValueError(f"{name}: no 'Coordinate3 {{ point [...] }}' node found")
    if not faces:
        raise ValueError(f"{name}: no 'IndexedFaceSet {{ coordIndex [...] }}' node found")
    return np.concatenate(coordinates), np.concatenate(faces)
