"""The study's inputs: pooled sides, repaired meshes, the per-mesh QC table, one mesh in
two rows, labels that differ only in invisible characters, and a run that stops."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from sklearn_gsgw import LBOSpectrum
from sklearn_gsgw.correspondence import mirror_mesh
from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.io import save_mesh
from sklearn_gsgw.mesh import TriMesh
from sklearn_gsgw.study import StudyAbortedError, methods_text, run_study, write_report
from sklearn_gsgw.study.mesh_qc import QC_COLUMNS
from tests.helpers.study_reference import sensitivity_pvalues
from tests.helpers.study_settings import GSGW_GPS_STUDY


@pytest.fixture(scope="module")
def cohort():
    """4 subjects (2 F, 2 M), 2 bones, both wrists, 102 vertices."""
    return make_carpal_cohort(n_female=2, n_male=2, n_vertices=102, bones=["lun", "cap"])


@pytest.fixture(scope="module")
def one_sided(cohort):
    """Each subject scanned on one side: 90001 (F) and 90003 (M) on the left, the others on
    the right, so that every side has one subject per group; 90002 has both sides."""
    left = cohort["subject"].isin(["90001", "90002", "90003"])
    right = ~cohort["subject"].isin(["90001", "90003"])
    keep = np.where(cohort["side"] == "L", left, right)
    return cohort[keep].reset_index(drop=True)


def with_defects(mesh: TriMesh, name="mesh") -> TriMesh:
    """``mesh`` plus a copy of triangle 20 (a duplicate triangle) and a fin: a new vertex
    off the surface joined to the edge (a, b) of triangle 10, which becomes non-manifold."""
    a, b, c = mesh.faces[10]
    tip = mesh.vertices[[a, b]].mean(axis=0) + 0.5 * (mesh.vertices[c] - mesh.vertices[a])
    vertices = np.vstack([mesh.vertices, tip])
    faces = np.vstack([mesh.faces, mesh.faces[20], [a, b, len(mesh.vertices)]])
    return TriMesh(vertices, faces, name)


# --------------------------------------------------------------------------- pooled sides


def test_bone_sides_testable_only_pooled_get_the_pooling_hint_in_the_notes(cohort):
    # the left wrist of one man only: its bone-sides cannot be tested, the right ones can
    left_men = (cohort["side"] == "L") & (cohort["sex"] == "M")
    ragged = cohort[~left_men | (cohort["subject"] == cohort.loc[left_men, "subject"].min())]
    result = run_study(ragged.reset_index(drop=True), "sex", **GSGW_GPS_STUDY)
    hints = [n for n in result.notes if "sides='pooled'" in n]
    assert hints == ["2 bone-side(s) not tested (Left wrist, Capitate; Left wrist, Lunate) "
                     "can be tested with the sides pooled (left bones mirrored onto the right, "
                     "one mesh per subject): pass sides='pooled' (gsgw study --sides pooled)"]
    assert not [n for n in run_study(cohort, "sex", **GSGW_GPS_STUDY).notes
                if "sides='pooled'" in n]


def test_a_cohort_testable_only_pooled_stops_with_one_short_line(one_sided):
    with pytest.raises(StudyAbortedError) as info:
        run_study(one_sided, "sex", **GSGW_GPS_STUDY)
    message = str(info.value)
    assert "\n" not in message and len(message) < 400
    assert message.startswith("no bone-side can be tested: 4 bone-side(s), e.g. Right wrist, "
                              "Capitate: groups F, M with fewer than 2 subjects")
    assert message.endswith("2 of the 2 bones can be tested: pass sides='pooled' (gsgw study "
                            "--sides pooled)")
    untested = info.value.untested
    assert list(untested.columns) == ["side", "bone", "n_subjects", "group_sizes", "reason"]
    assert len(untested) == 4  # the left side has 90002's bones too
    assert set(untested["group_sizes"]) == {"F:1;M:1", "F:2;M:1"}
    assert info.value.skipped is None  # refused before any mesh was read


def test_the_automatic_sensitivity_grid_is_chosen_among_the_pooled_bone_sides(one_sided):
    """'auto' is resolved after the pooling: there is no right hamate, so the first
    testable pooled bone (the capitate, in the paper's order)."""
    result = run_study(one_sided, "sex", sides="pooled",
                       **{**GSGW_GPS_STUDY, "sensitivity": "auto", "sensitivity_resolutions": (4,),
                          "sensitivity_n_eigs": (6, 8)})
    assert result.parameters["sensitivity"] == ["pooled", "cap"]
    pd.testing.assert_frame_equal(result.sensitivity,
                                  sensitivity_pvalues(result, "pooled", "cap"), rtol=1e-9)


def test_pooled_sides_mirror_the_left_meshes_and_test_each_bone_across_subjects(one_sided):
    result = run_study(one_sided, "sex", sides="pooled",
                       **{**GSGW_GPS_STUDY, "sensitivity": ("L", "lun")})
    assert result.sides == ["pooled"]
    assert set(result.results["group_sizes"]) == {"F:2;M:2"}
    assert result.results["manova_p"].notna().all()
    # one mesh per subject and bone; 90002's left bones are not used (its right ones are)
    meshes = result.meshes
    used = meshes[meshes["status"] == "used"]
    assert sorted(used.groupby("bone")["subject"].apply(list).sum()) == sorted(
        ["90001", "90002", "90003", "90004"] * 2)
    assert used.set_index(["subject", "bone"])["mirrored"].to_dict() == {
        (s, b): s in ("90001", "90003") for s in ("90001", "90002", "90003", "90004")
        for b in ("cap", "lun")}
    unused = meshes[meshes["status"] == "not used"]
    assert unused[["subject", "side"]].drop_duplicates().values.tolist() == [["90002", "L"]]
    assert (unused["reason"] == "pooled sides: this subject's right bone is used").all()
    assert result.meta["original_side"].tolist() == used["side"].tolist()
    # the mesh solved is the mirror image: the example is 90001's left lunate, x -> -x
    source = one_sided.query("subject == '90001' and bone == 'lun'")["mesh"].item()
    np.testing.assert_array_equal(result.example_spectrum.mesh.vertices,
                                  mirror_mesh(source).vertices)
    # ("L", "lun") is the pooled lunate: the grid is that of the four pooled lunates
    pd.testing.assert_frame_equal(result.sensitivity,
                                  sensitivity_pvalues(result, "pooled", "lun"), rtol=1e-9)
    assert "left bones mirrored onto the right (x → −x" in methods_text(result)
    assert any(n.startswith("sides pooled: 2 subject(s)") is False and "4 left mesh(es) "
               "mirrored" in n for n in result.notes)
    # a mirror image has the spectrum of its source (to the solver's accuracy)
    direct = LBOSpectrum(n_eigs=8).fit_transform([source])[0].eigenvalues
    row = result.meta.query("subject == '90001' and bone == 'lun'").index.item()
    np.testing.assert_allclose(result.spectra[row].eigenvalues, direct, rtol=1e-8, atol=1e-12)


def test_the_side_scanned_is_a_covariate_of_a_pooled_study_only(cohort, one_sided):
    pooled = run_study(one_sided, "sex", sides="pooled", covariates=["side"],
                       **{**GSGW_GPS_STUDY, "n_components": 1})
    assert pooled.parameters["formula"] == "shape ~ original_side + sex"
    assert pooled.results["manova_p"].notna().all()
    assert pooled.meshes["mirrored"].sum() == 4
    with pytest.raises(ValueError, match=r"covariate 'side' is constant within each test .*"
                                         r"pass sides='pooled' \(gsgw study --sides pooled\)"):
        run_study(cohort, "sex", covariates=["side"], **GSGW_GPS_STUDY)


def test_pooling_needs_left_and_right(cohort):
    odd = cohort.assign(side=cohort["side"].map({"L": "L", "R": "X"}))
    with pytest.raises(ValueError, match=r"sides must be L and R; the table also has side\(s\) X"):
        run_study(odd, "sex", sides="pooled", **GSGW_GPS_STUDY)
    with pytest.raises(ValueError, match=r"'sides' parameter of run_study must be one of"):
        run_study(cohort, "sex", sides="both", **GSGW_GPS_STUDY)
    with pytest.raises(ValueError, match=r"'on_invalid' parameter of run_study must be one of"):
        run_study(cohort, "sex", on_invalid="fix", **GSGW_GPS_STUDY)
    with pytest.raises(ValueError, match=r"'allow_duplicate_meshes' parameter of run_study "
                                         r"must be a bool\. Got 'yes' instead"):
        run_study(cohort, "sex", allow_duplicate_meshes="yes", **GSGW_GPS_STUDY)


# --------------------------------------------------------------------------- repair, QC table


@pytest.fixture(scope="module")
def right_lunates(cohort):
    return cohort.query("side == 'R' and bone == 'lun'").reset_index(drop=True)


def test_a_repairable_mesh_is_repaired_listed_and_solved_as_its_clean_version(right_lunates):
    clean = right_lunates["mesh"].iloc[1]
    table = right_lunates.copy()
    table.loc[1, "mesh"] = with_defects(clean)
    with pytest.raises(ValueError, match=r"^row 1: 1 duplicate triangle, 1 non-manifold edge .*"
                                         r"gsgw study --repair, run_study\(on_invalid='repair'\)"):
        run_study(table, "sex", **GSGW_GPS_STUDY)
    result = run_study(table, "sex", on_invalid="repair", **GSGW_GPS_STUDY)
    a, b = sorted(clean.faces[10][:2])
    assert result.meshes["repairs"].tolist()[1] == (
        f"1 duplicate triangle removed, 1 fin triangle removed at edge ({a}, {b}), 1 vertex "
        "removed (unreferenced or in smaller components)")
    assert result.meshes["repairs"].drop(index=1).eq("").all()
    assert result.meshes.loc[1, ["n_vertices", "n_faces"]].tolist() == [clean.n_vertices,
                                                                       clean.n_faces]
    assert any(n.startswith("1 mesh(es) were repaired before their spectra were computed "
                            "(on_invalid='repair'; listed in meshes.csv): row 1 (1 duplicate")
               for n in result.notes)
    # the repaired mesh is the clean one: the same numbers as a study of the clean table
    reference = run_study(right_lunates, "sex", **GSGW_GPS_STUDY)
    np.testing.assert_allclose(result.results["manova_p"], reference.results["manova_p"],
                               rtol=1e-9)


def _naive_min_angle(mesh: TriMesh) -> float:
    corners = mesh.vertices[mesh.faces]
    angles = []
    for k in range(3):
        u = corners[:, (k + 1) % 3] - corners[:, k]
        w = corners[:, (k + 2) % 3] - corners[:, k]
        cosine = np.sum(u * w, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
        angles.append(np.degrees(np.arccos(np.clip(cosine, -1, 1))))
    return float(np.min(angles))


def test_the_qc_table_has_one_row_per_input_mesh_with_its_facts(tmp_path):
    table = make_carpal_cohort(n_female=3, n_male=2, n_vertices=102, bones=["lun"])
    table = table.query("side == 'R'").reset_index(drop=True)
    table["mesh"] = table["mesh"].astype(object)
    bigger = table["mesh"].iloc[3]
    table.at[3, "mesh"] = bigger.with_vertices(bigger.vertices * 2.0)  # twice the length
    broken = tmp_path / "broken.vtk"
    broken.write_text("# vtk DataFile Version 4.2\ntruncated\n")
    table.at[0, "mesh"] = str(broken)
    result = run_study(table, "sex", on_error="skip", **GSGW_GPS_STUDY)
    qc = result.meshes
    assert list(qc.columns) == list(QC_COLUMNS) and len(qc) == 5
    assert qc["status"].tolist() == ["skipped", "used", "used", "used", "used"]
    assert qc["reason"].iloc[0].startswith(f"{broken}: ") and qc["path"].iloc[0] == str(broken)
    assert qc[["n_vertices", "area"]].iloc[0].isna().all()
    meshes = [table["mesh"].iloc[i] for i in (1, 2, 3, 4)]
    assert qc["n_vertices"].iloc[1:].tolist() == [m.n_vertices for m in meshes]
    assert qc["n_faces"].iloc[1:].tolist() == [m.n_faces for m in meshes]
    np.testing.assert_allclose(qc["area"].iloc[1:], [s.total_area for s in result.spectra],
                               rtol=1e-12)
    np.testing.assert_allclose(qc["min_angle"].iloc[1:], [_naive_min_angle(m) for m in meshes],
                               rtol=1e-9)
    area = qc["area"].iloc[1:].to_numpy()
    np.testing.assert_allclose(qc["relative_size"].iloc[1:], np.sqrt(area / np.median(area)),
                               rtol=1e-12)
    assert qc["relative_size"].iloc[3] > 1.5  # the doubled mesh is flagged in the report
    write_report(result, tmp_path / "out", figures=False)
    back = pd.read_csv(tmp_path / "out" / "meshes.csv", keep_default_na=False)
    assert back["path"].tolist() == qc["path"].tolist()
    assert back["status"].tolist() == qc["status"].tolist()
    page = (tmp_path / "out" / "report.md").read_text()
    section = page.split("## Meshes", 1)[1].split("##", 1)[0]
    assert "5 input meshes: 4 used, 1 skipped." in section
    assert "| broken.vtk |" in section and f"| {table['subject'].iloc[3]} |" in section
    assert "All 5 meshes" in (tmp_path / "out" / "report.html").read_text()


# --------------------------------------------------------------------------- identity


def test_one_file_under_two_subject_ids_is_refused_naming_both(right_lunates, tmp_path):
    """The manifest's 090002 and 90002: n grew by the repeated subject, p shrank."""
    table = right_lunates.copy()
    paths = []
    for i, mesh in enumerate(table["mesh"]):
        paths.append(str(save_mesh(mesh, tmp_path / f"m{i}.vtk")))
    table["mesh"] = table["path"] = paths
    twice = pd.concat([table, table.iloc[[1]].assign(subject="0" + table["subject"].iloc[1])],
                      ignore_index=True)
    with pytest.raises(ValueError, match=r"^2 rows list the same mesh \(file content identical\)"
                                         r" under different subjects, sides or bones: subject "
                                         r"90002, Right wrist, Lunate \(.*m1\.vtk\); subject "
                                         r"090002, Right wrist, Lunate \(.*m1\.vtk\); .*"
                                         r"allow_duplicate_meshes=True \(gsgw study "
                                         r"--allow-duplicate-meshes\)"):
        run_study(twice, "sex", **GSGW_GPS_STUDY)
    allowed = run_study(twice, "sex", allow_duplicate_meshes=True, **GSGW_GPS_STUDY)
    assert allowed.results["n_samples"].iloc[0] == 5
    assert any(n.startswith("2 rows list the same mesh (mesh content identical; "
                            "allow_duplicate_meshes=True)") for n in allowed.notes)


def test_the_same_mesh_in_two_formats_is_refused_after_it_is_read(right_lunates, tmp_path):
    table = right_lunates.copy()
    paths = [str(save_mesh(m, tmp_path / f"m{i}.vtk")) for i, m in enumerate(table["mesh"])]
    paths[2] = str(save_mesh(table["mesh"].iloc[1], tmp_path / "copy.ply"))  # other bytes
    table["mesh"] = table["path"] = paths
    with pytest.raises(StudyAbortedError, match=r"^2 rows list the same mesh \(mesh content "
                                                r"identical\)") as info:
        run_study(table, "sex", **GSGW_GPS_STUDY)
    assert info.value.meshes is not None and len(info.value.meshes) == 4
    in_memory = right_lunates.assign(mesh=[*right_lunates["mesh"].iloc[:3],
                                           right_lunates["mesh"].iloc[0]])
    with pytest.raises(ValueError, match=r"subject 90001, .* \(row 0\); subject 90004, .* "
                                         r"\(row 3\)"):
        run_study(in_memory, "sex", **GSGW_GPS_STUDY)


# --------------------------------------------------------------------------- labels


@pytest.mark.parametrize("twin", ["F\u200b", "F\ufeff", "\uff26", " F"])
def test_a_label_spelt_with_invisible_characters_is_refused_with_both_spellings(
        right_lunates, twin):
    sex = right_lunates["sex"].mask(right_lunates["subject"] == "90002", twin)
    with pytest.raises(ValueError) as info:
        run_study(right_lunates.assign(sex=sex), "sex", **GSGW_GPS_STUDY)
    message = str(info.value)
    assert message.startswith("group column 'sex' has labels that differ only in case, "
                              "invisible characters, Unicode compatibility forms or surrounding "
                              "blanks")
    assert f"{'F'!r} (subject 90001)" in message and f"{twin!r} (subject 90002)" in message
    covariate = right_lunates.assign(site=np.where(right_lunates["subject"] == "90003",
                                                   "a\u200b", "a"))
    with pytest.raises(ValueError, match=r"covariate 'site' has labels .*'a\\u200b' "
                                         r"\(subject 90003\)"):
        run_study(covariate, "sex", covariates=["site"], **GSGW_GPS_STUDY)


def test_one_spelling_with_invisible_characters_is_normalized(right_lunates):
    """'M\\ufeff' on every man's row (a spreadsheet's byte-order mark) is the label M."""
    odd = right_lunates.assign(sex=right_lunates["sex"].replace({"M": "M\ufeff"}))
    result = run_study(odd, "sex", **GSGW_GPS_STUDY)
    assert set(result.meta["sex"]) == {"F", "M"}
    assert set(result.results["group_sizes"]) == {"F:2;M:2"}
    np.testing.assert_array_equal(
        result.results["manova_p"],
        run_study(right_lunates, "sex", **GSGW_GPS_STUDY).results["manova_p"])


def test_bone_codes_and_names_in_one_table_are_one_bone(right_lunates):
    named = right_lunates.assign(bone=np.where(right_lunates["subject"] < "90003", "lunate",
                                               "lun"))
    result = run_study(named, "sex", **GSGW_GPS_STUDY)
    assert set(result.results["bone"]) == {"lun"}
    assert "bone names that name the same bone are studied as one: 'lun' / 'lunate' as " \
           "'lun'" in result.notes


# --------------------------------------------------------------------------- stops


def test_a_run_stopped_after_skipping_keeps_what_it_skipped(right_lunates, tmp_path):
    broken = tmp_path / "broken.vtk"
    broken.write_text("# vtk DataFile Version 4.2\ntruncated\n")
    table = right_lunates.assign(mesh=[str(broken), *right_lunates["mesh"].iloc[1:]])
    with pytest.raises(StudyAbortedError, match=re.escape(
            "no bone-side can be tested after leaving out the meshes that could not be read "
            "or solved: 1 bone-side(s), e.g. Right wrist, Lunate: group F with fewer than 2 "
            "subjects")) as info:
        run_study(table, "sex", on_error="skip", **GSGW_GPS_STUDY)
    assert info.value.skipped["path"].tolist() == [str(broken)]
    assert info.value.meshes["status"].tolist() == ["skipped", "used", "used", "used"]
    every = right_lunates.assign(mesh=[str(broken)] * 4, path=[str(broken)] * 4)
    with pytest.raises(StudyAbortedError, match=r"^none of the 4 meshes could be read or "
                                                r"solved \(the first: .*broken\.vtk: "
                                                r"[^;]*\)$") as info:
        run_study(every, "sex", on_error="skip", allow_duplicate_meshes=True, **GSGW_GPS_STUDY)
    assert len(info.value.skipped) == 4


def test_labels_from_undecodable_file_names_are_shown_and_drawn(right_lunates, tmp_path):
    """A subject and a bone taken from a file name with a byte that is not UTF-8 (a lone
    surrogate): before, the permutation seed and the figures failed to encode it."""
    odd = right_lunates.assign(bone="lun\udce9",
                               subject=right_lunates["subject"] + "\udce9")
    result = run_study(odd, "sex", **GSGW_GPS_STUDY)
    assert set(result.results["bone"]) == {"lun\ufffd"}
    assert result.meta["subject"].str.endswith("\ufffd").all()
    write_report(result, tmp_path / "out")  # with the figures
    assert "Lun\ufffd" in (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    twins = right_lunates.assign(sex=["F\udce9", "F\udce8", "M", "M"])
    with pytest.raises(ValueError, match=r"'F\\udce8' \(subject 90002\) / 'F\\udce9' "
                                         r"\(subject 90001\)"):
        run_study(twins, "sex", **GSGW_GPS_STUDY)
