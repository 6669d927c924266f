"""Regression tests of an audit of the readers: files that were silently misread (float
indices truncated, a BOM or a repeated PLY element losing data, ``1_0`` read as 10), valid
files refused, bare errors without the file's name, and the memory of binary PLY files
with mixed polygon sizes.

Every file is written here, under pytest's ``tmp_path``.
"""

from __future__ import annotations

import struct
import tracemalloc
import zlib

import numpy as np
import pytest

from sklearn_gsgw.io import load_mesh

TETRA_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
TETRA_FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def _write(tmp_path, file_name, content):
    path = tmp_path / file_name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


# ------------------------------------------------------------------------------------
# 1. float-typed index arrays must be whole numbers, never truncated
# ------------------------------------------------------------------------------------


def _vtp(connectivity, offsets, connectivity_type="Int64", offsets_type="Int64"):
    return f"""<?xml version="1.0"?>
<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian"><PolyData>
<Piece NumberOfPoints="4" NumberOfPolys="2"><Points>
<DataArray type="Float64" NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0 0 0 1</DataArray>
</Points><Polys>
<DataArray type="{connectivity_type}" Name="connectivity" format="ascii">{connectivity}</DataArray>
<DataArray type="{offsets_type}" Name="offsets" format="ascii">{offsets}</DataArray>
</Polys></Piece></PolyData></VTKFile>
"""


def _vtk51(offsets, connectivity, offsets_type="double", connectivity_type="double"):
    return ("# vtk DataFile Version 5.1\nt\nASCII\nDATASET POLYDATA\nPOINTS 4 double\n"
            f"0 0 0 1 0 0 0 1 0 0 0 1\nPOLYGONS 3 6\nOFFSETS {offsets_type}\n{offsets}\n"
            f"CONNECTIVITY {connectivity_type}\n{connectivity}\n")


@pytest.mark.parametrize(
    "content,problem",
    [
        (_vtp("0 1 2 0 2.9 1.5", "3 6", connectivity_type="Float32"),
         "Polys connectivity must be integers below 2\\^63, got 2.9"),
        (_vtp("0 1 2 0 2 1", "3.7 6", offsets_type="Float64"),
         "Polys offsets must be integers below 2\\^63, got 3.7"),
        (_vtp("0 1 2 0 2 1", "3 nan", offsets_type="Float64"),
         "Polys offsets must be integers below 2\\^63, got nan"),
        (_vtp("0 1 2 0 2 1", "3 inf", offsets_type="Float64"),
         "Polys offsets must be integers below 2\\^63, got inf"),
        (_vtp("0 1 2 0 2 1", "3 1e300", offsets_type="Float64"),
         "Polys offsets must be integers below 2\\^63, got 1e\\+300"),
    ],
    ids=["connectivity 2.9", "offsets 3.7", "offsets nan", "offsets inf", "offsets 1e300"],
)
def test_vtp_float_indices_must_be_integers(tmp_path, content, problem):
    path = _write(tmp_path, "f.vtp", content)
    with pytest.raises(ValueError, match=rf"^(.*/)?f\.vtp: {problem}"):
        load_mesh(path)


def test_vtp_float_indices_that_are_whole_numbers_are_read(tmp_path):
    path = _write(tmp_path, "f.vtp", _vtp("0 1 2 0 2 1", "3 6", "Float32", "Float64"))
    assert load_mesh(path).faces.tolist() == [[0, 1, 2], [0, 2, 1]]


@pytest.mark.parametrize(
    "offsets,connectivity,problem",
    [
        ("0 3 6", "0 1 2 0 2.9 1.5",
         "POLYGONS CONNECTIVITY must be integers below 2\\^63, got 2.9"),
        ("0 3.5 6", "0 1 2 0 2 1", "POLYGONS OFFSETS must be integers below 2\\^63, got 3.5"),
        ("0 3 nan", "0 1 2 0 2 1", "POLYGONS OFFSETS must be integers below 2\\^63, got nan"),
    ],
    ids=["connectivity 2.9", "offsets 3.5", "offsets nan"],
)
def test_vtk5_float_indices_must_be_integers(tmp_path, offsets, connectivity, problem):
    path = _write(tmp_path, "f.vtk", _vtk51(offsets, connectivity))
    with pytest.raises(ValueError, match=rf"^(.*/)?f\.vtk: {problem}"):
        load_mesh(path)
    whole = _write(tmp_path, "g.vtk", _vtk51("0 3 6", "0 1 2 0 2 1"))
    assert load_mesh(whole).faces.tolist() == [[0, 1, 2], [0, 2, 1]]


# ------------------------------------------------------------------------------------
# 5. a leading UTF-8 byte order mark is ignored in the text formats
# ------------------------------------------------------------------------------------

BOM = b"\xef\xbb\xbf"
_TETRA_TEXT = {
    "obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    "off": "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n",
    "ply": ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
            "end_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"),
    "vtk": ("# vtk DataFile Version 4.2\nt\nASCII\nDATASET POLYDATA\nPOINTS 4 double\n"
            "0 0 0 1 0 0 0 1 0 0 0 1\nPOLYGONS 4 16\n3 0 2 1 3 0 1 3 3 0 3 2 3 1 2 3\n"),
    "vtp": f"""<?xml version="1.0"?>
<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian"><PolyData>
<Piece NumberOfPoints="4" NumberOfPolys="4"><Points>
<DataArray type="Float64" NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0 0 0 1</DataArray>
</Points><Polys>
<DataArray type="Int64" Name="connectivity" format="ascii">{" ".join(map(str, TETRA_FACES.ravel()))}
</DataArray><DataArray type="Int64" Name="offsets" format="ascii">3 6 9 12</DataArray>
</Polys></Piece></PolyData></VTKFile>
""",
    "iv": ("#Inventor V2.1 ascii\nSeparator {\nCoordinate3 { point [0 0 0, 1 0 0, 0 1 0, 0 0 1] }\n"
           "IndexedFaceSet { coordIndex [0, 2, 1, -1, 0, 1, 3, -1, 0, 3, 2, -1, 1, 2, 3, -1] }"
           "\n}\n"),
    "stl": "solid t\n" + "".join(
        "facet normal 0 0 0\nouter loop\n"
        + "".join(f"vertex {x:g} {y:g} {z:g}\n" for x, y, z in TETRA_VERTICES[face])
        + "endloop\nendfacet\n" for face in TETRA_FACES) + "endsolid t\n",
}


@pytest.mark.parametrize("ext", sorted(_TETRA_TEXT))
def test_leading_bom_is_ignored(tmp_path, ext):
    """An OBJ lost its first vertex (the 'v' after the BOM was not a statement); the other
    formats refused the file, STL with a misleading binary triangle count."""
    plain = load_mesh(_write(tmp_path, f"plain.{ext}", _TETRA_TEXT[ext]))
    with_bom = load_mesh(_write(tmp_path, f"bom.{ext}", BOM + _TETRA_TEXT[ext].encode()))
    np.testing.assert_array_equal(with_bom.vertices, plain.vertices)
    np.testing.assert_array_equal(with_bom.faces, plain.faces)
    assert len(plain.vertices) == 4 and len(plain.faces) == 4


def test_binary_stl_header_may_start_with_bom_bytes(tmp_path):
    """A binary STL's 80-byte header is free: bytes that look like a BOM stay header."""
    header = (BOM + b"solid binary").ljust(80, b" ")
    corners = TETRA_VERTICES[TETRA_FACES].astype("<f4")
    records = b"".join(bytes(12) + c.tobytes() + bytes(2) for c in corners)
    path = _write(tmp_path, "b.stl", header + struct.pack("<I", 4) + records)
    mesh = load_mesh(path)
    assert len(mesh.vertices) == 4 and len(mesh.faces) == 4


# ------------------------------------------------------------------------------------
# 6. a repeated PLY vertex or face element (or property) is refused, not half dropped
# ------------------------------------------------------------------------------------

_PLY_VERTEX = "element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
_PLY_FACE = "element face {n}\nproperty list uchar int vertex_indices\n"
_TETRA_BODY = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"


@pytest.mark.parametrize(
    "elements,body,problem",
    [
        (_PLY_VERTEX.format(n=4) + _PLY_FACE.format(n=2) + _PLY_FACE.format(n=2), _TETRA_BODY,
         "the PLY header declares 2 'face' elements; a mesh file has one"),
        (_PLY_VERTEX.format(n=2) + _PLY_VERTEX.format(n=4) + _PLY_FACE.format(n=4),
         "7 7 7\n8 8 8\n" + _TETRA_BODY,
         "the PLY header declares 2 'vertex' elements; a mesh file has one"),
        (_PLY_VERTEX.format(n=4).replace("y\n", "y\nproperty float x\n") + _PLY_FACE.format(n=4),
         _TETRA_BODY.replace(" 0 0\n", " 0 0 5\n", 1).replace(
             "1 0 0\n0 1 0\n0 0 1\n", "1 0 0 5\n0 1 5 0\n0 0 5 1\n"),
         "the PLY element 'vertex' declares the property 'x' twice"),
    ],
    ids=["face twice", "vertex twice", "property twice"],
)
def test_ply_repeated_element_or_property_is_refused(tmp_path, elements, body, problem):
    path = _write(tmp_path, "r.ply", "ply\nformat ascii 1.0\n" + elements + "end_header\n" + body)
    with pytest.raises(ValueError, match=rf"^(.*/)?r\.ply: {problem}"):
        load_mesh(path)


def test_ply_binary_repeated_property_is_refused(tmp_path):
    """Binary: numpy's 'field 'x' occurs more than once', without the file's name, before."""
    header = ("ply\nformat binary_little_endian 1.0\n"
              + _PLY_VERTEX.format(n=4).replace("y\n", "y\nproperty float x\n")
              + _PLY_FACE.format(n=4) + "end_header\n").encode()
    body = np.zeros((4, 4), "<f4").tobytes() + b"".join(
        struct.pack("<B3i", 3, *face) for face in TETRA_FACES)
    path = _write(tmp_path, "r.ply", header + body)
    with pytest.raises(ValueError, match=r"^(.*/)?r\.ply: the PLY element 'vertex' declares "
                                         r"the property 'x' twice"):
        load_mesh(path)


# ------------------------------------------------------------------------------------
# 7. free text that holds a keyword: an STL solid's name, a PLY comment
# ------------------------------------------------------------------------------------


@pytest.mark.parametrize("solid", ["facet model", "FACET", "outer facet"])
def test_stl_solid_name_may_hold_the_word_facet(tmp_path, solid):
    """It was refused as 'line 1: malformed facet'."""
    text = _TETRA_TEXT["stl"].replace("solid t\n", f"solid {solid}\n").replace(
        "endsolid t\n", f"endsolid {solid}\n")
    mesh = load_mesh(_write(tmp_path, "s.stl", text))
    assert len(mesh.vertices) == 4 and len(mesh.faces) == 4


def test_stl_malformed_facet_still_named_by_line(tmp_path):
    text = _TETRA_TEXT["stl"].replace("solid t\n", "solid facet\n").replace(
        "vertex 0 0 1\n", "", 1)  # from the second facet, lines 9 to 15
    with pytest.raises(ValueError, match=r"^(.*/)?s\.stl: line 9: malformed facet"):
        load_mesh(_write(tmp_path, "s.stl", text))


@pytest.mark.parametrize("binary", [False, True])
def test_ply_comment_may_hold_end_header(tmp_path, binary):
    """The header ends at a line that is 'end_header'; a comment holding the word made a
    valid file fail with "'element' is not a number"."""
    fmt = "binary_little_endian" if binary else "ascii"
    header = (f"ply\nformat {fmt} 1.0\ncomment the end_header line follows the elements\n"
              + _PLY_VERTEX.format(n=4) + _PLY_FACE.format(n=4) + "end_header\n")
    if binary:
        body = TETRA_VERTICES.astype("<f4").tobytes() + b"".join(
            struct.pack("<B3i", 3, *face) for face in TETRA_FACES)
    else:
        body = _TETRA_BODY.encode()
    mesh = load_mesh(_write(tmp_path, "c.ply", header.encode() + body))
    np.testing.assert_array_equal(mesh.vertices, TETRA_VERTICES)
    np.testing.assert_array_equal(mesh.faces, TETRA_FACES)


# ------------------------------------------------------------------------------------
# 9. '1_0' is not a number in any mesh format (Python and numpy read it as 10)
# ------------------------------------------------------------------------------------


def _replace_once(text, old, new):
    assert old in text
    return text.replace(old, new, 1)


_UNDERSCORES = [
    ("off", "1 0 0\n", "1_0 0 0\n", "1_0"),       # a vertex coordinate
    ("off", "4 4 0\n", "4 0_4 0\n", "0_4"),       # a header count
    ("off", "3 1 2 3\n", "3 1 2 0_3\n", "0_3"),   # a face corner (all-triangle path)
    ("off", "3 1 2 3\n", "3 1 2 0_3 7\n", "0_3"),  # (face-by-face path)
    ("obj", "v 1 0 0\n", "v 1_0 0 0\n", "1_0"),
    ("obj", "f 2 3 4\n", "f 2 3 0_4\n", "0_4"),
    ("ply", "element face 4\n", "element face 0_4\n", "0_4"),
    ("ply", "1 0 0\n", "1_0 0 0\n", "1_0"),
    ("ply", "3 1 2 3\n", "3 1 2 0_3\n", "0_3"),
    ("vtk", "POINTS 4 double", "POINTS 0_4 double", "0_4"),
    ("vtk", "3 1 2 3\n", "3 1 2 0_3\n", "0_3"),
    ("vtp", 'NumberOfPoints="4"', 'NumberOfPoints="0_4"', "0_4"),
    ("vtp", ">3 6 9 12<", ">3 6 9 1_2<", "1_2"),
    ("vtp", 'NumberOfPoints="4"', 'NumberOfPoints="\u0664"', "\u0664"),  # an Arabic-Indic 4
    ("iv", "1 0 0,", "1_0 0 0,", "1_0"),
    ("iv", "1, 2, 3, -1]", "1, 2, 0_3, -1]", "0_3"),
    ("stl", "vertex 1 0 0\n", "vertex 1_0 0 0\n", "1_0"),
]


@pytest.mark.parametrize("ext,old,new,token", _UNDERSCORES,
                         ids=[f"{ext} {token}" for ext, _, _, token in _UNDERSCORES])
def test_numbers_with_underscores_are_refused(tmp_path, ext, old, new, token):
    path = _write(tmp_path, f"u.{ext}", _replace_once(_TETRA_TEXT[ext], old, new))
    with pytest.raises(ValueError, match=rf"^(.*/)?u\.{ext}: .*{token}"):
        load_mesh(path)


# ------------------------------------------------------------------------------------
# 2. a compressed appended VTP array whose block header declares too many blocks
# ------------------------------------------------------------------------------------


def _zlib_blocks(raw, n_blocks=1):
    packed = zlib.compress(raw)
    return struct.pack("<4I", n_blocks, len(raw), len(raw), len(packed)) + packed


@pytest.mark.parametrize("n_blocks", [10**6, 2**32 - 1])
def test_vtp_appended_compressed_header_with_too_many_blocks(tmp_path, n_blocks):
    """numpy's bare 'buffer size must be a multiple of element size' before."""
    points = _zlib_blocks(TETRA_VERTICES.astype("<f8").tobytes(), n_blocks)
    connectivity = _zlib_blocks(TETRA_FACES.astype("<i8").tobytes())
    offsets = _zlib_blocks(np.array([3, 6, 9, 12], "<i8").tobytes())
    xml = f"""<VTKFile type="PolyData" byte_order="LittleEndian" header_type="UInt32"
 compressor="vtkZLibDataCompressor"><PolyData><Piece NumberOfPoints="4" NumberOfPolys="4">
<Points><DataArray type="Float64" NumberOfComponents="3" format="appended"
 offset="{len(connectivity) + len(offsets)}"/></Points>
<Polys><DataArray type="Int64" Name="connectivity" format="appended" offset="0"/>
<DataArray type="Int64" Name="offsets" format="appended" offset="{len(connectivity)}"/>
</Polys></Piece></PolyData><AppendedData encoding="raw">_""".encode()
    path = _write(tmp_path, "z.vtp", xml + connectivity + offsets + points
                  + b"\n</AppendedData></VTKFile>\n")
    with pytest.raises(ValueError, match=r"^(.*/)?z\.vtp: Points: compressed block header is "
                                         r"truncated"):
        load_mesh(path)


# ------------------------------------------------------------------------------------
# 10. 'fo', the obsolete OBJ face keyword, is a face
# ------------------------------------------------------------------------------------


def test_obj_fo_lines_are_faces(tmp_path):
    """They were skipped silently, as statements that are not geometry."""
    text = _replace_once(_TETRA_TEXT["obj"], "f 1 2 4\n", "fo 1 2 4\n")
    mesh = load_mesh(_write(tmp_path, "fo.obj", text))
    np.testing.assert_array_equal(mesh.faces, TETRA_FACES)


# ------------------------------------------------------------------------------------
# 3. a PLY face element of 0 faces
# ------------------------------------------------------------------------------------


@pytest.mark.parametrize("binary", [False, True])
def test_ply_zero_faces_is_no_surface(tmp_path, binary):
    """IndexError 'tuple index out of range' before; OFF says the same for 0 faces."""
    fmt = "binary_little_endian" if binary else "ascii"
    header = (f"ply\nformat {fmt} 1.0\n" + _PLY_VERTEX.format(n=4) + _PLY_FACE.format(n=0)
              + "end_header\n").encode()
    body = TETRA_VERTICES.astype("<f4").tobytes() if binary else _TETRA_BODY[:24].encode()
    path = _write(tmp_path, "z.ply", header + body)
    with pytest.raises(ValueError, match=r"^(.*/)?z\.ply: the PLY header declares 0 faces: the "
                                         r"file holds no surface"):
        load_mesh(path)


# ------------------------------------------------------------------------------------
# 4. a binary PLY whose first list declares a huge length
# ------------------------------------------------------------------------------------


@pytest.mark.parametrize("count_type,length", [("uint", 2**31), ("uint", 2**32 - 1),
                                               ("int", 2**30), ("ushort", 2**16 - 1)])
def test_ply_huge_first_list_length_is_truncated_data(tmp_path, count_type, length):
    """numpy's bare 'invalid shape in fixed-type tuple' (or 'dtype size in bytes must fit
    into a C int') before: the record was built before its size was compared with the data."""
    code = {"uint": "I", "int": "i", "ushort": "H"}[count_type]
    header = ("ply\nformat binary_little_endian 1.0\n" + _PLY_VERTEX.format(n=3)
              + f"element face 2\nproperty list {count_type} int vertex_indices\nend_header\n")
    body = (np.zeros(9, "<f4").tobytes() + struct.pack(f"<{code}3i", length, 0, 1, 2)
            + struct.pack(f"<{code}3i", 3, 0, 1, 2))
    path = _write(tmp_path, "h.ply", header.encode() + body)
    with pytest.raises(ValueError, match=r"^(.*/)?h\.ply: PLY data is truncated in element "
                                         r"'face' \(2 declared\)"):
        load_mesh(path)


# ------------------------------------------------------------------------------------
# 8. binary PLY with lists of mixed lengths: correct, and memory a small multiple of the file
# ------------------------------------------------------------------------------------


def _mixed_ply(fmt, vertices, polygons, colour=False):
    """PLY with a list per face; ``colour``: a scalar after the list, and a float before."""
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    face_props = "property list uchar int vertex_indices\n"
    if colour:
        face_props = "property float quality\n" + face_props + "property uchar red\n"
    header = ("ply\nformat " + fmt + " 1.0\n" + _PLY_VERTEX.format(n=len(vertices))
              + f"element face {len(polygons)}\n" + face_props + "end_header\n").encode()
    if order is None:
        rows = [" ".join(f"{c:.17g}" for c in v) for v in vertices]
        rows += [(f"{i / 8} " if colour else "") + " ".join(map(str, [len(p), *p]))
                 + (f" {i % 256}" if colour else "") for i, p in enumerate(polygons)]
        return header + ("\n".join(rows) + "\n").encode()
    body = [np.asarray(vertices, order + "f4").tobytes()]
    for i, p in enumerate(polygons):
        if colour:
            body.append(struct.pack(order + "f", i / 8))
        body.append(struct.pack(f"{order}B{len(p)}i", len(p), *p))
        if colour:
            body.append(struct.pack("B", i % 256))
    return header + b"".join(body)


def _random_polygons(n_vertices, n_faces, seed=0):
    rng = np.random.default_rng(seed)
    sizes = rng.choice([3, 4, 5], n_faces, p=[0.5, 0.4, 0.1])
    return [rng.integers(0, n_vertices, size).tolist() for size in sizes]


@pytest.mark.parametrize("colour", [False, True], ids=["list only", "scalars around"])
@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_ply_binary_mixed_lists_read_like_ascii(tmp_path, fmt, colour):
    vertices = np.random.default_rng(1).random((500, 3)).astype(np.float32)
    polygons = _random_polygons(len(vertices), 3000)
    ascii_mesh = load_mesh(_write(tmp_path, "a.ply", _mixed_ply("ascii", vertices, polygons,
                                                                colour)))
    binary_mesh = load_mesh(_write(tmp_path, "b.ply", _mixed_ply(fmt, vertices, polygons,
                                                                 colour)))
    np.testing.assert_array_equal(binary_mesh.vertices, ascii_mesh.vertices)
    np.testing.assert_array_equal(binary_mesh.faces, ascii_mesh.faces)
    first = polygons[0]
    expected = [[first[0], first[j + 1], first[j + 2]] for j in range(len(first) - 2)]
    assert binary_mesh.faces[:len(expected)].tolist() == expected
    assert len(binary_mesh.faces) == sum(len(p) - 2 for p in polygons)


def test_ply_binary_mixed_lists_memory_is_a_small_multiple_of_the_file(tmp_path):
    """One numpy array per face before: about 300 times the file's size."""
    vertices = np.random.default_rng(2).random((200, 3)).astype(np.float32)
    path = _write(tmp_path, "m.ply", _mixed_ply("binary_little_endian", vertices,
                                                _random_polygons(len(vertices), 5000)))
    tracemalloc.start()
    try:
        load_mesh(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20 * path.stat().st_size, (peak, path.stat().st_size)


@pytest.mark.parametrize("cut", [1, 7, 30])
def test_ply_binary_mixed_lists_truncated(tmp_path, cut):
    vertices = np.random.default_rng(3).random((50, 3)).astype(np.float32)
    data = _mixed_ply("binary_little_endian", vertices, _random_polygons(len(vertices), 100),
                      colour=True)
    path = _write(tmp_path, "t.ply", data[:-cut])
    with pytest.raises(ValueError, match=r"^(.*/)?t\.ply: PLY data is truncated in element "
                                         r"'face' \(100 declared\)"):
        load_mesh(path)


def test_ply_ascii_huge_list_length_is_truncated_data(tmp_path):
    """A length of 1e20 overflowed the int64 list of lengths ('needs more memory')."""
    text = ("ply\nformat ascii 1.0\n" + _PLY_VERTEX.format(n=3) + _PLY_FACE.format(n=2)
            + "end_header\n0 0 0\n1 0 0\n0 1 0\n1e20 0 1 2\n3 0 1 2\n")
    with pytest.raises(ValueError, match=r"^(.*/)?h\.ply: PLY data is truncated in element "
                                         r"'face' \(2 declared\)"):
        load_mesh(_write(tmp_path, "h.ply", text))


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
def test_ply_two_list_properties_of_mixed_lengths(tmp_path, fmt):
    """Texture coordinates (a float list of 2 per corner) between the indices and a scalar."""
    rng = np.random.default_rng(4)
    vertices = rng.random((40, 3)).astype(np.float32)
    polygons = _random_polygons(len(vertices), 60, seed=5)
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    header = ("ply\nformat " + fmt + " 1.0\n" + _PLY_VERTEX.format(n=len(vertices))
              + f"element face {len(polygons)}\nproperty list uchar int vertex_indices\n"
              "property list ushort float texcoord\nproperty uchar red\nend_header\n").encode()
    if order is None:
        rows = [" ".join(f"{float(c):.17g}" for c in v) for v in vertices]
        rows += [" ".join(map(str, [len(p), *p, 2 * len(p), *([0.5] * 2 * len(p)), i % 256]))
                 for i, p in enumerate(polygons)]
        data = header + ("\n".join(rows) + "\n").encode()
    else:
        body = [np.asarray(vertices, order + "f4").tobytes()]
        for i, p in enumerate(polygons):
            body.append(struct.pack(f"{order}B{len(p)}iH{2 * len(p)}fB", len(p), *p,
                                    2 * len(p), *([0.5] * 2 * len(p)), i % 256))
        data = header + b"".join(body)
    mesh = load_mesh(_write(tmp_path, "t.ply", data))
    expected = [[p[0], p[j + 1], p[j + 2]] for p in polygons for j in range(len(p) - 2)]
    assert mesh.faces.tolist() == expected
    np.testing.assert_array_equal(mesh.vertices, vertices)


@pytest.mark.parametrize("newline", ["\r", "one line"], ids=["CR only", "one line"])
def test_stl_solid_name_blanking_stops_at_the_line_or_the_first_facet(tmp_path, newline):
    """Blanking the name up to a \\n wiped out these two valid files."""
    text = _TETRA_TEXT["stl"].replace("solid t\n", "solid facet t\n")
    text = text.replace("\n", "\r" if newline == "\r" else " ")
    mesh = load_mesh(_write(tmp_path, "s.stl", text))
    assert len(mesh.vertices) == 4 and len(mesh.faces) == 4


def test_vtp_binary_uint64_indices_beyond_int64_are_refused(tmp_path):
    """2^64 - 1 wrapped to the index -1, which validation reported without the file."""
    import base64

    raw = np.array([0, 1, 2, 0, 2, 2**64 - 1], dtype="<u8").tobytes()
    encoded = base64.b64encode(struct.pack("<I", len(raw)) + raw).decode()
    content = _vtp("0 1 2 0 2 1", "3 6").replace(
        '<DataArray type="Int64" Name="connectivity" format="ascii">0 1 2 0 2 1',
        f'<DataArray type="UInt64" Name="connectivity" format="binary">{encoded}')
    with pytest.raises(ValueError, match=r"^(.*/)?u\.vtp: Polys connectivity must be integers "
                                         r"below 2\^63, got 18446744073709551615"):
        load_mesh(_write(tmp_path, "u.vtp", content))
