"""The study's maps: run_study(maps=...), gsgw study/demo --maps, the files, the report."""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pandas as pd
import pytest
from threadpoolctl import threadpool_limits

from sklearn_gsgw.cli import main
from sklearn_gsgw.correspondence import BoneCorrespondence, CorrespondenceWarning
from sklearn_gsgw.correspondence.qc import qc_failures
from sklearn_gsgw.datasets import load_manifest, make_carpal_cohort
from sklearn_gsgw.io import load_mesh, load_point_data, save_mesh
from sklearn_gsgw.stats import VertexwiseGroupTest
from sklearn_gsgw.study import run_study, write_report
from sklearn_gsgw.study.group_tests import bone_side_seed
from sklearn_gsgw.study.map_files import point_data, qc_table
from sklearn_gsgw.study.map_view import plotly_available
from sklearn_gsgw.study.maps import check_maps, group_split

#: Small and fast: 4 + 4 subjects (70 relabelings, all enumerated), 302 vertices.
STUDY = dict(descriptors=("gsgw",), n_eigs=11, resolution=5, n_components=3,
             n_permutations=99, random_state=3, sensitivity=None)
CLI = ["--descriptors", "gsgw", "--n-eigs", "11", "--resolution", "5", "--n-components", "3",
       "--n-permutations", "99", "--seed", "3", "--sensitivity", "none"]


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread():
    with threadpool_limits(limits=1):
        yield


@pytest.fixture(scope="module")
def manifest(tmp_path_factory):
    """The trapezia of 4 + 4 subjects, both wrists, as .vtk files and a manifest CSV."""
    folder = tmp_path_factory.mktemp("cohort")
    table = make_carpal_cohort(4, 4, 302, bones=["tpm"], random_state=1, shape_effect=0.15)
    rows = []
    for row in table.itertuples(index=False):
        path = folder / f"{row.subject}_{row.bone}_{row.side}.vtk"
        save_mesh(row.mesh, path)
        rows.append({"path": path.name, "subject": row.subject, "bone": row.bone,
                     "side": row.side, "sex": row.sex, "age": row.age})
    path = folder / "manifest.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


@pytest.fixture(scope="module")
def api(manifest):
    return run_study(load_manifest(manifest), maps="all", **STUDY)


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_gsgw_study_maps_writes_readable_surfaces_equal_to_the_study_result(
        manifest, api, tmp_path, capsys):
    out = tmp_path / "report"
    code, stdout, err = run(["study", manifest, "--maps", "all", "--out", out, *CLI], capsys)
    assert code == 0, err
    assert set(api.maps) == {("R", "tpm"), ("L", "tpm")}
    for (side, bone), m in api.maps.items():
        stem = out / "maps" / f"{'right' if side == 'R' else 'left'}_{bone}"
        expected = point_data(m)
        assert {"effect_mm", "t", "p", "p_corrected", "significant", "mode_1",
                "mode_1_normal"} <= set(expected)
        for suffix in (".vtp", ".vtk"):
            arrays = load_point_data(stem.with_suffix(suffix))
            assert set(arrays) == set(expected)
            for name, values in expected.items():
                np.testing.assert_array_equal(arrays[name], values, err_msg=name)
            surface = load_mesh(stem.with_suffix(suffix))
            np.testing.assert_array_equal(surface.vertices, m.vertices)
            np.testing.assert_array_equal(surface.faces, m.faces)
        np.testing.assert_array_equal(arrays["effect_mm"], m.effect)
        np.testing.assert_array_equal(arrays["p_corrected"], m.pvalue_corrected)
        table = pd.read_csv(f"{stem}.csv")
        assert len(table) == m.n_vertices
        np.testing.assert_array_equal(table["significant"].to_numpy(), m.significant)
        qc = pd.read_csv(f"{stem}_qc.csv")
        assert list(qc["subject"].astype(str)) == [str(s) for s in m.subjects]
    assert "timings:" in stdout and " maps " in stdout.split("timings:")[1]
    assert "maps: 2 bone-side(s)" in stdout
    assert "maps" in api.timings
    html = (out / "report.html").read_text()
    for name in ("map_right_tpm", "modes_right_tpm", "map_left_tpm", "modes_left_tpm"):
        assert f'id="fig-{name}"' in html and (out / "figures" / f"{name}.png").is_file()
    assert "Where the groups differ" in html and "correspondence quality checks" in html
    assert "Vertex-wise maps (2 bone-sides" in html
    if plotly_available():
        assert html.count('id="maps-3d"') == 1
        assert html.count("plotly.js v") == 1  # inlined once for the whole page
    markdown = (out / "report.md").read_text()
    assert "figures/map_right_tpm.png" in markdown and "maps/" in markdown


def test_the_map_is_the_vertexwise_test_of_the_correspondence_with_the_bone_side_seed(
        manifest):
    table = load_manifest(manifest)
    result = run_study(table, maps=[("R", "tpm")], covariates=["age"], **STUDY)
    m = result.maps[("R", "tpm")]
    right = table[table.side == "R"].sort_values("subject", kind="stable")
    correspondence = BoneCorrespondence(qc_warning=False)
    Y = correspondence.fit_transform(right["path"].tolist())
    seed = bone_side_seed(np.random.SeedSequence(3).entropy, "R", "tpm")
    test = VertexwiseGroupTest(n_permutations=99, random_state=seed).fit(
        Y, right["sex"].to_numpy(), template=correspondence.template_,
        covariates=right[["age"]].reset_index(drop=True))
    np.testing.assert_array_equal(m.pvalue_corrected, test.pvalue_corrected_)
    np.testing.assert_array_equal(m.statistic, test.statistic_)
    np.testing.assert_allclose(m.effect, test.effect_, rtol=0, atol=0)
    assert m.covariates == ("age",) and not m.exact and m.n_permutations == 99  # rows: 8!
    # the mean bone is the test's Procrustes mean moved rigidly: the same shape and size
    distances = np.linalg.norm(m.vertices[:, None] - m.vertices[None, :10], axis=2)
    expected = np.linalg.norm(test.mean_shape_[:, None] - test.mean_shape_[None, :10], axis=2)
    np.testing.assert_allclose(distances, expected, atol=1e-9 * distances.max())
    assert list(m.qc.columns[:2]) == ["subject", "mesh"] and len(m.qc) == 8


def test_significant_maps_follow_the_corrected_group_tests(manifest):
    table = load_manifest(manifest)
    result = run_study(table, maps="significant", **STUDY)
    results = result.results
    rejected = results[results.permutation_p_holm < 0.05]
    assert len(rejected) > 0
    assert set(result.maps) == set(zip(rejected.side, rejected.bone, strict=True))
    null = make_carpal_cohort(4, 4, 302, bones=["tpm"], random_state=1, shape_effect=0.0,
                              size_effect=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CorrespondenceWarning)  # QC goes to the notes
        quiet = run_study(null, maps="significant", **STUDY)
    if (quiet.results.permutation_p_holm < 0.05).any():
        pytest.skip("the null cohort rejected by chance")
    assert quiet.maps == {}
    assert any("none was mapped" in note for note in quiet.notes)


def test_bad_map_choices_are_refused_before_the_spectra(manifest):
    table = load_manifest(manifest)
    with pytest.raises(ValueError, match=r"maps: bone-side\(s\) cap:R not in the table "
                                         r"\(BONE:SIDE of the meshes: tpm:L, tpm:R\)"):
        run_study(table, maps="cap:R", **STUDY)
    with pytest.raises(ValueError, match="'all', 'significant' or BONE:SIDE"):
        check_maps("cap")
    with pytest.raises(ValueError, match="sequence of \\(side, bone\\) pairs"):
        check_maps([("R", "cap", "x")])
    assert check_maps("cap:R, lun:L") == (("R", "cap"), ("L", "lun"))
    assert check_maps([("R", "cap")]) == (("R", "cap"),) and check_maps(None) is None
    code = main(["study", "x.csv", "--maps", "cap"])
    assert code == 2


def test_report_without_plotly_keeps_the_figures_and_says_how_to_get_the_view(
        api, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "plotly", None)  # import plotly -> ImportError
    monkeypatch.setitem(sys.modules, "plotly.graph_objects", None)
    monkeypatch.setitem(sys.modules, "plotly.io", None)
    write_report(api, tmp_path / "r")
    html = (tmp_path / "r" / "report.html").read_text()
    assert 'id="maps-3d"' not in html and "pip install plotly" in html
    assert 'id="fig-map_right_tpm"' in html


def test_overwriting_without_maps_removes_the_old_map_files(api, tmp_path):
    first = write_report(api, tmp_path / "r", figures=False)
    assert (tmp_path / "r" / "maps" / "right_tpm.vtp").is_file()
    assert "maps/right_tpm.vtp" in first
    plain = run_study(load_manifest_of(api), **STUDY)
    write_report(plain, tmp_path / "r", figures=False, overwrite=True)
    assert not list((tmp_path / "r" / "maps").glob("*"))


def load_manifest_of(result) -> pd.DataFrame:
    meta = result.meta.copy()
    meta["mesh"] = meta["path"]
    return meta


def test_describe_template_prints_the_correspondence_checks(manifest, tmp_path, capsys):
    table = load_manifest(manifest)
    template, mesh = table.path.iloc[0], table.path.iloc[2]
    code, out, err = run(["describe", mesh, "--n-eigs", "6", "--resolution", "3",
                          "--template", template], capsys)
    assert code == 0, err
    for check in ("residual", "ambiguity", "orientation", "coverage", "pose: frame"):
        assert check in out
    assert "correspondence QC of" in out and "(302 template vertices)" in out


def test_help_documents_the_map_options(capsys):
    for command, option in (("study", "--maps"), ("demo", "--maps"),
                            ("describe", "--template")):
        code, out, _ = run([command, "--help"], capsys)
        assert code == 0 and option in out, (command, option)


def test_pooled_sides_map_the_mirrored_left_bones_with_the_right_ones(manifest):
    table = load_manifest(manifest)
    subjects = sorted(table["subject"].unique())
    # subjects 1, 3, 5, 7 scanned on the left only, the others on both sides
    table = table[~((table.side == "R") & table.subject.isin(subjects[::2]))]
    result = run_study(table, sides="pooled", maps="tpm:R", **STUDY)
    assert set(result.maps) == {("pooled", "tpm")}
    m = result.maps[("pooled", "tpm")]
    assert sorted(m.subjects.tolist()) == subjects
    names = dict(zip(m.subjects, m.qc["mesh"].astype(str), strict=True))
    for i, subject in enumerate(subjects):
        expected = (f"{subject}_tpm_L.vtk (mirrored)" if i % 2 == 0
                    else f"{subject}_tpm_R.vtk")
        assert names[subject].endswith(expected), (subject, names[subject])
    assert m.qc["orientation_ok"].all()  # unmirrored, a left bone fails this check


def test_a_skipped_mesh_leaves_the_maps_aligned_with_their_subjects(manifest, tmp_path):
    table = load_manifest(manifest)
    broken = tmp_path / "broken.vtk"
    broken.write_text("# vtk DataFile Version 3.0\nnot a mesh\n")
    first = table.index[(table.side == "R")][0]
    table.loc[first, "mesh"] = str(broken)
    table.loc[first, "path"] = str(broken)
    result = run_study(table, maps="tpm:R", on_error="skip", **STUDY)
    assert len(result.skipped) == 1
    m = result.maps[("R", "tpm")]
    assert m.n_subjects == 7 and table.loc[first, "subject"] not in m.subjects.tolist()
    for subject, mesh in zip(m.subjects, m.qc["mesh"].astype(str), strict=True):
        assert f"{subject}_tpm_R.vtk" in mesh


def test_failed_checks_in_one_group_only_are_reported_as_such():
    # 5 + 5 trapezia whose sexes differ so much that every man is mapped half-turned
    table = make_carpal_cohort(5, 5, 502, bones=["tpm"], random_state=0, shape_effect=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_study(table, maps="tpm:R", **{**STUDY, "n_permutations": 19})
    m = result.maps[("R", "tpm")]
    turned = m.qc.pose_deviation.to_numpy() > 90
    assert turned.tolist() == (m.groups == "M").tolist()
    split = [n for n in result.notes if "fall mostly in one group" in n]
    assert split == [
        "maps: tpm:R: the failed correspondence checks fall mostly in one group (M 5 of 5, "
        "F 0 of 5 fail: pose): the map may show how the bones were mapped rather than how "
        "they differ (poses turned or ambiguous in one group only); see maps/*_qc.csv"]


def test_group_split_needs_a_difference_in_the_failure_rates():
    qc = pd.DataFrame({"mesh": list("abcdef"), "residual": [0.01] * 6,
                       "ambiguity": [0.5] * 6, "orientation_ok": [True] * 6,
                       "coverage": [1.0] * 6, "pose_deviation": [1, 2, 170, 3, 175, 4.0],
                       "relative_scale": [1.0] * 6})
    m = _FailedChecks(qc, np.array(["F", "F", "M", "F", "M", "M"]))
    assert group_split(m) == "M 2 of 3, F 0 of 3 fail: pose"
    qc.loc[1, "pose_deviation"] = 178.0  # one F fails too: rates 2/3 against 1/3
    assert group_split(m) == ""
    qc.loc[[1, 4], "pose_deviation"] = 1.0  # one failure is not a split
    assert group_split(m) == ""


class _FailedChecks:
    """The parts of a BoneSideMap that group_split reads."""

    def __init__(self, qc, groups):
        self.qc, self.groups, self.classes = qc, groups, np.unique(groups)

    def qc_failed(self):
        return qc_failures(self.qc)


#: Where the scanner put the bones (mm): the map must lie there, not near the origin.
SCANNER = np.array([40.0, 25.0, 30.0])


def _scanned(n_female, n_male):
    """Right trapezia in the scanner's frame, and the position of the (clean) medoid."""
    table = make_carpal_cohort(n_female, n_male, 302, bones=["tpm"], random_state=1,
                               shape_effect=0.15)
    table = table[table.side == "R"].reset_index(drop=True)
    table["mesh"] = [m.with_vertices(m.vertices + SCANNER) for m in table["mesh"]]
    return table


def _in_metres(table, row):
    """``table`` with the mesh of ``row`` exported in metres."""
    table = table.copy()
    mesh = table.at[row, "mesh"]
    table.at[row, "mesh"] = mesh.with_vertices(mesh.vertices * 1e-3)
    return table


def _overlap(a, b) -> float:
    """The volume of the intersection of the bounding boxes of a and b over that of a."""
    low, high = np.maximum(a.min(0), b.min(0)), np.minimum(a.max(0), b.max(0))
    return float(np.prod(np.clip(high - low, 0, None)) / np.prod(np.ptp(a, axis=0)))


def test_a_mesh_in_metres_is_left_out_of_the_map_named_and_listed():
    table = _scanned(4, 4)
    row = 3  # 90004, the medoid of the clean cohort: in metres, it was the template
    subject = table.at[row, "subject"]
    metres = _in_metres(table, row)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CorrespondenceWarning)  # the QC goes to the notes
        result = run_study(metres, maps="tpm:R", **STUDY)
    m = result.maps[("R", "tpm")]
    assert m.n_subjects == 7 and subject not in m.subjects.tolist()
    assert f"medoid: subject {subject}" not in m.template and "mean shape of 7" in m.template
    # the map of the cohort with that mesh removed beforehand
    clean = run_study(table.drop(index=row), maps="tpm:R", **STUDY).maps[("R", "tpm")]
    np.testing.assert_allclose(m.effect, clean.effect, rtol=0, atol=1e-10)
    np.testing.assert_allclose(m.vertices, clean.vertices, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(m.pvalue_corrected, clean.pvalue_corrected)
    # the mean bone lies where the millimetre meshes are
    scans = np.concatenate([mesh.vertices for mesh in table["mesh"].drop(index=row)])
    assert _overlap(m.vertices, scans) > 0.9
    # named in a note with its size and the fix; listed as left out
    note, = [n for n in result.notes if "left out of the map" in n]
    (size,) = m.left_out["relative_size"]  # against the median of all 8: about 1e-3
    assert m.left_out["subject"].tolist() == [subject] and size == pytest.approx(1e-3, rel=0.1)
    assert f"row {row} (subject {subject}): {size:.3g} times the median length" in note
    assert "mesh.with_vertices(mesh.vertices * 1000)" in note and "other 7" in note
    written = qc_table(m)
    assert len(written) == 8 and written["status"].tolist() == ["mapped"] * 7 + ["left out"]
    assert written["subject"].iloc[-1] == subject
    assert "mesh.vertices * 1000" in written["reason"].iloc[-1]
    assert np.all(np.abs(np.log(written["relative_size"].iloc[:7])) < np.log(1.5))
    # the group tests keep every mesh
    plain = run_study(metres, **STUDY)
    np.testing.assert_array_equal(result.results["permutation_p"],
                                  plain.results["permutation_p"])


def test_a_bone_side_whose_group_falls_below_two_without_the_odd_mesh_is_not_mapped():
    metres = _in_metres(_scanned(2, 4), 0)  # F: 2 subjects, one of them in metres
    result = run_study(metres, maps="tpm:R", **STUDY)
    assert result.maps == {}
    assert result.results["permutation_p"].notna().all()  # the group test ran
    note, = [n for n in result.notes if "not mapped" in n]
    assert note.startswith("maps: tpm:R not mapped: 1 of its 6 meshes is of another size")
    assert "mesh.vertices * 1000" in note
    assert "without it: group F with fewer than 2 subjects (group sizes F: 1, M: 4)" in note
