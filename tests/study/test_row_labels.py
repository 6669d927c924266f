"""How the study's messages name a row of its mesh table: one rule for every message."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sklearn_gsgw.datasets import make_sphere
from sklearn_gsgw.study.names import row_label, row_labels


def test_a_row_is_named_by_its_path_then_its_mesh_file_then_its_index_label():
    sphere = make_sphere(42)
    table = pd.DataFrame({"path": ["a/cap.vtk", Path("b") / "cap.stl", None, float("nan")],
                          "mesh": [sphere, sphere, "c/cap.ply", sphere]}, index=[3, 7, 8, 12])
    assert row_labels(table) == ["a/cap.vtk", str(Path("b") / "cap.stl"), "c/cap.ply",
                                 "row 12"]
    assert row_label(table.drop(columns="path"), 2) == "c/cap.ply"
    assert row_label(table.reset_index(drop=True), 3) == "row 3"
