"""Reader for Object File Format files (``.off``), ascii.

Written in Python, although libigl reads OFF, because libigl 2.6 kills the process on
a face ``1 0``, silently drops faces with two corners, does not compare the face count
with its header and prints its parse errors on stdout.

Layout: a keyword line (``OFF``, or ``COFF``, ``NOFF``, ``CNOFF``, ``STOFF``, ...: the
letters only add per-vertex colours, normals or texture coordinates after ``x y z``),
the counts ``n_vertices n_faces [n_edges]`` (on the keyword line or the next one), then
one line per vertex and one line per face ``k i_1 .. i_k [colour]``. ``#`` starts a
comment. Both declared counts are compared with the data: fewer lines than declared is a
truncated file, more lines than declared a count lower than the data; both are errors, as
are faces with fewer than 3 corners (named by their line). Polygons are fan-triangulated.
"""

from __future__ import annotations

import re

import numpy as np

from ._polygons import check_text_end, fan_triangulate, parse_int, parse_numbers, strip_bom

__all__ = ["read_off"]

_KEYWORD = re.compile(rb"(ST)?C?N?(4)?(n)?OFF")


def _content_lines(data: bytes):
    """``(line numbers, texts)`` of the non-blank lines, comments removed."""
    lines = data.split(b"\n")
    if b"#" in data:
        lines = [line.split(b"#", 1)[0] for line in lines]
    numbers = [i for i, line in enumerate(lines, 1) if line.strip()]
    return numbers, [lines[i - 1] for i in numbers]


def _header(numbers, texts, name: str):
    """The declared counts and the index of the first data line."""
    words = texts[0].split() if texts else []
    keyword = _KEYWORD.fullmatch(words[0]) if words else None
    if keyword is None:
        raise ValueError(f"{name}: not an OFF file (the first line must be 'OFF', 'COFF', "
                         "'NOFF', ...)")
    if keyword[2] or keyword[3] or words[1:2] == [b"BINARY"]:
        raise ValueError(f"{name}: {b' '.join(words[:2]).decode(errors='replace')!r}: only "
                         "3-D ascii OFF files are supported")
    counts, first = words[1:], 1
    if not counts:
        counts = texts[1].split() if len(texts) > 1 else []
        first = 2
    try:
        n_vertices, n_faces = (parse_int(c) for c in counts[:2])
        if len(counts) < 2 or len(counts) > 3 or n_vertices < 0 or n_faces < 0:
            raise ValueError
    except ValueError:
        line = numbers[first - 1] if first - 1 < len(numbers) else len(numbers) + 1
        raise ValueError(
            f"{name}: line {line}: expected the counts 'n_vertices n_faces [n_edges]', got "
            f"{b' '.join(counts).decode(errors='replace')[:60]!r}"
        ) from None
    return n_vertices, n_faces, first


def _vertices(numbers, texts, name: str) -> np.ndarray:
    rows = [text.split() for text in texts]
    if all(len(words) == 3 for words in rows):
        tokens = b" ".join(texts).split()
        return parse_numbers(tokens, np.float64, name, "OFF vertices").reshape(-1, 3)
    for number, words in zip(numbers, rows, strict=True):
        if len(words) < 3:
            raise ValueError(f"{name}: line {number}: a vertex needs 3 coordinates, got "
                             f"{len(words)} (truncated or malformed file?)")
    flat = [w for words in rows for w in words[:3]]
    return parse_numbers(flat, np.float64, name, "OFF vertices").reshape(-1, 3)


def _faces(numbers, texts, name: str) -> np.ndarray:
    rows = [text.split() for text in texts]
    if all(len(words) == 4 and words[0] == b"3" for words in rows):
        tokens = b" ".join(texts).split()
        return parse_numbers(tokens, np.int64, name, "OFF faces").reshape(-1, 4)[:, 1:]
    connectivity, sizes = [], []
    for number, text, words in zip(numbers, texts, rows, strict=True):
        try:
            k = parse_int(words[0])
            corners = [parse_int(w) for w in words[1:1 + k]]
        except ValueError:
            raise ValueError(f"{name}: line {number}: a face must be 'k i_1 .. i_k' with "
                             f"integers, got {text.strip()[:60].decode(errors='replace')!r}"
                             ) from None
        if k < 3:
            raise ValueError(f"{name}: line {number}: a face needs at least 3 corners, "
                             f"got {k}")
        if len(corners) < k:
            raise ValueError(f"{name}: line {number}: the face declares {k} corners but "
                             f"lists {len(corners)} (truncated or malformed file?)")
        connectivity.extend(corners)
        sizes.append(k)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    return fan_triangulate(np.array(connectivity, dtype=np.int64), offsets, name)


def read_off(data: bytes, name: str):
    """Parse an OFF file; return ``(vertices (m, 3), faces (n, 3))``."""
    data = strip_bom(data)
    numbers, texts = _content_lines(data)
    n_vertices, n_faces, first = _header(numbers, texts, name)
    available = len(texts) - first
    if available < n_vertices + n_faces:
        raise ValueError(
            f"{name}: the OFF header declares {n_vertices} vertices and {n_faces} faces, "
            f"but the file has only {available} data lines (truncated file?)"
        )
    if available > n_vertices + n_faces:
        extra = numbers[first + n_vertices + n_faces]
        raise ValueError(
            f"{name}: the OFF header declares {n_vertices} vertices and {n_faces} faces, "
            f"but {available - n_vertices - n_faces} more data lines follow, from line "
            f"{extra} (a count lower than the data?)"
        )
    if n_faces == 0 or n_vertices == 0:
        raise ValueError(f"{name}: the OFF header declares {n_vertices} vertices and "
                         f"{n_faces} faces: the file holds no surface")
    check_text_end(data, name)
    middle = first + n_vertices
    vertices = _vertices(numbers[first:middle], texts[first:middle], name)
    return vertices, _faces(numbers[middle:], texts[middle:], name)
