"""The coordinate systems a study's mesh files declare (3D Slicer's ``SPACE=`` tag): the
check before the spectra, and the system the map files declare."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import sklearn_gsgw.study.stages as stages
from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.io import load_mesh, read_coordinate_system, save_mesh
from sklearn_gsgw.study import run_study, write_report
from sklearn_gsgw.study.coordinate_systems import (
    coordinate_system_notes,
    map_coordinate_system,
)
from tests.helpers.study_settings import GPS_STUDY

#: 3 + 3 right hamates of 102 vertices; all 20 relabelings enumerated.
MAP_STUDY = dict(GPS_STUDY, n_permutations=19, n_components=2, maps="all")


@pytest.fixture(scope="module")
def hamates():
    table = make_carpal_cohort(n_female=3, n_male=3, n_vertices=102, bones=["ham"],
                               random_state=2)
    return table[table["side"] == "R"].reset_index(drop=True)


def _files(folder, table, systems, suffixes=(".vtk",)) -> pd.DataFrame:
    """``table`` with its meshes written to ``folder``, mesh i declaring ``systems[i]``
    (None: no tag) in the format ``suffixes[i % len(suffixes)]``."""
    rows = []
    for i, (row, system) in enumerate(zip(table.itertuples(index=False), systems,
                                          strict=True)):
        path = folder / f"{row.subject}_{row.bone}_{row.side}{suffixes[i % len(suffixes)]}"
        save_mesh(row.mesh, path, coordinate_system=system)
        rows.append({**row._asdict(), "mesh": str(path), "path": path.name})
    return pd.DataFrame(rows)


def _no_spectra(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a spectrum was computed")
    monkeypatch.setattr(stages, "study_spectra", refuse)


def test_the_maps_of_ras_files_declare_ras(hamates, tmp_path):
    table = _files(tmp_path, hamates, ["RAS"] * 6, suffixes=(".vtk", ".vtp", ".ply"))
    result = run_study(table, "sex", **MAP_STUDY)
    m = result.maps[("R", "ham")]
    assert m.coordinate_system == "RAS"
    assert not any("coordinate system" in note for note in result.notes)
    write_report(result, tmp_path / "report", figures=False)
    for suffix in (".vtp", ".vtk"):
        path = tmp_path / "report" / "maps" / f"right_ham{suffix}"
        assert read_coordinate_system(path) == "RAS"
        np.testing.assert_array_equal(load_mesh(path).vertices, m.vertices)  # as mapped


@pytest.mark.parametrize("source", ["untagged files", "in memory"])
def test_the_maps_of_inputs_that_declare_nothing_declare_nothing(hamates, tmp_path, source):
    """Slicer reads such inputs and their map alike (as LPS, or as RAS in a legacy scene),
    so the map stays on its bones whatever the reader assumes."""
    table = _files(tmp_path, hamates, [None] * 6) if source == "untagged files" else hamates
    result = run_study(table, "sex", **MAP_STUDY)
    assert result.maps[("R", "ham")].coordinate_system is None
    write_report(result, tmp_path / "report", figures=False)
    for suffix in (".vtp", ".vtk"):
        path = tmp_path / "report" / "maps" / f"right_ham{suffix}"
        assert read_coordinate_system(path) is None
        assert b"SPACE" not in path.read_bytes()


def test_a_mapped_bone_side_with_ras_and_lps_files_is_refused_before_the_spectra(
        hamates, tmp_path, monkeypatch):
    systems = ["RAS", "LPS", "RAS", "LPS", None, "RAS"]
    table = _files(tmp_path, hamates, systems)
    _no_spectra(monkeypatch)
    with pytest.raises(ValueError) as info:
        run_study(table, "sex", **MAP_STUDY)
    message = str(info.value)
    names = table["path"].tolist()
    assert message.startswith("Right wrist, Hamate: the mesh files declare different "
                              "coordinate systems")
    assert f"RAS: {names[0]}, {names[2]}, {names[5]}; LPS: {names[1]}, {names[3]})" in message
    assert "a half turn apart about the superior axis" in message
    assert "save them again" in message and "coordinate_system='LPS'" in message
    assert names[4] not in message


def test_ras_and_lps_files_of_a_bone_side_not_mapped_are_noted(hamates, tmp_path):
    """The LPS files hold their meshes turned by the half turn, as real exports do; the
    group tests are those of the meshes all in one frame."""
    turned = hamates.assign(mesh=[m.with_vertices(m.vertices * [-1, -1, 1]) if i % 2 else m
                                  for i, m in enumerate(hamates["mesh"])])
    result = run_study(_files(tmp_path, turned, ["RAS", "LPS"] * 3), "sex", **GPS_STUDY)
    mixed = [note for note in result.notes if "different coordinate systems" in note]
    assert len(mixed) == 1 and "the group tests do not" in mixed[0]
    (tmp_path / "one_frame").mkdir()
    plain = run_study(_files(tmp_path / "one_frame", hamates, ["RAS"] * 6), "sex", **GPS_STUDY)
    pd.testing.assert_frame_equal(result.results, plain.results, rtol=1e-9)


def test_the_check_follows_the_map_choice(hamates, tmp_path):
    table = _files(tmp_path, hamates, ["RAS", "LPS"] * 3)
    for maps in (None, (("L", "ham"),)):
        notes = coordinate_system_notes(table, maps)
        assert len(notes) == 1 and notes[0].startswith("Right wrist, Hamate: the mesh files")
    for maps in ("all", "significant", (("R", "ham"),)):
        with pytest.raises(ValueError, match="the correspondence of the maps would take"):
            coordinate_system_notes(table, maps)


def test_files_of_which_some_declare_none_are_noted_by_name(hamates, tmp_path):
    table = _files(tmp_path, hamates, ["LPS", "LPS", None, "LPS", "LPS", None])
    (note,) = coordinate_system_notes(table, "all")
    names = table["path"].tolist()
    assert note.startswith("Right wrist, Hamate: 4 of the 6 mesh files declare the "
                           f"coordinate system LPS (3D Slicer's SPACE= tag) and 2 declare "
                           f"none: {names[2]}, {names[5]}; 3D Slicer reads those as LPS")
    assert coordinate_system_notes(_files(tmp_path, hamates, [None] * 6), "all") == []
    assert coordinate_system_notes(_files(tmp_path, hamates, ["RAS"] * 6), "all") == []
    assert coordinate_system_notes(hamates, "all") == []  # in-memory meshes declare none


def test_the_map_declares_the_system_its_files_declare(hamates, tmp_path):
    table = _files(tmp_path, hamates, [None, "RAS", None, "RAS", None, None])
    assert map_coordinate_system(table["mesh"]) == "RAS"
    assert map_coordinate_system([*hamates["mesh"], table["mesh"].iat[1]]) == "RAS"
    assert map_coordinate_system(hamates["mesh"]) is None
    assert map_coordinate_system(_files(tmp_path, hamates, [None] * 6)["mesh"]) is None
