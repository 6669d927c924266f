"""The report on small, ragged cohorts: exact or Monte Carlo permutations and the smallest
p they can give, n per group, degrees of freedom and effect sizes in the tables, the reason
of an untested row, unit and dispersion caveats in the cells, the sensitivity bone-side and
timings that cover every stage."""

from __future__ import annotations

import re
import time
import warnings
from math import comb

import numpy as np
import pandas as pd
import pytest

from sklearn_gsgw.cli import main
from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.stats import DispersionTest, GroupShapeTest, RankCappedPCA
from sklearn_gsgw.study import run_study, write_report
from sklearn_gsgw.study.report_grids import details_grid, group_test_grid
from tests.helpers.study_reference import sensitivity_pvalues

QUICK = dict(n_permutations=999, resolution=10, n_eigs=16)


@pytest.fixture(scope="module")
def two_by_two(tmp_path_factory):
    """2 women and 2 men, three bones: every test is exact over C(4, 2) = 6 relabelings."""
    table = make_carpal_cohort(n_female=2, n_male=2, n_vertices=202, bones=["cap", "ham", "lun"])
    result = run_study(table, **QUICK, n_components=10)  # capped at n - g = 2 (auto: 1)
    out = tmp_path_factory.mktemp("two_by_two")
    files = write_report(result, out)
    return result, files


def _row(markdown: str, bone: str, table: int = 0) -> list[str]:
    """The cells of ``bone``'s row in the ``table``-th Markdown table that has it."""
    rows = [line for line in markdown.splitlines() if line.startswith(f"| {bone} |")]
    return [cell.strip() for cell in rows[table].strip("|").split("|")]


def test_two_against_two_says_exact_over_six_relabelings_and_alpha_unreachable(two_by_two):
    result, files = two_by_two
    markdown = files["report.md"].read_text(encoding="utf-8")
    html = files["report.html"].read_text(encoding="utf-8")
    results = pd.read_csv(files["results.csv"])
    # the permutation test: all 6 labelings, p in {1/3, 2/3, 1}; the floor 2/6 (the swap ties)
    assert (results["exact"] & (results["n_relabelings"] == comb(4, 2))).all()
    np.testing.assert_allclose(results["min_p"], 1 / 3, rtol=1e-12)
    assert set(np.round(results["permutation_p"] * 3, 9)) <= {1.0, 2.0, 3.0}
    # the table row of every bone: n per group, the scheme, the floor and that it is too high
    header = "| Bone | n | permutations | smallest p | GSGW MANOVA p | GSGW perm. p | GSGW η²p |"
    assert header in markdown
    for bone in ("Capitate", "Hamate", "Lunate"):
        cells = _row(markdown, bone)
        assert cells[1:4] == ["F 2, M 2", "exact, 6", "0.333: cannot reach α = 0.05"]
        # effect sizes beside the p-values, and the MANOVA's single residual df flagged
        # (its expectation without a difference: 2 / (2 + 1) with 2 components of 4 subjects)
        assert re.fullmatch(r"(0\.\d\d|1\.00) \(0\.67\)", cells[6])
        assert re.fullmatch(r"-?\d+\.\d\d", cells[7])
        assert cells[4].endswith("[df]")
        details = _row(markdown, bone, table=1)
        assert details[1] == "2" and re.fullmatch(r"\S+ \(2, 1\) \[df\]", details[3])
        assert details[4] == "not run"  # PERMDISP: in groups of two both members are equidistant
    assert "0.333: cannot reach α = 0.05" in html
    # the methods say it per test, with the counts
    methods = markdown[markdown.index("## Methods"):markdown.index("## Notes")]
    assert ("exact enumeration of all 6 distinct relabelings (p = k / 6), smallest attainable "
            "p 0.333, which cannot reach 0.05, for 6 bone-sides (groups F 2, M 2)") in methods
    assert "1000 permutations" not in markdown
    notes = markdown[markdown.index("## Notes"):]
    assert "6 of 6 tested bone-sides cannot reach p <= 0.05" in notes
    assert "fewer than 5 denominator degrees of freedom (1)" in notes
    # nothing is bold, nothing green: no p can be at most 0.05 after correction
    table = markdown[markdown.index("| Bone | n |"):markdown.index("Right wrist: details")]
    assert "**" not in table and "†" not in table.split("\n\n")[0]
    assert '<td class="significant">' not in html


def test_monte_carlo_tests_say_how_many_relabelings(two_by_two):
    table = make_carpal_cohort(n_female=8, n_male=8, n_vertices=202, bones=["ham"])
    result = run_study(table, descriptors=("gps",), n_permutations=99, sensitivity=None)
    # C(16, 8) = 12,870 labelings > 99: drawn, with the floor 1 / (99 + 1)
    assert (~result.results["exact"]).all()
    assert (result.results["n_relabelings"] == 99).all()
    np.testing.assert_allclose(result.results["min_p"], 1 / 100)
    grid = group_test_grid(result, "R")
    assert [c.text for c in grid.rows[0][:3]] == ["F 8, M 8", "Monte Carlo, 99", "0.01"]
    from sklearn_gsgw.study.report_methods import permutation_schemes

    assert permutation_schemes(result.results) == (
        "Monte Carlo with 99 random relabelings (p = (1 + k) / 100), smallest attainable p "
        "0.01, for 2 bone-sides (groups F 8, M 8)")


def test_untested_rows_carry_their_reason_in_the_table(tmp_path):
    table = make_carpal_cohort(n_female=3, n_male=2, n_vertices=202, bones=["cap", "lun"])
    lunate_men = (table["bone"] == "lun") & (table["sex"] == "M")
    table = table[~(lunate_men & (table["subject"] == table.loc[lunate_men, "subject"].max()))]
    result = run_study(table, descriptors=("gsgw", "gps"), n_permutations=199, n_eigs=16,
                       resolution=10)
    markdown = write_report(result, tmp_path, figures=False)["report.md"].read_text("utf-8")
    cells = _row(markdown, "Lunate")
    assert cells[1] == "F 3, M 1"
    assert cells[2].startswith("not tested: group M with fewer than 2 subjects")
    assert set(cells[3:]) == {"-"}
    # 3 vs 2: 10 labelings, exact, floor 1/10 (no swap of unequal groups)
    assert _row(markdown, "Capitate")[1:4] == ["F 3, M 2", "exact, 10",
                                               "0.1: cannot reach α = 0.05"]


def test_a_mesh_1000x_too_large_is_divided_flagged_in_its_cells_and_never_bold(tmp_path):
    table = make_carpal_cohort(n_female=4, n_male=4, n_vertices=202, bones=["ham"])
    table = table[table["side"] == "R"].reset_index(drop=True)
    odd = table["subject"] == "90003"
    table.loc[odd, "mesh"] = [m.with_vertices(m.vertices * 1000) for m in table.loc[odd, "mesh"]]
    result = run_study(table, descriptors=("gsgw", "gps"), n_permutations=199, n_eigs=16,
                       resolution=10, n_components=3)
    note = next(n for n in result.notes if "units?" in n)
    assert re.search(r"1 of 8 meshes is about (9\d\d|1,\d\d\d)x larger in length than the others "
                     r"\(subject 90003\): if in another unit, divide its vertices by 1000 "
                     r"\(mesh.with_vertices\(mesh.vertices / 1000\)\)", note)
    assert "* 1000" not in note
    assert "the GSGW column mostly measures the unit" in note
    gsgw = result.results.query("descriptor == 'gsgw'").iloc[0]
    assert gsgw["units_flag"] and gsgw["permutation_p"] <= 0.05  # the unit "differs"
    grid = group_test_grid(result, "R")
    cells = dict(zip(grid.columns, grid.rows[0], strict=True))
    assert "u" in cells[("GSGW", "MANOVA p")].tags and "u" in cells[("GSGW", "perm. p")].tags
    assert "u" not in cells[("GPS", "MANOVA p")].tags
    assert not any(cell.bold for cell in grid.rows[0])
    assert any(line.startswith("[u] units?") for line in grid.legend)
    markdown = write_report(result, tmp_path, figures=False)["report.md"].read_text("utf-8")
    assert "[u]" in _row(markdown, "Hamate")[4]


def _dispersed_cohort():
    """10 tight women and 5 widely varying men (right hamates): unequal dispersions with
    unbalanced groups, the design where group tests are liberal."""
    women = make_carpal_cohort(n_female=10, n_male=0, n_vertices=202, bones=["ham"],
                               subject_variation=0.005)
    men = make_carpal_cohort(n_female=0, n_male=5, n_vertices=202, bones=["ham"],
                             subject_variation=0.08, random_state=1)
    men["subject"] = "m" + men["subject"]
    table = pd.concat([women, men], ignore_index=True)
    return table[table["side"] == "R"].reset_index(drop=True)


@pytest.mark.parametrize("test", ["manova", "permanova"])
def test_dispersion_is_tested_on_the_group_tests_features_and_warned(test):
    table = _dispersed_cohort()
    result = run_study(table, descriptors=("gps",), n_components=3, n_permutations=199,
                       test=test, n_eigs=16, sensitivity=None)
    row = result.results.iloc[0]
    # the same features as the group test: the whitened PCA scores, or the descriptor matrix
    X = result.features["gps"]
    y = result.meta["sex"].to_numpy()
    order = np.argsort(result.meta["subject"].to_numpy().astype(str), kind="stable")
    X, y = X[order], y[order]
    features = RankCappedPCA(n_components=3).fit_transform(X) if test == "manova" else X
    direct = DispersionTest(n_permutations=199, random_state=_seed(result)).fit(features, y)
    assert row["dispersion_p"] == direct.pvalue_
    assert row["dispersion_note"] == direct.imbalance_warning()
    assert row["dispersion_note"].startswith("the group dispersions differ")
    assert "too small (liberal" in row["dispersion_note"]
    assert any(n.startswith("Right wrist, Hamate, GPS: the group dispersions differ")
               for n in result.notes)
    grid = group_test_grid(result, "R")
    tagged = [cell for cell in grid.rows[0] if "d" in cell.tags]
    assert tagged and any(line.startswith("[d]") for line in grid.legend)
    details = details_grid(result, "R")
    assert any("d" in cell.tags for cell in details.rows[0])


def _seed(result):
    """The permutation seed of the right hamate (docs/study.md: one stream per bone-side)."""
    from sklearn_gsgw.study.group_tests import bone_side_seed

    entropy = np.random.SeedSequence(result.parameters["random_state"]).entropy
    return bone_side_seed(entropy, "R", "ham")


def test_sensitivity_defaults_to_the_papers_hamate_else_the_first_testable_bone_side():
    table = make_carpal_cohort(n_female=3, n_male=3, n_vertices=202, bones=["cap", "ham"])
    small = dict(descriptors=("gps",), n_permutations=19, n_eigs=11, resolution=5,
                 sensitivity_resolutions=(3, 5), sensitivity_n_eigs=(6, 11))
    assert run_study(table, **small).parameters["sensitivity"] == ["R", "ham"]
    no_hamate = table[table["bone"] != "ham"]
    chosen = run_study(no_hamate, **small)
    assert chosen.parameters["sensitivity"] == ["R", "cap"]
    pd.testing.assert_frame_equal(chosen.sensitivity, sensitivity_pvalues(chosen, "R", "cap"),
                                  rtol=1e-9)
    assert "chosen by sensitivity='auto'" in chosen.parameters["sensitivity_choice"]
    # a right capitate with one man: the first testable is the left capitate
    right_men = (no_hamate["side"] == "R") & (no_hamate["sex"] == "M")
    ragged = no_hamate[~right_men | (no_hamate["subject"] == "90004")]
    assert run_study(ragged, **small).parameters["sensitivity"] == ["L", "cap"]


def test_cli_sensitivity_option_and_an_absent_bone_side(tmp_path, capsys, monkeypatch):
    table = make_carpal_cohort(n_female=3, n_male=3, n_vertices=202, bones=["cap", "lun"])
    monkeypatch.setattr("sklearn_gsgw.cli.demo.make_carpal_cohort", lambda **kwargs: table)
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "--out", str(out), "--no-figures", "--quiet",
                 "--n-permutations", "19", "--sensitivity", "lun:L"]) == 0
    import json

    parameters = json.loads((out / "parameters.json").read_text())
    assert parameters["sensitivity"] == ["L", "lun"]
    assert main(["demo", "--quick", "--out", str(out), "--no-figures", "--quiet",
                 "--overwrite", "--n-permutations", "19", "--sensitivity", "hma:R"]) == 1
    assert capsys.readouterr().err.strip() == (
        "gsgw: error: sensitivity: bone-side hma:R not in the table (BONE:SIDE of the "
        "meshes: cap:R, lun:R, cap:L, lun:L)")
    assert main(["demo", "--quick", "--out", str(out), "--sensitivity", "ham"]) == 2
    assert "expected BONE:SIDE (e.g. ham:R), auto or none" in capsys.readouterr().err


def test_the_reports_total_covers_every_stage(tmp_path, monkeypatch):
    import sklearn_gsgw.study.report_pages as report_pages

    def slow_maps_html(*args):  # the 3-D view of many maps takes about a second
        time.sleep(1.0)
        return maps_html(*args)

    maps_html = report_pages.maps_html
    monkeypatch.setattr(report_pages, "maps_html", slow_maps_html)
    table = make_carpal_cohort(n_female=3, n_male=3, n_vertices=202, bones=["cap"])
    table.attrs["timings"] = {"loading": 1.5}
    started = time.perf_counter()
    result = run_study(table, descriptors=("gps",), n_permutations=19, n_eigs=11,
                       resolution=5, sensitivity_resolutions=(3, 5), sensitivity_n_eigs=(6, 11))
    files = write_report(result, tmp_path)
    wall = time.perf_counter() - started
    timings = files.timings
    assert list(timings) == ["loading", "checks", "spectra", "descriptors", "group tests",
                             "sensitivity grid", "figure data", "figures", "writing", "total"]
    stages = sum(v for k, v in timings.items() if k != "total")
    assert stages <= timings["total"] <= stages + 0.25
    # the total is the wall time of run_study and write_report, plus the loading declared
    assert timings["total"] - 1.5 == pytest.approx(wall, abs=0.3 + 0.05 * wall)
    markdown = files["report.md"].read_text("utf-8")
    assert f"- total: {timings['total']:.1f} s" in markdown
    assert "- figures: " in markdown and "- loading: 1.5 s" in markdown
    import json

    assert json.loads(files["parameters.json"].read_text())["timings"] == pytest.approx(timings)


def test_the_no_difference_expectation_of_the_effect_size_is_shown_beside_it():
    """R^2 of PERMANOVA averages (g - 1) / (n - 1) over all relabelings: the value an R^2
    must be read against, which effect_null holds (df1 / (df1 + df2))."""
    table = make_carpal_cohort(n_female=3, n_male=3, n_vertices=202, bones=["ham"])
    table = table[table["side"] == "R"]
    result = run_study(table, descriptors=("gps",), test="permanova", n_permutations=999,
                       n_eigs=11, sensitivity=None)
    row = result.results.iloc[0]
    assert row["exact"] and row["n_relabelings"] == 20
    rows = np.argsort(result.meta["subject"].to_numpy().astype(str), kind="stable")
    test = GroupShapeTest(test="permanova", n_permutations=999).fit(
        result.features["gps"][rows], result.meta["sex"].to_numpy()[rows])
    F = test.null_distribution_
    r2 = F / (F + row["df_den"] / row["df_num"])
    assert row["effect_null"] == pytest.approx(r2.mean(), rel=1e-12)
    assert row["effect_null"] == pytest.approx(1 / 5)
    assert row["r2"] == pytest.approx(test.r2_)
    cells = dict(zip(group_test_grid(result, "R").columns, group_test_grid(result, "R").rows[0],
                     strict=True))
    assert cells[("GPS", "R²")].text == f"{row['r2']:.2f} (0.20)"
    # MANOVA: 10 components of 20 subjects expect 0.53 without any difference
    from sklearn_gsgw.study.tables import result_row

    class Planned:
        side, bone, descriptor, rows, n_groups, group_sizes = "R", "ham", "gps", range(20), 2, ""
        n_components, note = 10, ""

    from sklearn_gsgw.study.group_tests import Outcome

    outcome = Outcome(n_components=10, rank=10, statistic=0.5, manova_p=0.5, permutation_p=0.5,
                      z=0.0, r2=np.nan, df_num=10.0, df_den=9.0, min_p=0.001)
    assert result_row(Planned, outcome, "shape ~ sex", 0)["effect_null"] == pytest.approx(10 / 19)


def _statsmodels_wilks_den_df(p: int, n_per_group: int, n_groups: int) -> float:
    """Den DF of Wilks' lambda in statsmodels' MANOVA of p random features."""
    from statsmodels.multivariate.manova import MANOVA

    rng = np.random.default_rng(p)
    y = np.repeat(np.arange(n_groups), n_per_group)
    data = pd.DataFrame(rng.normal(size=(len(y), p)), columns=[f"x{i}" for i in range(p)])
    data["g"] = y.astype(str)
    formula = " + ".join(data.columns[:-1]) + " ~ g"
    with warnings.catch_warnings():  # statsmodels' Hotelling-Lawley row at v - p = 1
        warnings.simplefilter("ignore", RuntimeWarning)
        stat = MANOVA.from_formula(formula, data).mv_test().results["g"]["stat"]
    return float(stat.loc["Wilks' lambda", "Den DF"])


@pytest.mark.parametrize("n_per_group, n_groups", [(3, 2), (5, 2), (6, 2), (10, 2), (4, 3),
                                                   (6, 3), (3, 4)])
def test_auto_n_components_is_the_most_components_whose_f_keeps_five_df(n_per_group, n_groups):
    from sklearn_gsgw.study.group_tests import auto_n_components

    n = n_per_group * n_groups
    k = auto_n_components(n, n_groups)
    v = n - n_groups
    assert 1 <= k <= min(10, v)
    if k < 10 and k < v:  # one more component would leave fewer than 5 denominator df
        assert _statsmodels_wilks_den_df(k + 1, n_per_group, n_groups) < 5
    if k > 1 or v >= 5:
        assert _statsmodels_wilks_den_df(k, n_per_group, n_groups) >= 5
    if n_groups == 2:  # Hotelling: v - p + 1 >= 5
        assert k == max(1, min(10, v - 4))


def test_the_default_pca_size_leaves_a_small_cohort_its_power():
    table = make_carpal_cohort(n_female=5, n_male=5, n_vertices=202, bones=["cap"])
    run = dict(descriptors=("gsgw_unit_area",), sides="pooled", n_permutations=199,
               sensitivity=None, **{k: v for k, v in QUICK.items() if k != "n_permutations"})
    auto = run_study(table, **run)
    row = auto.results.iloc[0]
    # 10 subjects, 2 groups: 4 components (F on 4 and 5 df), not the n - g = 8 that
    # n_components=10 is capped at (F on 8 and 1 df)
    assert row["n_components"] == 4 and row["df_den"] == 5 and not row["few_df"]
    assert row["note"].startswith("PCA components: 4 (auto:")
    assert any("lowered to 4 instead of 10" in note for note in auto.notes)
    assert auto.parameters["n_components"] == "auto"
    capped = run_study(table, **run, n_components=10).results.iloc[0]
    assert capped["n_components"] == 8 and capped["df_den"] == 1 and capped["few_df"]
    assert row["manova_p"] < 0.05 < capped["manova_p"]
