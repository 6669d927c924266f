"""The study's output folder (refusal, --overwrite, atomic writes), any bone and side names,
and small studies (--n-eigs 2) on the synthetic cohort."""

from __future__ import annotations

import errno
import os
import pickle

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone

import sklearn_gsgw.study.report as report_module
from sklearn_gsgw.cli import main
from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.stats import RankCappedPCA
from sklearn_gsgw.study import run_study, write_report
from sklearn_gsgw.study.names import bone_label, ordered_bones, ordered_sides, side_label
from sklearn_gsgw.study.report import check_report_folder
from tests.helpers.cohorts import write_database
from tests.helpers.study_reference import study_manova_pvalue
from tests.helpers.study_settings import GPS_STUDY


@pytest.fixture(scope="module")
def table():
    return make_carpal_cohort(n_female=3, n_male=3, n_vertices=102, bones=["lun", "ham"])


@pytest.fixture(scope="module")
def result(table):
    return run_study(table, **GPS_STUDY)


def test_known_carpals_first_then_alphabetical():
    assert ordered_bones(["ulna", "mc3", "lun", "femur", "cap", "capitate", "Radius"]) == [
        "cap", "capitate", "lun", "femur", "mc3", "Radius", "ulna"]
    assert ordered_sides(["X", "L", "B", "R"]) == ["R", "L", "B", "X"]
    assert [bone_label(b) for b in ("cap", "uln", "ulna", "femur")] == [
        "Capitate", "Ulna", "Ulna", "Femur"]
    assert side_label("R") == "Right wrist" and side_label("X") == "Side X"


def test_any_side_code_and_bone_name_gets_its_own_table(table, tmp_path):
    renamed = table.assign(side=table["side"].map({"L": "left-ish", "R": "R"}),
                           bone=table["bone"].map({"lun": "lun", "ham": "tibia"}))
    result = run_study(renamed, **GPS_STUDY)
    assert result.sides == ["R", "left-ish"]
    assert list(result.tables["left-ish"].index) == ["Lunate", "Tibia"]
    files = write_report(result, tmp_path / "out", figures=True)
    assert {"table_right.csv", "table_side_left-ish.csv", "figures/gsgw_codes.png"} <= set(files)
    text = (tmp_path / "out" / "report.md").read_text()
    assert "## Side left-ish" in text and "| Tibia |" in text


def test_a_folder_with_a_report_is_refused_unless_overwrite(result, table, tmp_path):
    out = tmp_path / "out"
    write_report(result, out, figures=False)
    before = (out / "report.html").read_bytes()
    with pytest.raises(ValueError, match=r"already holds a report \(report.html, report.md, "
                                         r"results.csv\)"):
        write_report(result, out, figures=False)
    assert (out / "report.html").read_bytes() == before
    # overwrite: a right-only run replaces the report and removes the left tables it no
    # longer writes; other files in the folder are left alone
    (out / "my-notes.txt").write_text("mine")
    right = run_study(table[table["side"] == "R"], **GPS_STUDY)
    files = write_report(right, out, figures=False, overwrite=True)
    assert not (out / "table_left.csv").exists() and (out / "table_right.csv").is_file()
    assert (out / "my-notes.txt").read_text() == "mine"
    assert set(p.name for p in out.iterdir()) == {p.name for p in files.values()} | {
        "my-notes.txt"}
    with pytest.raises(ValueError, match="is not a folder"):
        write_report(result, out / "my-notes.txt")


def test_overwriting_without_figures_removes_every_figure_of_the_earlier_run(result, tmp_path):
    out = tmp_path / "out"
    drawn = write_report(result, out, figures=True)
    assert "figures/group_scores.png" in drawn  # a figure of every kind the result has
    write_report(result, out, figures=False, overwrite=True)
    assert list((out / "figures").iterdir()) == []


def test_an_interrupted_write_leaves_no_complete_looking_report(result, tmp_path, monkeypatch):
    out = tmp_path / "out"
    write_report(result, out, figures=False)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report_module, "html_page", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(result, out, figures=False, overwrite=True)
    assert not (out / "report.html").exists()  # the old one is gone, no new one yet
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    # a rerun is refused (the files are the user's), saying that the report is incomplete
    monkeypatch.undo()
    with pytest.raises(ValueError, match=r"out: holds an incomplete report \(report.md, "
                                         r"results.csv, no report.html: its run was "
                                         r"interrupted\); choose another folder or replace "
                                         r"it with write_report\(\.\.\., overwrite=True\)$"):
        write_report(result, out, figures=False)
    assert (out / "results.csv").is_file()

    def broken_write(self, data):  # a disk that fills up during the write
        with open(self, "wb") as handle:
            handle.write(data[:10])
        raise OSError(28, "No space left on device")

    monkeypatch.undo()
    monkeypatch.setattr(report_module.Path, "write_bytes", broken_write)
    with pytest.raises(OSError, match="No space left"):
        write_report(result, tmp_path / "full", figures=False)
    assert list((tmp_path / "full").iterdir()) == []  # no half-written file under any name


def test_cli_refuses_an_existing_report_before_running(table, tmp_path, capsys, monkeypatch):
    database = tmp_path / "db"
    metadata = write_database(database, table)
    out = tmp_path / "out"
    argv = ["study", str(database), "--metadata", str(metadata), "--out", str(out),
            "--descriptors", "gps", "--n-eigs", "8", "--n-permutations", "9", "--n-jobs", "1",
            "--no-figures", "--quiet"]
    assert main(argv) == 0
    import sklearn_gsgw.study as study_module

    monkeypatch.setattr(study_module, "run_study", None)  # would fail if it were reached
    assert main(argv) == 1
    assert capsys.readouterr().err.endswith(
        "already holds a report (report.html, report.md, results.csv); choose another folder "
        "or replace it with gsgw study --overwrite\n")
    (out / "report.html").unlink()  # as a run interrupted while writing the report leaves it
    assert main(argv) == 1
    assert capsys.readouterr().err.endswith(
        "holds an incomplete report (report.md, results.csv, no report.html: its run was "
        "interrupted); choose another folder or replace it with gsgw study --overwrite\n")
    monkeypatch.undo()
    assert main([*argv, "--overwrite"]) == 0
    assert (out / "report.html").is_file()


def test_two_eigenvalues_run_without_a_grid(tmp_path, capsys):
    table = make_carpal_cohort(n_female=5, n_male=5, n_vertices=102, bones=["ham"])
    database = tmp_path / "db"
    metadata = write_database(database, table)
    code = main(["study", str(database), "--metadata", str(metadata), "--out",
                 str(tmp_path / "out"), "--n-eigs", "2", "--resolution", "3",
                 "--n-permutations", "9", "--n-jobs", "1", "--no-figures", "--quiet"])
    assert code == 0, capsys.readouterr().err
    results = pd.read_csv(tmp_path / "out" / "results.csv")
    # each MANOVA p is statsmodels' on the descriptor matrix of the same study in Python
    same = run_study(table, n_eigs=2, resolution=3, n_permutations=9, sensitivity=None)
    expected = [study_manova_pvalue(same, row) for _, row in results.iterrows()]
    np.testing.assert_allclose(results["manova_p"], expected, rtol=1e-9)
    assert "sensitivity grid skipped: it needs at least 3 eigenvalues (n_eigs = 2)" in (
        tmp_path / "out" / "report.md").read_text()
    assert not (tmp_path / "out" / "sensitivity.csv").exists()


def test_rank_capped_pca_is_keyword_only_and_clones():
    with pytest.raises(TypeError):
        RankCappedPCA(3)
    pca = RankCappedPCA(n_components=3, whiten=False)
    assert clone(pca).get_params() == pca.get_params()
    X = np.random.default_rng(0).standard_normal((8, 5))
    fitted = pickle.loads(pickle.dumps(pca.fit(X)))
    np.testing.assert_array_equal(fitted.transform(X), pca.transform(X))


def test_a_bad_in_memory_mesh_is_skipped_or_named_by_its_row(table):
    bad = table.copy()
    mesh = bad.loc[2, "mesh"]
    vertices = mesh.vertices.copy()
    vertices[0, 0] = np.nan
    bad.at[2, "mesh"] = (vertices, mesh.faces)
    with pytest.raises(ValueError, match=r"^row 2: 1 vertex with NaN or inf coordinates"):
        run_study(bad, **GPS_STUDY)
    result = run_study(bad, on_error="skip", **GPS_STUDY)
    assert result.skipped.to_dict("records") == [dict(
        path="row 2", subject=bad.loc[2, "subject"], bone=bad.loc[2, "bone"],
        side=bad.loc[2, "side"], reason=result.skipped.loc[0, "reason"])]
    assert result.skipped.loc[0, "reason"].startswith("row 2: 1 vertex with NaN")
    assert len(result.meta) == len(bad) - 1 and result.parameters["n_skipped"] == 1
    hit = (result.results["side"] == bad.loc[2, "side"]) & (
        result.results["bone"] == bad.loc[2, "bone"])
    assert (result.results.loc[hit, "n_skipped"] == 1).all()
    assert (result.results.loc[hit, "n_samples"] == 5).all()
    assert any("1 mesh(es) could not be read or solved" in note for note in result.notes)
    with pytest.raises(ValueError, match="'on_error' parameter of run_study must be one of"):
        run_study(table, on_error="ignore", **GPS_STUDY)


def test_covariate_columns_are_checked_before_any_solve(table):
    with pytest.raises(ValueError, match=r"missing the column\(s\) \['height'\]"):
        run_study(table, covariates=["height"], **GPS_STUDY)
    with pytest.raises(ValueError, match="cannot also be a covariate"):
        run_study(table, covariates="sex", **GPS_STUDY)
    gaps = table.assign(age=table["age"].where(table["subject"] != table["subject"].iloc[0]))
    with pytest.raises(ValueError, match=rf"covariate 'age' is missing for 1 subject\(s\): "
                                         rf"{table['subject'].iloc[0]}"):
        run_study(gaps, covariates=["age"], **GPS_STUDY)
    with pytest.raises(ValueError, match="'test' parameter of run_study must be one of"):
        run_study(table, test="anova", **GPS_STUDY)


def test_a_subject_with_two_meshes_of_one_bone_side_is_an_error(table):
    twice = pd.concat([table, table.iloc[[0]].assign(visit=2)], ignore_index=True)
    first = table.iloc[0]
    with pytest.raises(ValueError, match=rf"1 \(subject/side/bone\) have several rows: "
                                         rf"{first['subject']}/{first['side']}/{first['bone']}"):
        run_study(twice, **GPS_STUDY)


def test_the_grid_is_skipped_when_skipping_leaves_a_group_of_one(table):
    """The sensitivity bone-side loses a mesh under on_error="skip" so that one group has a
    single subject: the grid is skipped with a note (it raised inside GridSearchCV before)."""
    rows = table.query("side == 'R' and bone == 'ham'").sort_values("subject")
    first = rows.index[rows["sex"] == rows["sex"].iloc[0]][:2]
    bad = table.copy()
    for i in first:  # two of the three members of one group: that group keeps one subject
        mesh = bad.loc[i, "mesh"]
        vertices = mesh.vertices.copy()
        vertices[0, 0] = np.nan
        bad.at[i, "mesh"] = (vertices, mesh.faces)
    options = {**GPS_STUDY, "sensitivity": ("R", "ham"), "sensitivity_resolutions": (3, 4),
               "sensitivity_n_eigs": (4, 8)}
    result = run_study(bad, on_error="skip", **options)
    assert result.sensitivity is None
    assert any(note.startswith("sensitivity grid skipped: after leaving out the meshes")
               and "not two or more groups of at least 2" in note for note in result.notes)
    hit = result.results.query("side == 'R' and bone == 'ham'")
    assert hit["manova_p"].isna().all() and hit["note"].str.startswith("not tested").all()
    assert len(result.skipped) == 2


# --------------------------------------------------------------------------- writing the report


def test_the_writability_check_leaves_no_trace(tmp_path):
    out = tmp_path / "new" / "nested" / "report"
    assert check_report_folder(out, writable=True) == out
    assert list(tmp_path.iterdir()) == []  # the folders made for the probe are gone again
    existing = tmp_path / "existing"
    existing.mkdir()
    check_report_folder(existing, writable=True)
    assert list(existing.iterdir()) == []


def test_a_failed_write_names_the_file_and_says_the_report_is_incomplete(table, tmp_path,
                                                                        monkeypatch):
    # before: a full disk gave "[Errno 28] No space left on device", naming no file
    result = run_study(table, **GPS_STUDY)
    original = report_module._atomic_write

    def disk_full_at_parameters(path, payload):
        if path.name == "parameters.json":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        original(path, payload)

    monkeypatch.setattr(report_module, "_atomic_write", disk_full_at_parameters)
    out = tmp_path / "out"
    with pytest.raises(OSError, match="incomplete") as info:
        write_report(result, out, figures=False)
    assert info.value.errno == errno.ENOSPC
    assert str(out / "parameters.json") in str(info.value)
    assert not (out / "report.html").exists()
