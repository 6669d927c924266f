"""Reader for Wavefront OBJ files (``.obj``), ascii.

Written in Python, although libigl reads OBJ, because libigl 2.6 kills the process on a
face with one corner and silently drops faces with two. Vertices are the first three
numbers of each ``v`` line (a ``w`` or vertex colours after them are ignored); faces
are the ``f`` lines (and ``fo``, their obsolete spelling), whose corners may be ``v``,
``v/vt``, ``v//vn`` or ``v/vt/vn`` and negative (relative: ``-1`` is the latest vertex
defined above the face). Polygons are fan-triangulated. Other statements (``vt``, ``vn``,
``g``, ``usemtl``, ``l``, ...) are not geometry of the surface and are skipped.

OBJ declares no counts, so a file cut at a line end reads as a smaller mesh (validation
then reports what is missing); a file cut inside its last number is refused.
"""

from __future__ import annotations

import re

import numpy as np

from ._polygons import (
    check_text_end,
    fan_triangulate,
    is_number,
    line_number,
    parse_numbers,
    strip_bom,
)

__all__ = ["read_obj", "read_obj_comment"]

# a "v" or "f" statement (or "fo", the obsolete face keyword; not vt, vn, ...) and the rest
# of its line
_STATEMENT = re.compile(rb"^[ \t]*(v|fo|f)[ \t]+([^\n]*)", re.MULTILINE)
_CORNER_SUFFIX = re.compile(rb"/\S*")


def _payloads(data: bytes):
    """``(keyword, text after it without comment, byte offset of the line)`` of each
    ``v`` and ``f`` line, in file order."""
    rows = []
    for match in _STATEMENT.finditer(data):
        text = match.group(2)
        if b"#" in text:
            text = text.split(b"#", 1)[0]
        rows.append((match.group(1), text, match.start()))
    return rows


def _vertices(rows, data: bytes, name: str) -> np.ndarray:
    texts = [text for _, text, _ in rows]
    if all(len(text.split()) == 3 for text in texts):
        tokens = b" ".join(texts).split()
        return parse_numbers(tokens, np.float64, name, "OBJ vertices").reshape(-1, 3)
    coordinates = []
    for text, (_, _, start) in zip(texts, rows, strict=True):
        words = text.split()
        if len(words) < 3:
            raise ValueError(
                f"{name}: line {line_number(data, start)}: a vertex needs 3 coordinates, "
                f"got {len(words)} (truncated or malformed file?)"
            )
        coordinates.extend(words[:3])
    return parse_numbers(coordinates, np.float64, name, "OBJ vertices").reshape(-1, 3)


def _faces(rows, vertex_rows_before: np.ndarray, data: bytes, name: str) -> np.ndarray:
    texts = [_CORNER_SUFFIX.sub(b"", text) for _, text, _ in rows]
    sizes = np.array([len(text.split()) for text in texts], dtype=np.int64)
    short = np.flatnonzero(sizes < 3)
    if len(short):
        first = int(short[0])
        raise ValueError(
            f"{name}: line {line_number(data, rows[first][2])}: a face needs at least 3 "
            f"corners, got {sizes[first]} ({len(short)} such face"
            f"{'s' if len(short) > 1 else ''} in the file)"
        )
    corner_text = b" ".join(texts)
    try:
        if b"_" in corner_text:  # int() reads 1_0 as 10
            raise ValueError
        corners = np.array(corner_text.split(), dtype=np.int64)
    except (ValueError, OverflowError):
        bad = next(i for i, text in enumerate(texts)
                   if not all(is_number(t, np.int64) for t in text.split()))
        raise ValueError(
            f"{name}: line {line_number(data, rows[bad][2])}: face corners must be "
            f"integer vertex numbers, got {texts[bad].strip()[:60].decode(errors='replace')!r}"
        ) from None
    n_before = np.repeat(vertex_rows_before, sizes)
    # 1-based; negative counts back from the latest vertex; 0 or past the start is invalid
    index = np.where(corners > 0, corners - 1, n_before + corners)
    index = np.where((corners == 0) | (index < 0), -1, index)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    return fan_triangulate(index, offsets, name)


def read_obj_comment(data: bytes, name: str) -> str:
    """The comment that opens an OBJ file, as VTK's reader gives it: the text after ``#``
    of each line from the first on while the lines are comments (blanks before ``#`` are
    skipped, a blank line ends it), one line each. The vertices and faces are not read."""
    data, comment, start = strip_bom(data), [], 0
    while start < len(data):
        end = data.find(b"\n", start)
        end = len(data) if end < 0 else end
        text = data[start:end].lstrip(b" \t")
        if not text.startswith(b"#"):
            break
        comment.append(text[1:].lstrip(b" \t").rstrip(b"\r").decode("latin-1") + "\n")
        start = end + 1
    return "".join(comment)


def read_obj(data: bytes, name: str):
    """Parse an OBJ file; return ``(vertices (m, 3), faces (n, 3))``."""
    data = strip_bom(data)
    check_text_end(data, name)
    rows = _payloads(data)
    is_vertex = np.array([keyword == b"v" for keyword, _, _ in rows], dtype=bool)
    vertex_rows = [row for row, v in zip(rows, is_vertex, strict=True) if v]
    face_rows = [row for row, v in zip(rows, is_vertex, strict=True) if not v]
    if not vertex_rows:
        raise ValueError(f"{name}: no vertices: the file has no 'v' lines (not an OBJ "
                         "mesh?)")
    if not face_rows:
        raise ValueError(f"{name}: no faces: the file has no 'f' lines, so it holds no "
                         "surface (truncated file?)")
    vertices = _vertices(vertex_rows, data, name)
    before = np.cumsum(is_vertex)[~is_vertex]  # vertices defined above each face line
    return vertices, _faces(face_rows, before, data, name)
