"""Reader for STL files (``.stl``), binary and ascii.

Written in Python (libigl's reader prints its errors on stdout and takes a binary file
at its word). STL stores three corners per triangle; exact duplicate corners are merged
in order of first appearance, which gives back the shared vertices of the mesh that was
written.

- **Binary**: an 80-byte header, a uint32 triangle count ``n`` and 50 bytes per
  triangle (normal, three corners as float32, a uint16 attribute), so the file has
  exactly ``84 + 50 n`` bytes. A file of that size is binary, whatever its header says
  (some writers start the header with ``solid``).
- **Ascii**: text (no NUL byte) that starts with ``solid`` (after any blank lines; the
  solid's name may be of any length) ... ``facet normal nx ny nz outer loop vertex x y z`` (three
  times) ``endloop endfacet`` ... ``endsolid``. Each facet must have exactly three
  vertices and the file must end with ``endsolid``.

Anything else, in particular a binary file whose size is not ``84 + 50 n`` (truncated,
or with more triangles than its count), is refused.
"""

from __future__ import annotations

import re

import numpy as np

from ._polygons import line_number, merge_exact_duplicates, parse_numbers, strip_bom

__all__ = ["read_stl", "read_stl_header"]

_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
_NUMBER = rb"(\S+)"
_FACET = re.compile(
    rb"\bfacet\s+normal\s+\S+\s+\S+\s+\S+\s+outer\s+loop\s+"
    + rb"\s+".join([rb"vertex\s+" + rb"\s+".join([_NUMBER] * 3)] * 3)
    + rb"\s+endloop\s+endfacet\b",
    re.IGNORECASE,
)
_END = re.compile(rb"\bendsolid\b[^\n]*\Z", re.IGNORECASE)  # the last line, or the one line
_FACET_START = re.compile(rb"\bfacet\b", re.IGNORECASE)
# the solid's names, free text that may hold the word "facet": after "solid" at the start
# of a line (\n or \r) up to its end or the first "facet normal" (a file written on one
# line), and after "endsolid" up to the end of its line
_NAME_LINE = re.compile(rb"(?:^|(?<=\r))[ \t]*solid\b(?:(?!\bfacet\s+normal\b)[^\r\n])*"
                        rb"|\bendsolid\b[^\r\n]*", re.IGNORECASE | re.MULTILINE)


def _binary_count(data: bytes):
    return int(np.frombuffer(data, "<u4", 1, 80)[0]) if len(data) >= 84 else None


def _is_ascii(data: bytes) -> bool:
    """Starts with ``solid`` (after any blank lines) and is text: it holds no NUL byte,
    which the count of every binary STL of fewer than 2^24 triangles holds."""
    return data.lstrip()[:5].lower() == b"solid" and b"\0" not in data


def _check_binary(data: bytes, name: str) -> int:
    """The triangle count of a binary STL whose size matches it; else a ValueError."""
    n = _binary_count(data)
    if n is None:
        raise ValueError(f"{name}: too short for a binary STL ({len(data)} bytes, the header "
                         "alone has 84)")
    expected = 84 + 50 * n
    if len(data) != expected:
        what = ("truncated file?" if len(data) < expected
                else "trailing data, or a count lower than the data")
        raise ValueError(
            f"{name}: not a valid STL file: its binary header declares {n} triangles "
            f"({expected} bytes) but the file has {len(data)} bytes ({what})"
        )
    if n == 0:
        raise ValueError(f"{name}: the binary STL declares 0 triangles: no surface")
    return n


def _read_binary(data: bytes, name: str):
    n = _check_binary(data, name)
    corners = np.frombuffer(data, _RECORD, n, 84)["corners"].reshape(-1, 3)
    return corners.astype(np.float64)


def _read_ascii(data: bytes, name: str):
    if not _END.search(data.rstrip()):
        raise ValueError(f"{name}: ascii STL does not end with 'endsolid' (truncated file?)")
    data = _NAME_LINE.sub(lambda m: b" " * len(m[0]), data)  # same length: same line numbers
    starts = [m.start() for m in _FACET_START.finditer(data)]
    facets = list(_FACET.finditer(data))
    if len(facets) != len(starts):
        matched = {m.start() for m in facets}
        bad = next(s for s in starts if s not in matched)
        raise ValueError(
            f"{name}: line {line_number(data, bad)}: malformed facet (a facet is 'facet normal "
            "nx ny nz outer loop', exactly 3 'vertex x y z' lines, 'endloop endfacet')"
        )
    if not facets:
        raise ValueError(f"{name}: ascii STL has no facets: no surface")
    tokens = [t for m in facets for t in m.groups()]
    return parse_numbers(tokens, np.float64, name, "STL vertex").reshape(-1, 3)


def _is_binary(data: bytes, text: bytes) -> bool:
    """Read as binary: a file of exactly 84 + 50 n bytes, or one that is not ascii."""
    n = _binary_count(data)
    return (n is not None and len(data) == 84 + 50 * n) or not _is_ascii(text)


def _solid_names(text: bytes) -> list[bytes]:
    """The name of each solid of an ascii file: what follows the word ``solid`` (any case,
    first on its line) up to the end of its line, without the blanks before it."""
    folded, names = text.lower(), []
    at = folded.find(b"solid")
    while at >= 0:
        start = max(folded.rfind(b"\n", 0, at), folded.rfind(b"\r", 0, at)) + 1
        after = folded[at + 5:at + 6]
        if not folded[start:at].strip() and (not after or after.isspace()):
            ends = [e for e in (folded.find(b"\n", at), folded.find(b"\r", at)) if e >= 0]
            names.append(text[at + 5:min(ends, default=len(text))].lstrip(b" \t"))
        at = folded.find(b"solid", at + 5)
    return names


def read_stl_header(data: bytes, name: str) -> str:
    """The header of an STL file, as VTK's reader gives it: the 80-byte header up to its
    first NUL byte (binary, whose size is checked as :func:`read_stl` checks it), or the
    names after ``solid``, one line each (ascii). The triangles are not read."""
    text = strip_bom(data)
    if _is_binary(data, text):
        _check_binary(data, name)
        return data[:80].split(b"\0", 1)[0].decode("latin-1")
    return "\n".join(solid.decode("latin-1") for solid in _solid_names(text))


def read_stl(data: bytes, name: str):
    """Parse a binary or ascii STL; return ``(vertices (m, 3), faces (n, 3))`` with
    duplicate corners merged."""
    text = strip_bom(data)  # a BOM only if ascii: a binary header may start with any bytes
    corners = _read_binary(data, name) if _is_binary(data, text) else _read_ascii(text, name)
    faces = np.arange(len(corners), dtype=np.int64).reshape(-1, 3)
    return merge_exact_duplicates(corners, faces)
