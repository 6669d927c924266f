"""Regression tests of an audit of the readers: files that were silently misread (float
indices truncated, a BOM or a repeated PLY element losing data, ``1_0`` read as 10), valid
files refused, bare errors without the file's name, and the memory of binary PLY files
with mixed polygon sizes.

Every file is written here, under pytest's ``tmp_path``.
"""

from __future__ import annotations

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
         "Polys connectivity must be integers, got 2.9"),
        (_vtp("0 1 2 0 2 1", "3.7 6", offsets_type="Float64"),
         "Polys offsets must be integers, got 3.7"),
        (_vtp("0 1 2 0 2 1", "3 nan", offsets_type="Float64"),
         "Polys offsets must be integers, got nan"),
        (_vtp("0 1 2 0 2 1", "3 inf", offsets_type="Float64"),
         "Polys offsets must be integers, got inf"),
        (_vtp("0 1 2 0 2 1", "3 1e300", offsets_type="Float64"),
         "Polys offsets must be integers, got 1e\\+300"),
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
        ("0 3 6", "0 1 2 0 2.9 1.5", "POLYGONS CONNECTIVITY must be integers, got 2.9"),
        ("0 3.5 6", "0 1 2 0 2 1", "POLYGONS OFFSETS must be integers, got 3.5"),
        ("0 3 nan", "0 1 2 0 2 1", "POLYGONS OFFSETS must be integers, got nan"),
    ],
    ids=["connectivity 2.9", "offsets 3.5", "offsets nan"],
)
def test_vtk5_float_indices_must_be_integers(tmp_path, offsets, connectivity, problem):
    path = _write(tmp_path, "f.vtk", _vtk51(offsets, connectivity))
    with pytest.raises(ValueError, match=rf"^(.*/)?f\.vtk: {problem}"):
        load_mesh(path)
    whole = _write(tmp_path, "g.vtk", _vtk51("0 3 6", "0 1 2 0 2 1"))
    assert load_mesh(whole).faces.tolist() == [[0, 1, 2], [0, 2, 1]]
