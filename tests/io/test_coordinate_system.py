"""The anatomical coordinate system of a mesh file (3D Slicer's ``SPACE=RAS`` /
``SPACE=LPS``): :func:`read_coordinate_system` and ``save_mesh(coordinate_system=...)``.

Files are written as 3D Slicer writes them (vtkMRMLModelStorageNode::WriteDataInternal):

- byte for byte here, without VTK: the ``.vtk`` title ``3D Slicer output. SPACE=RAS``, the
  ``.stl`` header (ascii ``solid 3D Slicer output. SPACE=RAS``; binary, padded with NUL
  bytes), the ``.ply`` line ``comment SPACE=RAS`` after VTK's own comment, the ``.obj``
  first line ``#  3D Slicer output. SPACE=RAS``, the ``.vtp`` ``FieldData`` ``String``
  array ``SPACE`` in ascii and in Slicer's default (appended raw, zlib);
- by VTK's writers with Slicer's calls, when the ``vtk`` package is installed.

And the files ``save_mesh`` writes are read by VTK's readers with Slicer's rules
(vtkMRMLModelStorageNode::ReadDataInternal, GetCoordinateSystemFromFileHeader,
GetCoordinateSystemFromFieldData), when ``vtk`` is installed.
"""

from __future__ import annotations

import base64
import struct
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sklearn_gsgw.datasets import make_icosphere
from sklearn_gsgw.io import (
    SPACE_FORMATS,
    WRITE_FORMATS,
    MeshFileNotFoundError,
    load_mesh,
    load_point_data,
    read_coordinate_system,
    save_mesh,
)
from sklearn_gsgw.io.vtk_xml import MAX_STRING_BYTES
from sklearn_gsgw.mesh import TriMesh
from tests.helpers.mesh_files import write_iv
from tests.io.test_fuzz_readers import mutations

BALL = make_icosphere(1)  # 42 vertices
HEIGHT = {"height": BALL.vertices[:, 2], "normal": BALL.vertices}
CASES = [(suffix, binary) for suffix in SPACE_FORMATS for binary in (True, False)
         if not (suffix == ".obj" and not binary)]
TRIANGLE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _case_id(case):
    return f"{case[0][1:]}-{'binary' if case[1] else 'ascii'}"


# ------------------------------------------------------------------------------------
# save_mesh(coordinate_system=...) and read_coordinate_system
# ------------------------------------------------------------------------------------


@pytest.mark.parametrize("system", ["RAS", "LPS"])
@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_a_tag_written_is_read_back_and_changes_no_vertex(tmp_path, case, system):
    suffix, binary = case
    data = HEIGHT if suffix in (".vtk", ".vtp", ".ply") else None
    tagged = save_mesh(BALL, tmp_path / f"tagged{suffix}", point_data=data, binary=binary,
                       coordinate_system=system)
    plain = save_mesh(BALL, tmp_path / f"plain{suffix}", point_data=data, binary=binary)
    assert read_coordinate_system(tagged) == system
    assert read_coordinate_system(plain) is None
    read, expected = load_mesh(tagged), load_mesh(plain)
    np.testing.assert_array_equal(read.vertices, expected.vertices)  # a declaration only
    np.testing.assert_array_equal(read.faces, expected.faces)
    if suffix in (".vtk", ".vtp"):
        arrays = load_point_data(tagged)
        assert set(arrays) == set(HEIGHT)
        for name, values in HEIGHT.items():
            np.testing.assert_array_equal(arrays[name], values)


def test_formats_without_a_tag_read_none_and_refuse_to_write_one(tmp_path):
    off = save_mesh(BALL, tmp_path / "ball.off")
    iv = tmp_path / "ball.iv"
    write_iv(iv, BALL.vertices, BALL.faces)
    assert read_coordinate_system(off) is None and read_coordinate_system(iv) is None
    target = tmp_path / "tagged.off"
    with pytest.raises(ValueError, match=r"tagged\.off: \.off files cannot declare a "
                                         r"coordinate system.*write \.vtk, \.vtp"):
        save_mesh(BALL, target, coordinate_system="RAS")
    assert not target.exists()
    assert set(SPACE_FORMATS) | {".off"} == set(WRITE_FORMATS)


@pytest.mark.parametrize("value", ["ras", "XYZ", "SPACE=RAS", 1, True])
def test_a_bad_coordinate_system_is_refused_naming_the_file(tmp_path, value):
    target = tmp_path / "bad.vtk"
    with pytest.raises(ValueError, match=r"bad\.vtk: coordinate_system must be None, 'LPS' "
                                         r"or 'RAS'"):
        save_mesh(BALL, target, coordinate_system=value)
    assert not target.exists()


def test_a_name_holding_a_tag_declares_nothing_in_the_vtk_title(tmp_path):
    named = TriMesh(BALL.vertices, BALL.faces, "cap SPACE=RAS export")
    untagged = save_mesh(named, tmp_path / "untagged.vtk")
    lps = save_mesh(named, tmp_path / "lps.vtk", coordinate_system="LPS")
    assert read_coordinate_system(untagged) is None  # Slicer would read RAS from the name
    assert read_coordinate_system(lps) == "LPS"  # RAS is looked for first
    assert b"cap SPACE_RAS export" in untagged.read_bytes()


def test_a_long_name_keeps_the_tag_in_the_255_characters_vtk_reads(tmp_path):
    long = TriMesh(BALL.vertices, BALL.faces, "b" * 400)
    path = save_mesh(long, tmp_path / "long.vtk", coordinate_system="RAS")
    title = path.read_bytes().split(b"\n")[1]
    assert len(title) == 255 and title.endswith(b" SPACE=RAS")
    assert read_coordinate_system(path) == "RAS"


# ------------------------------------------------------------------------------------
# files written as 3D Slicer writes them, byte for byte
# ------------------------------------------------------------------------------------

SLICER = "3D Slicer output. SPACE={}"


def _slicer_vtk(system: str) -> bytes:
    return (f"# vtk DataFile Version 4.2\n{SLICER.format(system)}\nASCII\nDATASET POLYDATA\n"
            "POINTS 3 float\n0 0 0 1 0 0 \n0 1 0 \nPOLYGONS 1 4\n3 0 1 2 \n\n").encode()


def _slicer_stl_ascii(system: str) -> bytes:
    return (f"solid {SLICER.format(system)}\n facet normal 0 0 1\n  outer loop\n"
            "   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\n"
            "endsolid\n").encode()


def _slicer_stl_binary(system: str) -> bytes:
    header = SLICER.format(system).encode().ljust(80, b"\0")  # VTK 9 pads with NUL
    record = struct.pack("<12fH", 0, 0, 1, *TRIANGLE.ravel(), 0)
    return header + struct.pack("<I", 1) + record


def _slicer_ply(system: str) -> bytes:
    return (f"ply\nformat ascii 1.0\ncomment VTK generated PLY File\ncomment SPACE={system}\n"
            "obj_info vtkPolyData points and polygons: vtk4.0\nelement vertex 3\n"
            "property float x\nproperty float y\nproperty float z\nelement face 1\n"
            "property list uchar int vertex_indices\nend_header\n0 0 0 \n1 0 0 \n0 1 0 \n"
            "3 0 1 2 \n").encode()


def _slicer_obj(system: str) -> bytes:
    return (f"#  {SLICER.format(system)}\n\nmtllib ball.mtl\n\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
            "\ng polyDataMapper\n\nusemtl mtl1\nf 1 2 3\n").encode()


def _slicer_vtp_ascii(system: str) -> bytes:
    codes = " ".join(str(b) for b in system.encode() + b"\0")
    return ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" '
            'byte_order="LittleEndian" header_type="UInt32">\n  <PolyData>\n    <FieldData>\n'
            '      <Array type="String" Name="SPACE" NumberOfTuples="1" format="ascii">\n'
            f"        {codes}\n      </Array>\n    </FieldData>\n"
            '    <Piece NumberOfPoints="3" NumberOfVerts="0" NumberOfLines="0" '
            'NumberOfStrips="0" NumberOfPolys="1">\n      <PointData>\n      </PointData>\n'
            '      <CellData>\n      </CellData>\n      <Points>\n'
            '        <DataArray type="Float32" Name="Points" NumberOfComponents="3" '
            'format="ascii">\n          0 0 0 1 0 0\n          0 1 0\n        </DataArray>\n'
            '      </Points>\n      <Polys>\n        <DataArray type="Int64" '
            'Name="connectivity" format="ascii">\n          0 1 2\n        </DataArray>\n'
            '        <DataArray type="Int64" Name="offsets" format="ascii">\n          3\n'
            "        </DataArray>\n      </Polys>\n    </Piece>\n  </PolyData>\n"
            "</VTKFile>\n").encode()


def _zlib_block(raw: bytes) -> bytes:
    """VTK's compressed array: UInt32 header [1 block, block size, last size, compressed
    size], then the zlib stream."""
    packed = zlib.compress(raw)
    return struct.pack("<4I", 1, 32768, len(raw), len(packed)) + packed


def _slicer_vtp_compressed(system: str, string: bytes | None = None) -> bytes:
    """Slicer's default .vtp: appended raw data, zlib, the SPACE array first (offset 0)."""
    blocks = [_zlib_block(string if string is not None else system.encode() + b"\0"),
              _zlib_block(TRIANGLE.astype("<f4").tobytes()),
              _zlib_block(np.array([0, 1, 2], "<i8").tobytes()),
              _zlib_block(np.array([3], "<i8").tobytes())]
    offsets = np.cumsum([0] + [len(b) for b in blocks])
    return ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" '
            'byte_order="LittleEndian" header_type="UInt32" '
            'compressor="vtkZLibDataCompressor">\n  <PolyData>\n    <FieldData>\n'
            '      <Array type="String" Name="SPACE" NumberOfTuples="1" format="appended" '
            f'offset="{offsets[0]}" />\n    </FieldData>\n'
            '    <Piece NumberOfPoints="3" NumberOfVerts="0" NumberOfLines="0" '
            'NumberOfStrips="0" NumberOfPolys="1">\n      <Points>\n'
            '        <DataArray type="Float32" Name="Points" NumberOfComponents="3" '
            f'format="appended" offset="{offsets[1]}" />\n      </Points>\n      <Polys>\n'
            '        <DataArray type="Int64" Name="connectivity" format="appended" '
            f'offset="{offsets[2]}" />\n        <DataArray type="Int64" Name="offsets" '
            f'format="appended" offset="{offsets[3]}" />\n      </Polys>\n    </Piece>\n'
            '  </PolyData>\n  <AppendedData encoding="raw">\n   _').encode() + b"".join(
        blocks) + b"\n  </AppendedData>\n</VTKFile>\n"


SLICER_FILES = {
    "vtk": (".vtk", _slicer_vtk), "stl-ascii": (".stl", _slicer_stl_ascii),
    "stl-binary": (".stl", _slicer_stl_binary), "ply": (".ply", _slicer_ply),
    "obj": (".obj", _slicer_obj), "vtp-ascii": (".vtp", _slicer_vtp_ascii),
    "vtp-compressed": (".vtp", _slicer_vtp_compressed),
}


@pytest.mark.parametrize("system", ["RAS", "LPS"])
@pytest.mark.parametrize("kind", sorted(SLICER_FILES))
def test_files_as_slicer_writes_them_are_read(tmp_path, kind, system):
    suffix, content = SLICER_FILES[kind]
    path = tmp_path / f"model{suffix}"
    path.write_bytes(content(system))
    assert read_coordinate_system(path) == system
    mesh = load_mesh(path)  # the same file reads as a mesh, as stored
    np.testing.assert_array_equal(mesh.vertices[mesh.faces[0]], TRIANGLE)


def _one(tmp_path, name: str, content) -> str | None:
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return read_coordinate_system(path)


def test_slicers_rules_for_texts(tmp_path):
    vtk = _slicer_vtk("RAS")
    title = b"3D Slicer output. SPACE=RAS"
    # RAS is looked for first, anywhere in the text; case matters; a tag needs "SPACE="
    assert _one(tmp_path, "both.vtk", vtk.replace(title, b"SPACE=LPS then SPACE=RAS")) == "RAS"
    assert _one(tmp_path, "lower.vtk", vtk.replace(title, b"space=ras")) is None
    assert _one(tmp_path, "bare.vtk", vtk.replace(title, b"RAS")) is None
    # VTK keeps 255 characters of the title
    assert _one(tmp_path, "far.vtk", vtk.replace(title, b"x" * 246 + b" SPACE=RAS")) is None
    assert _one(tmp_path, "near.vtk", vtk.replace(title, b"x" * 245 + b" SPACE=RAS")) == "RAS"
    # binary STL: the header up to its first NUL; ascii: the names of every solid
    stl = _slicer_stl_binary("RAS")
    assert _one(tmp_path, "nul.stl", b"x\0" + stl[2:]) is None
    one = _slicer_stl_ascii("RAS").replace(b"3D Slicer output. SPACE=RAS", b"first")
    two = one + one.replace(b"solid first", b"  SOLID second SPACE=LPS")
    assert _one(tmp_path, "two.stl", two) == "LPS"
    assert _one(tmp_path, "word.stl", two.replace(b"SOLID second", b"SOLIDS second")) is None
    # PLY: the first comment that declares one
    ply = _slicer_ply("LPS").replace(b"comment VTK generated PLY File",
                                     b"comment from a scanner\ncomment SPACE=RAS")
    assert _one(tmp_path, "two.ply", ply) == "RAS"
    assert _one(tmp_path, "obj_info.ply", _slicer_ply("RAS").replace(
        b"comment SPACE=RAS", b"obj_info SPACE=RAS")) is None


def test_slicers_rules_for_obj_comments(tmp_path):
    obj = _slicer_obj("RAS").decode()
    assert _one(tmp_path, "second.obj", "# exported\n  #SPACE=RAS\n" + obj[obj.index("\n"):]) \
        == "RAS"  # every comment line that opens the file
    assert _one(tmp_path, "blank.obj", "\n" + obj) is None  # after a blank line: not read
    assert _one(tmp_path, "late.obj", obj.replace("v 0 1 0\n", "v 0 1 0\n# SPACE=LPS\n")
                .replace("#  3D Slicer output. SPACE=RAS\n", "")) is None


def test_slicers_rules_for_the_vtp_field(tmp_path):
    vtp = _slicer_vtp_ascii("RAS").decode()
    codes = " ".join(str(b) for b in b"RAS\0")
    # the value holds RAS or LPS (no "SPACE=" needed); only the first value counts
    two = vtp.replace('NumberOfTuples="1"', 'NumberOfTuples="2"')
    assert _one(tmp_path, "first.vtp", two.replace(codes, "76 80 83 0 " + codes)) == "LPS"
    assert _one(tmp_path, "second.vtp", two.replace(codes, codes + " 76 80 83 0")) == "RAS"
    # not a String array, another name, no value, or FieldData of a Piece: none
    numeric = vtp.replace('<Array type="String"', '<DataArray type="UInt8"').replace(
        "</Array>", "</DataArray>")
    assert _one(tmp_path, "numeric.vtp", numeric) is None  # the bytes of "RAS", as numbers
    assert _one(tmp_path, "name.vtp", vtp.replace('Name="SPACE"', 'Name="Space"')) is None
    assert _one(tmp_path, "empty.vtp", vtp.replace('NumberOfTuples="1"',
                                                   'NumberOfTuples="0"')) is None
    start, end = vtp.index("    <FieldData>"), vtp.index("</FieldData>\n") + 13
    field = vtp[start:end]
    in_piece = vtp[:start] + vtp[end:].replace("<PointData>", field + "<PointData>")
    assert _one(tmp_path, "piece.vtp", in_piece) is None
    # a dataset FieldData after the Piece (VTK writes it before) is read too
    after = vtp[:start] + vtp[end:].replace("  </PolyData>", field + "  </PolyData>")
    assert _one(tmp_path, "after.vtp", after) == "RAS"


def test_a_vtp_string_array_is_read_in_every_encoding_vtk_writes(tmp_path):
    raw = b"LPS\0"
    ascii_vtp = _slicer_vtp_ascii("RAS").decode()
    codes = " ".join(str(b) for b in b"RAS\0")
    inline = ascii_vtp.replace('format="ascii">\n        ' + codes,
                               'format="binary">\n        '
                               + _b64(struct.pack("<I", 4) + raw))
    assert _one(tmp_path, "inline.vtp", inline) == "LPS"
    compressed = _slicer_vtp_compressed("LPS")
    assert _one(tmp_path, "compressed.vtp", compressed) == "LPS"


def _b64(raw: bytes) -> str:
    return base64.b64encode(raw).decode()


# ------------------------------------------------------------------------------------
# errors: no crash, a ValueError naming the file
# ------------------------------------------------------------------------------------


def test_unreadable_inputs_raise_naming_the_file(tmp_path):
    with pytest.raises(ValueError, match=r"ball\.xyz: unknown mesh format '\.xyz'"):
        read_coordinate_system(tmp_path / "ball.xyz")
    with pytest.raises(MeshFileNotFoundError, match=r"missing\.vtk: no such file"):
        read_coordinate_system(tmp_path / "missing.vtk")
    cases = {
        "header.vtk": (b"# vtk DataFile Version 4.2\ntitle SPACE=RAS\nASCII\nDATASET "
                       b"UNSTRUCTURED_GRID\n", "DATASET UNSTRUCTURED_GRID is not supported"),
        "header.ply": (b"ply\nformat ascii 1.0\ncomment SPACE=RAS\n", "not a PLY file"),
        "size.stl": (_slicer_stl_binary("RAS")[:-7], "not a valid STL file"),
        "xml.vtp": (b"<VTKFile type='PolyData'><PolyData><FieldData", "not a valid VTK XML"),
        "ply_named.vtk": (_slicer_ply("RAS"), "looks like a PLY file"),
        "bomb.vtp": (_slicer_vtp_compressed("RAS", bytes(MAX_STRING_BYTES + 1)),
                     "more than the 65536 a String array may hold"),
    }
    for name, (content, message) in cases.items():
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(ValueError, match=message) as info:
            read_coordinate_system(path)
        assert str(info.value).startswith(f"{path}: "), name


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_tagged_files_give_a_system_or_raise_naming_the_file(tmp_path, data):
    kind = data.draw(st.sampled_from(sorted(SLICER_FILES)), label="file")
    suffix, content = SLICER_FILES[kind]
    original = content("RAS")
    _, mutate = data.draw(mutations(len(original)), label="mutation")
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(mutate(original))
    try:
        assert read_coordinate_system(path) in (None, "LPS", "RAS")
    except ValueError as exc:
        assert str(exc).startswith(f"{path}: "), repr(exc)


# ------------------------------------------------------------------------------------
# VTK itself: Slicer's writer calls, and Slicer's reading rules on our files
# ------------------------------------------------------------------------------------


def _vtk_polydata(vtk):
    source = vtk.vtkSphereSource()
    source.SetThetaResolution(6)
    source.SetPhiResolution(4)
    source.Update()
    return source.GetOutput()


def _write_as_slicer(vtk, folder, system: str, compressed: bool) -> list:
    """The files of vtkMRMLModelStorageNode::WriteDataInternal, with its calls."""
    mesh, header, spec = _vtk_polydata(vtk), SLICER.format(system), f"SPACE={system}"
    kind = "compressed" if compressed else "plain"
    legacy = vtk.vtkPolyDataWriter()
    legacy.SetFileVersion(42)
    legacy.SetFileType(vtk.VTK_BINARY if compressed else vtk.VTK_ASCII)
    legacy.SetHeader(header)
    xml = vtk.vtkXMLPolyDataWriter()
    with_field = vtk.vtkPolyData()
    with_field.ShallowCopy(mesh)
    space = vtk.vtkStringArray()
    space.SetName("SPACE")
    space.InsertNextValue(system)
    with_field.GetFieldData().AddArray(space)
    xml.SetCompressorType(vtk.vtkXMLWriter.ZLIB if compressed else vtk.vtkXMLWriter.NONE)
    xml.SetDataMode(vtk.vtkXMLWriter.Appended if compressed else vtk.vtkXMLWriter.Ascii)
    stl, ply = vtk.vtkSTLWriter(), vtk.vtkPLYWriter()
    for writer in (stl, ply):
        writer.SetFileType(vtk.VTK_BINARY if compressed else vtk.VTK_ASCII)
    stl.SetHeader(header)
    ply.AddComment(spec)
    paths = []
    for writer, data, suffix in ((legacy, mesh, ".vtk"), (xml, with_field, ".vtp"),
                                 (stl, mesh, ".stl"), (ply, mesh, ".ply")):
        paths.append(folder / f"{kind}{suffix}")
        writer.SetFileName(str(paths[-1]))
        writer.SetInputData(data)
        writer.Write()
    return paths


@pytest.mark.parametrize("compressed", [True, False], ids=["compressed", "plain"])
@pytest.mark.parametrize("system", ["RAS", "LPS"])
def test_files_written_by_vtk_with_slicers_calls_are_read(tmp_path, system, compressed):
    vtk = pytest.importorskip("vtk")
    for path in _write_as_slicer(vtk, tmp_path, system, compressed):
        assert read_coordinate_system(path) == system, path.name
        assert load_mesh(path).n_faces == 24, path.name


def _slicer_reads(vtk, path) -> str | None:
    """The coordinate system vtkMRMLModelStorageNode::ReadDataInternal finds."""
    def header(text):
        return next((s for s in ("RAS", "LPS") if text and f"SPACE={s}" in text), None)

    reader = {".vtk": vtk.vtkPolyDataReader, ".vtp": vtk.vtkXMLPolyDataReader,
              ".stl": vtk.vtkSTLReader, ".ply": vtk.vtkPLYReader,
              ".obj": vtk.vtkOBJReader}[path.suffix]()
    reader.SetFileName(str(path))
    reader.Update()
    if path.suffix in (".vtk", ".stl"):
        return header(reader.GetHeader())
    if path.suffix == ".obj":
        return header(reader.GetComment())
    if path.suffix == ".ply":
        comments = reader.GetComments()
        return next((s for i in range(comments.GetNumberOfValues())
                     if (s := header(comments.GetValue(i)))), None)
    array = reader.GetOutput().GetFieldData().GetAbstractArray("SPACE")
    if not isinstance(array, vtk.vtkStringArray) or array.GetNumberOfValues() < 1:
        return None
    return next((s for s in ("RAS", "LPS") if s in array.GetValue(0)), None)


@pytest.mark.parametrize("system", ["RAS", "LPS", None])
@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_slicers_rules_read_the_tag_save_mesh_writes(tmp_path, case, system):
    vtk = pytest.importorskip("vtk")
    suffix, binary = case
    path = save_mesh(BALL, tmp_path / f"ball{suffix}", binary=binary, coordinate_system=system)
    assert _slicer_reads(vtk, path) == system
