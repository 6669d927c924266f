"""The population study: run_study tables, determinism, calibration, the grid's single solve,
the report files and the figures."""

from __future__ import annotations

import base64
import io
import pickle
import re
import sys

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from sklearn.utils.estimator_checks import parametrize_with_checks
from statsmodels.stats.multitest import multipletests

import sklearn_gsgw.spectrum as spectrum_module
import sklearn_gsgw.spectrum.job as spectrum_job
from sklearn_gsgw._params import InvalidParameterError
from sklearn_gsgw.datasets import make_carpal_cohort, make_sphere
from sklearn_gsgw.descriptors import GSGWTransformer
from sklearn_gsgw.spectrum import LBOSpectrum
from sklearn_gsgw.stats import RankCappedPCA
from sklearn_gsgw.study import (
    BONE_NAMES,
    DESCRIPTORS,
    make_figures,
    run_study,
    sensitivity_grid,
    write_report,
)
from tests.helpers.study_reference import study_manova_pvalue
from tests.helpers.tables import read_csv_exact

SMALL = dict(n_female=4, n_male=4, n_vertices=302, bones=["cap", "ham", "lun"])
# n_components=10 as asked for: these tests check the cap at n - g (auto's smaller size
# is tested in test_study_small_n.py)
SMALL_RUN = dict(n_permutations=99, resolution=15, sensitivity_resolutions=(5, 10, 15),
                 sensitivity_n_eigs=(11, 21, 31), n_components=10)


@pytest.fixture(scope="module")
def small_table():
    return make_carpal_cohort(**SMALL)


@pytest.fixture(scope="module")
def small_result(small_table):
    return run_study(small_table, **SMALL_RUN)


class SolveCounter:
    """Counts the meshes that reach the eigensolver (monkeypatched in the spectrum module)."""

    def __init__(self, monkeypatch):
        self.calls = 0
        original = spectrum_job.solve_eigenpairs

        def counting(*args, **kwargs):
            self.calls += 1
            return original(*args, **kwargs)

        monkeypatch.setattr(spectrum_job, "solve_eigenpairs", counting)


# --------------------------------------------------------------------------- tables


def test_result_tables_have_the_papers_layout(small_result):
    r = small_result
    assert r.sides == ["R", "L"]
    for side in r.sides:
        table = r.tables[side]
        assert list(table.index) == ["Capitate", "Hamate", "Lunate"]
        assert list(table.columns.get_level_values(0).unique()) == [
            "GSGW", "GPS", "GSGW (unit area)", "GSGW (normalized weighting)"]
        assert set(table.columns.get_level_values(1)) == {"MANOVA p", "permutation p"}
        assert table.notna().all().all()
    # every MANOVA p is statsmodels' on the row's own descriptor matrix after its PCA
    expected = [study_manova_pvalue(r, row) for _, row in r.results.iterrows()]
    np.testing.assert_allclose(r.results["manova_p"], expected, rtol=1e-9)
    # the wide tables are a view of the long results table
    row = r.results.query("side == 'L' and bone == 'ham' and descriptor == 'gps'").iloc[0]
    assert r.tables["L"].loc["Hamate", ("GPS", "MANOVA p")] == row["manova_p"]
    assert r.tables["L"].loc["Hamate", ("GPS", "permutation p")] == row["permutation_p"]
    # a permutation p is (1 + k) / (1 + B) over B = 99 random relabelings, or k / 70 when the
    # C(8, 4) = 70 distinct relabelings of two groups of 4 are enumerated (an exact test)
    p = r.results["permutation_p"].to_numpy()
    monte_carlo, exact = p * 100 - 1, p * 70
    assert (np.isclose(monte_carlo, np.round(monte_carlo), atol=1e-9).all()
            or np.isclose(exact, np.round(exact), atol=1e-9).all())
    assert len(r.results) == 2 * 3 * 4
    # 8 subjects in 2 groups: PCA capped at n - g = 6, with a note
    assert (r.results["n_components"] == 6).all()
    assert r.results["note"].str.contains("capped at 6").all()
    assert r.parameters["n_components"] == 10


def test_corrected_pvalues_follow_holm_and_bh_over_the_bones_of_a_side(small_result):
    r = small_result
    part = r.results.query("side == 'R' and descriptor == 'gsgw'")
    for test in ("manova_p", "permutation_p"):
        for method in ("holm", "fdr_bh"):
            expected = multipletests(part[test].to_numpy(), method=method)[1]
            np.testing.assert_allclose(part[f"{test}_{method}"], expected, rtol=1e-12)
            assert (part[f"{test}_{method}"] >= part[test] - 1e-15).all()
    corrected = r.corrected["R"]
    assert corrected.loc["Lunate", ("GSGW", "MANOVA p", "Holm")] == \
        part.loc[part["bone"] == "lun", "manova_p_holm"].iloc[0]


def test_two_runs_give_identical_numbers(small_table, small_result):
    again = run_study(small_table.sample(frac=1.0, random_state=3), **SMALL_RUN)
    pd.testing.assert_frame_equal(again.results, small_result.results, check_exact=True)
    pd.testing.assert_frame_equal(again.sensitivity, small_result.sensitivity, check_exact=True)
    for side in small_result.sides:
        pd.testing.assert_frame_equal(again.tables[side], small_result.tables[side],
                                      check_exact=True)


def test_a_bones_pvalues_do_not_depend_on_the_other_bones(small_table, small_result):
    hamate_only = small_table[small_table["bone"] == "ham"]
    alone = run_study(hamate_only, **SMALL_RUN).results
    together = small_result.results.query("bone == 'ham'").reset_index(drop=True)
    pd.testing.assert_frame_equal(alone[["side", "descriptor", "manova_p", "permutation_p"]],
                                  together[["side", "descriptor", "manova_p", "permutation_p"]],
                                  check_exact=True)


def test_each_bone_side_has_its_own_documented_permutation_stream(small_result):
    from sklearn_gsgw.stats import GroupShapeTest
    from sklearn_gsgw.study.group_tests import bone_side_seed as _bone_side_seed

    r = small_result
    entropy = np.random.SeedSequence(0).entropy
    seeds = {(side, bone): _bone_side_seed(entropy, side, bone)
             for side in "RL" for bone in ("cap", "ham", "lun")}
    assert len(set(seeds.values())) == 6
    rows = r.meta.query("side == 'L' and bone == 'lun'").sort_values("subject").index
    Z = RankCappedPCA(n_components=6).fit_transform(r.features["gps"][rows])
    test = GroupShapeTest(n_permutations=99, random_state=seeds["L", "lun"])
    test.fit(Z, r.meta.loc[rows, "sex"])
    row = r.results.query("side == 'L' and bone == 'lun' and descriptor == 'gps'").iloc[0]
    assert row["permutation_p"] == test.permutation_pvalue_
    assert row["manova_p"] == pytest.approx(test.pvalue_, rel=1e-12)


@pytest.mark.filterwarnings("ignore::UserWarning")  # mixed vertex densities across bones
def test_features_come_from_the_one_spectrum_per_mesh(small_table, small_result):
    r = small_result
    assert len(r.spectra) == len(small_table)
    assert all(s.n_eigs == 31 for s in r.spectra)
    assert r.features["gsgw"].shape == (len(small_table), 135)  # p(15) = 16 * 17 / 2 - 1
    expected = GSGWTransformer(resolution=15, n_eigs=31).fit_transform(r.spectra[:3])
    np.testing.assert_allclose(r.features["gsgw"][:3], expected, rtol=1e-12)
    assert r.meta.columns.tolist() == [c for c in small_table.columns if c != "mesh"]


def test_the_study_keeps_summaries_and_one_full_example(small_table, small_result):
    r = small_result
    assert all(isinstance(s, spectrum_module.SpectrumSummary) for s in r.spectra)
    row = r.meta.query("side == 'R' and bone == 'ham'").sort_values("subject").index[0]
    assert r.example_row == row
    example = r.example_spectrum
    assert isinstance(example, spectrum_module.Spectrum) and example.mesh is not None
    np.testing.assert_allclose(example.eigenvalues, r.spectra[row].eigenvalues, rtol=1e-12)
    # the unit-area column, computed from the summaries, is that of the rescaled spectrum
    expected = GSGWTransformer(resolution=15).fit_transform([example.unit_area()])
    np.testing.assert_allclose(r.features["gsgw_unit_area"][row], expected[0], rtol=1e-10)
    with_sihks = run_study(small_table, **{**SMALL_RUN, "descriptors": ("gsgw", "sihks"),
                                           "sensitivity": None})
    assert all(isinstance(s, spectrum_module.Spectrum) for s in with_sihks.spectra)
    assert with_sihks.example_row == 0 and with_sihks.example_spectrum is with_sihks.spectra[0]


def test_the_study_and_its_grid_solve_each_mesh_once(small_table, monkeypatch):
    cache = getattr(spectrum_module, "spectrum_cache", None)  # an in-process spectrum cache
    if cache is not None:  # off, so that the module's earlier studies do not hide solves
        monkeypatch.setattr(cache, "max_bytes", 0)
    counter = SolveCounter(monkeypatch)
    result = run_study(small_table, **SMALL_RUN)
    # each mesh once, streamed to its summary, and the example mesh once more in full
    assert counter.calls == len(small_table) + 1
    # the grid alone, on the study's summaries (no meshes, no eigenvectors), needs no solve
    rows = result.meta.query("side == 'R' and bone == 'ham'").index
    bare = [result.spectra[i] for i in rows]
    counter.calls = 0
    table, cv, sizes = sensitivity_grid(bare, result.meta.loc[rows, "sex"],
                                        resolutions=(5, 15), n_eigs=(11, 31))
    assert counter.calls == 0
    assert table.shape == (2, 2) and len(cv["params"]) == 4
    assert (sizes <= 6).all().all()  # n - g = 8 - 2
    pd.testing.assert_frame_equal(table, result.sensitivity.loc[[5, 15], [11, 31]],
                                  check_names=False)


def test_sensitivity_grid_equals_the_direct_test(small_result):
    from sklearn.decomposition import PCA

    from sklearn_gsgw.stats import GroupShapeTest

    r = small_result
    rows = r.meta.query("side == 'R' and bone == 'ham'").sort_values("subject").index
    spectra = [r.spectra[i].truncate(21) for i in rows]
    X = GSGWTransformer(resolution=10, n_eigs=21).fit_transform(spectra)
    Z = PCA(n_components=6, svd_solver="full", whiten=True).fit_transform(X)
    direct = GroupShapeTest(n_permutations=1).fit(Z, r.meta.loc[rows, "sex"]).pvalue_
    assert r.sensitivity.loc[10, 21] == pytest.approx(direct, rel=1e-9)


def test_unit_area_spectrum_equals_a_solve_on_the_rescaled_mesh_and_removes_size():
    mesh = make_sphere(402, radius=3.0)
    spectrum = LBOSpectrum(n_eigs=12).fit_transform([mesh])[0]
    unit = spectrum.unit_area()
    scaled = mesh.with_vertices(mesh.vertices / np.sqrt(spectrum.total_area))
    solved = LBOSpectrum(n_eigs=12).fit_transform([scaled])[0]
    assert unit.total_area == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(unit.eigenvalues[1:], solved.eigenvalues[1:], rtol=1e-8)
    np.testing.assert_allclose(unit.vertex_areas, solved.vertex_areas, rtol=1e-10)
    gram = unit.eigenvectors.T @ (unit.vertex_areas[:, None] * unit.eigenvectors)
    np.testing.assert_allclose(gram, np.eye(12), atol=1e-8)
    # size is gone: the unit-area GSGW of a sphere does not depend on its radius
    small = LBOSpectrum(n_eigs=12).fit_transform([make_sphere(402, radius=0.5)])[0]
    gsgw = GSGWTransformer(resolution=5)
    np.testing.assert_allclose(gsgw.fit_transform([small.unit_area()]),
                               gsgw.fit_transform([unit]), rtol=1e-8)
    assert spectrum.eigenvalues.flags.writeable is False  # input untouched, still read-only


# --------------------------------------------------------------------------- statistics


def test_rank_capped_pca_whitens_and_drops_round_off_directions():
    rng = np.random.default_rng(0)
    basis = rng.standard_normal((4, 30)) * np.array([[1.0], [1e-3], [1e-6], [1e-9]])
    X = rng.standard_normal((20, 4)) @ basis  # rank 4, singular values over 9 decades
    pca = RankCappedPCA(n_components=10).fit(X)
    assert pca.rank_ == 4 and pca.n_components_ == 4
    Z = pca.transform(X)
    # the whitened scores of a direction 1e-9 times the largest carry the projection's
    # round-off amplified by the condition number, eps * s_max / s_min = 2e-7 here (seen:
    # 1.5e-8 on an AMD EPYC with OpenBLAS's Haswell kernels, below 1e-8 on an Intel Xeon)
    s = pca.singular_values_
    np.testing.assert_allclose(np.cov(Z, rowvar=False), np.eye(4),
                               atol=10 * np.finfo(float).eps * s[0] / s[-1])
    # same subspace as scikit-learn's PCA: the projections agree up to the whitening
    from sklearn.decomposition import PCA

    reference = PCA(n_components=4, svd_solver="full", whiten=True).fit_transform(X)
    np.testing.assert_allclose(np.abs(Z), np.abs(reference), rtol=1e-6, atol=1e-8)


@parametrize_with_checks([RankCappedPCA(n_components=2)])
def test_rank_capped_pca_follows_sklearn_conventions(estimator, check):
    check(estimator)


def test_rank_capped_pca_validates_in_fit_and_names_its_outputs():
    X = np.random.default_rng(0).standard_normal((12, 5))
    with pytest.raises(InvalidParameterError):
        RankCappedPCA(n_components=0).fit(X)
    with pytest.raises(ValueError, match="NaN"):
        RankCappedPCA().fit(np.where(np.arange(X.size).reshape(X.shape) == 7, np.nan, X))
    pca = RankCappedPCA(n_components=3).fit(X)
    assert list(pca.get_feature_names_out()) == [f"rankcappedpca{i}" for i in range(3)]
    with pytest.raises(ValueError, match="features"):
        pca.transform(X[:, :4])
    restored = pickle.loads(pickle.dumps(pca))
    np.testing.assert_array_equal(restored.transform(X), pca.transform(X))


def test_badly_scaled_components_keep_the_manova_exact():
    """statsmodels misjudges the rank of PCA scores spanning many decades; whitening fixes it."""
    from scipy import stats

    from sklearn_gsgw.stats import GroupShapeTest

    rng = np.random.default_rng(1)
    y = np.repeat(["F", "M"], 10)
    X = rng.standard_normal((20, 18)) * np.logspace(0, -13, 18)
    Z = RankCappedPCA(n_components=18).fit_transform(X)
    test = GroupShapeTest(n_permutations=1).fit(Z, y)
    wilks = test.statistic_
    exact = stats.f.sf((1 - wilks) / wilks * 1 / 18, 18, 1)  # two groups: exact F(p, n-p-1)
    assert test.manova_.loc["Wilks' lambda", "Num DF"] == 18
    assert test.pvalue_ == pytest.approx(exact, rel=1e-6)


@pytest.mark.slow
def test_default_sex_effects_are_found_by_the_seed_gsgw():
    table = make_carpal_cohort(n_vertices=502)
    result = run_study(table, descriptors=("gsgw",), n_permutations=99, sensitivity=None)
    p = result.results["manova_p"]
    assert len(p) == 18
    assert (p < 0.05).mean() > 0.5, result.results[["side", "bone", "manova_p"]]
    assert (result.results["permutation_p"] < 0.05).mean() > 0.5


def test_zero_effects_spread_the_pvalues_over_the_unit_interval():
    table = make_carpal_cohort(n_female=6, n_male=6, n_vertices=302, size_effect=0.0,
                               shape_effect=0.0, random_state=1)
    result = run_study(table, descriptors=("gsgw", "gps"), n_permutations=99, n_components=10,
                       sensitivity=None)  # n - g - p + 1 = 1, as the paper's PCA(18) with n = 20
    for column in ("manova_p", "permutation_p"):
        p = result.results[column].to_numpy()
        assert len(p) == 36
        assert (p < 0.05).mean() <= 0.25, p
        assert (p > 0.2).mean() >= 0.4, p
        assert p.max() > 0.5


# --------------------------------------------------------------------------- input errors


def test_bad_tables_and_parameters_raise_clear_errors(small_table):
    with pytest.raises(ValueError, match="missing the column"):
        run_study(small_table.drop(columns=["sex"]))
    with pytest.raises(ValueError, match="unknown descriptor"):
        run_study(small_table, descriptors=("gsgw", "nope"))
    with pytest.raises(ValueError, match="n_permutations"):
        run_study(small_table, n_permutations=0)
    with pytest.raises(ValueError, match="DataFrame"):
        run_study(small_table.to_dict())
    one_group = small_table.assign(sex="F")
    with pytest.raises(ValueError, match="no bone-side can be tested: .*one group only"):
        run_study(one_group, sensitivity=None)


def test_groups_too_small_get_a_row_with_a_note_instead_of_pvalues(small_table):
    # the lunate keeps one male: a group of one subject cannot be tested
    drop = (small_table["bone"] == "lun") & (small_table["sex"] == "M") & (
        small_table["subject"] != small_table.loc[small_table["sex"] == "M", "subject"].min())
    table = small_table[~drop]
    result = run_study(table, descriptors=("gps",), n_permutations=19, sensitivity=None)
    for side in ("R", "L"):
        assert list(result.tables[side].index) == ["Capitate", "Hamate", "Lunate"]
        assert result.tables[side].loc["Lunate"].isna().all()
        assert result.tables[side].loc["Hamate"].notna().all()
    lunate = result.results.query("bone == 'lun'")
    assert len(lunate) == 2
    assert lunate[["manova_p", "permutation_p", "manova_p_holm"]].isna().all().all()
    assert lunate["n_samples"].tolist() == [5, 5] and lunate["group_sizes"].eq("F:4;M:1").all()
    assert all("fewer than 2 subjects" in note and "M: 1" in note for note in lunate["note"])
    assert any("Right wrist, Lunate: not tested" in note for note in result.notes)
    # the corrections of each side are over the two tested bones only
    tested = result.results.query("side == 'R' and bone != 'lun'")
    np.testing.assert_allclose(tested["manova_p_holm"],
                               multipletests(tested["manova_p"], method="holm")[1])


# --------------------------------------------------------------------------- report


def test_report_files_and_self_contained_html(small_result, tmp_path):
    files = write_report(small_result, tmp_path / "out")
    names = {"report.md", "report.html", "results.csv", "table_right.csv", "table_left.csv",
             "corrected_right.csv", "corrected_left.csv", "sensitivity.csv", "parameters.json"}
    figures = {f"figures/{n}.png" for n in
               ("gsgw_codes", "kernel_bank", "sensitivity", "eigenfunctions", "group_scores")}
    assert names | figures <= set(files)
    for path in files.values():
        assert path.is_file() and path.stat().st_size > 0
    html = files["report.html"].read_text()
    images = re.findall(r'<figure id="fig-(\w+)"><img alt="\w+" '
                        r'src="data:image/(webp|png);base64,([^"]+)"', html)
    assert [name for name, _, _ in images] == ["gsgw_codes", "kernel_bank", "sensitivity",
                                                "eigenfunctions", "group_scores"]
    for name, kind, data in images:
        # each embedded picture is its figure file, smaller, within 3 of 255 per channel
        png = files[f"figures/{name}.png"].read_bytes()
        embedded = base64.b64decode(data)
        assert kind == "webp" and len(embedded) < len(png)
        original = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
        shown = np.asarray(Image.open(io.BytesIO(embedded)).convert("RGB"), dtype=float)
        assert shown.shape == original.shape
        assert np.abs(shown - original).mean() <= 3.0
    assert "Right wrist" in html and "Left wrist" in html
    # 2 sides x (group tests, details, corrected), and the sensitivity grid
    assert html.count("<table>") == 7
    assert not re.search(r'(src|href)="(https?:|//)', html)
    assert small_result.parameters["version"] in html and "Random seed 0" in html
    # green marks the p-values at most 0.05 after Holm's correction, and nothing else
    part = small_result.results.query("side == 'R'")
    significant = int((part[["manova_p_holm", "permutation_p_holm"]] <= 0.05).to_numpy().sum())
    first_table = html[html.index("<table>"):html.index("</table>")]
    assert first_table.count('<td class="significant">') == significant
    assert "class=\"large\"" not in html
    markdown = files["report.md"].read_text()
    assert "## Right wrist" in markdown and "## Left wrist" in markdown
    assert "| Bone | n | permutations | smallest p | GSGW MANOVA p | GSGW perm. p | GSGW η²p |" \
        in markdown
    assert "| Hamate | F 4, M 4 | exact, 70 | 0.0286 |" in markdown
    # the CSV keeps full precision
    back = read_csv_exact(files["results.csv"])
    np.testing.assert_array_equal(back["manova_p"], small_result.results["manova_p"])


def test_methods_paragraph_records_every_parameter(small_result):
    from dataclasses import replace

    from sklearn_gsgw.study import methods_text

    parameters = small_result.parameters
    text = methods_text(small_result)
    for key in parameters["descriptors"]:
        assert DESCRIPTORS[key] in text
    assert (f"over R in {parameters['sensitivity_resolutions']} and number of eigenvalues in "
            f"{parameters['sensitivity_n_eigs']}") in text
    # every scalar parameter is printed from the run's values, not from fixed text
    for key, value in parameters.items():
        if isinstance(value, (list, type(None))):
            continue
        sentinel = 987654 if isinstance(value, int) else "zq-sentinel"
        changed = replace(small_result, parameters={**parameters, key: sentinel})
        assert str(sentinel) in methods_text(changed), key


def test_gsgw_code_figure_shows_the_tested_features(small_result):
    (pair_title, pair), (same_title, same) = small_result.figure_data.gsgw_codes
    meta = small_result.meta
    assert pair_title == "Two bones of different type"
    assert [label.split(",")[0] for label in pair] == ["Capitate", "Lunate"]
    assert same_title == "Bones of the same type (Capitate)" and len(same) == 3
    capitates = meta.index[(meta["side"] == "R") & (meta["bone"] == "cap")]
    rows = capitates[[0, 4, 7]]  # the first, middle and last of the 8 subjects
    assert list(same) == [f"Capitate, subject {meta.at[i, 'subject']} (R, sex "
                          f"{meta.at[i, 'sex']})" for i in rows]
    # the normalized weighting: a capitate and a lunate exported at different resolutions
    # are compared by their shapes (the seed weighting scales as (area / vertices)^2)
    np.testing.assert_array_equal(np.stack(list(same.values())),
                                  small_result.features["gsgw_normalized"][rows])
    figure = make_figures(small_result)["gsgw_codes"]
    # two types, then one type; the codes on the left, their differences on the right
    assert [len(ax.get_lines()) for ax in figure.axes] == [2, 2, 3, 3]
    relative = figure.axes[3].get_lines()[2].get_ydata()
    codes = np.stack(list(same.values()))
    np.testing.assert_allclose(relative, 100 * (codes[2] / codes[0] - 1), rtol=1e-12)


def test_gsgw_codes_are_computed_by_the_study_when_gsgw_is_not_tested(small_table):
    result = run_study(small_table, descriptors=("gps",), **SMALL_RUN)
    _, same = result.figure_data.gsgw_codes[1]
    meta = result.meta
    capitates = np.flatnonzero((meta["side"] == "R") & (meta["bone"] == "cap"))
    rows = capitates[[0, 4, 7]]
    expected = GSGWTransformer(resolution=SMALL_RUN["resolution"], n_eigs=31,
                               weighting="normalized").fit_transform(
        [result.spectra[i].truncate(31) for i in rows])
    np.testing.assert_array_equal(np.stack(list(same.values())), expected)


def test_drawing_the_figures_computes_no_descriptor_and_no_pca(small_result, monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("the report computed what the study should have")

    for cls in (GSGWTransformer, RankCappedPCA):
        monkeypatch.setattr(cls, "fit_transform", forbidden)
        monkeypatch.setattr(cls, "fit", forbidden)
    assert {"gsgw_codes", "group_scores"} <= set(make_figures(small_result))


def test_group_score_figure_shows_each_tested_bone_side_by_group(small_result):
    """One panel per tested bone-side: its GSGW rows on the two leading whitened principal
    components (the PCA before its MANOVA), a colour per group, the test's p in the title."""
    from sklearn_gsgw.stats import RankCappedPCA
    from sklearn_gsgw.study.report import format_pvalue

    result = small_result
    tested = result.results.query("descriptor == 'gsgw'").dropna(subset="permutation_p")
    figure = make_figures(result)["group_scores"]
    panels = [ax for ax in figure.axes if ax.collections]
    assert len(panels) == len(tested) > 0
    for ax, row in zip(panels, tested.itertuples(), strict=True):
        assert f"permutation p = {format_pvalue(row.permutation_p)}" in ax.get_title()
        rows = np.flatnonzero((result.meta["side"] == row.side).to_numpy()
                              & (result.meta["bone"] == row.bone).to_numpy())
        expected = RankCappedPCA(n_components=2).fit_transform(result.features["gsgw"][rows])
        sex = result.meta["sex"].to_numpy()[rows]
        for group, points in zip(("F", "M"), ax.collections, strict=True):
            np.testing.assert_allclose(points.get_offsets(), expected[sex == group])
    # untested bone-sides have no panel
    no_lunate = result.results.assign(permutation_p=np.where(
        result.results["bone"] == "lun", np.nan, result.results["permutation_p"]))
    from dataclasses import replace

    fewer = make_figures(replace(result, results=no_lunate))["group_scores"]
    titles = [ax.get_title() for ax in fewer.axes if ax.collections]
    assert len(titles) == len(tested) - (tested["bone"] == "lun").sum() < len(tested)
    assert not any("Lunate" in t for t in titles)


def _with_pvalues(result, bone, side, values, **flags):
    """``result`` with the MANOVA p of GSGW and GPS of one bone-side set to ``values``,
    their cells untagged but for ``flags`` (columns of ``results`` by descriptor)."""
    from dataclasses import replace

    results = result.results.copy()
    for descriptor, p in zip(("gsgw", "gps"), values, strict=True):
        at = ((results["side"] == side) & (results["bone"] == bone)
              & (results["descriptor"] == descriptor))
        results.loc[at, ["manova_p", "few_df", "dispersion_note"]] = [p, False, ""]
        for column, value in flags.get(descriptor, {}).items():
            results.loc[at, column] = value
    return replace(result, results=results)


@pytest.mark.parametrize(("values", "flags", "bold"), [
    ((0.01, 0.2), {}, "gsgw"),        # the smaller p, at most alpha, wins
    ((0.2, 0.004), {}, "gps"),
    ((1.0, 1.0), {}, None),           # p = 1 is never "better"
    ((0.001, 0.001), {}, None),       # a tie beats nothing
    ((0.06, 0.2), {}, None),          # neither reaches alpha
    ((0.01, 0.2), {"gsgw": {"units_flag": True}}, None),   # a flagged column is not compared
    ((0.2, 0.01), {"gsgw": {"units_flag": True}}, None),
    ((0.01, 0.2), {"gps": {"resolution_flag": True}}, None),
    # a tagged cell is not compared either: the F of 3 vs 3 with one residual df ([df]),
    # unequal dispersions of unbalanced groups ([d])
    ((0.2, 0.00633), {"gps": {"few_df": True}}, None),
    ((0.00633, 0.2), {"gps": {"few_df": True}}, None),
    ((0.01, 0.2), {"gsgw": {"dispersion_note": "the group dispersions differ"}}, None),
])
def test_bold_marks_only_a_p_at_most_alpha_that_beats_the_other_unflagged(
        small_result, values, flags, bold):
    from sklearn_gsgw.study.report_grids import group_test_grid

    grid = group_test_grid(_with_pvalues(small_result, "ham", "R", values, **flags), "R")
    row = grid.rows[grid.index.index("Hamate")]
    columns = [c for c in grid.columns]
    cells = {key: row[columns.index((label, "MANOVA p"))]
             for key, label in (("gsgw", "GSGW"), ("gps", "GPS"))}
    assert {key for key, cell in cells.items() if cell.bold} == ({bold} if bold else set())
    for key, cell in cells.items():
        assert ("u" in cell.tags) == bool(flags.get(key, {}).get("units_flag"))
    # the Markdown and HTML pages render these cells: never bold and tagged in one
    assert not [cell for row in grid.rows for cell in row if cell.bold and cell.tags]


def test_figures_are_drawn_without_pyplot(small_result):
    had_pyplot = "matplotlib.pyplot" in sys.modules
    figures = make_figures(small_result)
    assert set(figures) == {"gsgw_codes", "kernel_bank", "sensitivity", "eigenfunctions",
                            "group_scores"}
    assert len(figures["kernel_bank"].axes) == 4
    assert len(figures["eigenfunctions"].axes) == 4
    if not had_pyplot:
        assert "matplotlib.pyplot" not in sys.modules
    else:
        import matplotlib.pyplot as plt

        assert plt.get_fignums() == []


def test_bone_names_cover_the_papers_bones():
    assert list(BONE_NAMES)[:9] == ["cap", "ham", "lun", "pis", "sca", "tpm", "tpd", "trq", "mc1"]
