"""The study's models beyond one-way MANOVA (issue 12 item 5): covariates, PERMANOVA on the
descriptor matrix without PCA, and pairwise tables with three or more groups.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_cli import write_database
from threadpoolctl import threadpool_limits

from sklearn_gsgw.cli import main
from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.stats import GroupShapeTest, RankCappedPCA
from sklearn_gsgw.study import run_study, write_report
from sklearn_gsgw.study.group_tests import bone_side_seed

FAST = dict(descriptors=("gsgw", "gps"), n_eigs=11, resolution=4, n_permutations=49,
            sensitivity=None, n_components=4)


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread():
    with threadpool_limits(limits=1):
        yield


@pytest.fixture(scope="module")
def table():
    table = make_carpal_cohort(n_female=5, n_male=4, n_vertices=102, bones=["lun", "ham"])
    subjects = sorted(table["subject"].unique())
    arm = {s: ("control", "injured", "operated")[i % 3] for i, s in enumerate(subjects)}
    return table.assign(arm=table["subject"].map(arm))


def _direct(result, side, bone, descriptor, **options):
    """GroupShapeTest of one bone-side, from the study's own features."""
    rows = result.meta.query("side == @side and bone == @bone").sort_values("subject").index
    seed = bone_side_seed(np.random.SeedSequence(0).entropy, side, bone)
    return rows, seed


def test_mancova_with_a_covariate_equals_the_direct_test(table):
    result = run_study(table, "sex", covariates=["age"], **FAST)
    assert (result.results["formula"] == "shape ~ age + sex").all()
    assert result.parameters["formula"] == "shape ~ age + sex"
    rows, seed = _direct(result, "L", "lun", "gps")
    # n - g - c = 9 - 2 - 1 = 6 >= 4 components
    Z = RankCappedPCA(n_components=4).fit_transform(result.features["gps"][rows])
    test = GroupShapeTest(test="manova", n_permutations=49, random_state=seed)
    test.fit(Z, result.meta.loc[rows, "sex"].to_numpy(),
             covariates=result.meta.loc[rows, ["age"]].reset_index(drop=True))
    row = result.results.query("side == 'L' and bone == 'lun' and descriptor == 'gps'").iloc[0]
    assert row["manova_p"] == pytest.approx(test.pvalue_, rel=1e-12)
    assert row["permutation_p"] == test.permutation_pvalue_
    assert row["z"] == pytest.approx(test.z_, rel=1e-12)


def test_permanova_tests_the_descriptor_matrix_without_pca(table):
    result = run_study(table, "sex", test="permanova", **FAST)
    res = result.results
    assert (res["n_components"] == 0).all() and res["manova_p"].isna().all()
    assert res["permutation_p"].between(0, 1).all() and res["r2"].between(0, 1).all()
    assert list(result.tables["R"].columns.get_level_values(1).unique()) == ["PERMANOVA p"]
    rows, seed = _direct(result, "R", "ham", "gsgw")
    X = result.features["gsgw"][rows]  # 14 features, 9 subjects: no PCA needed
    test = GroupShapeTest(test="permanova", n_permutations=49, random_state=seed)
    test.fit(X, result.meta.loc[rows, "sex"].to_numpy())
    row = res.query("side == 'R' and bone == 'ham' and descriptor == 'gsgw'").iloc[0]
    assert row["statistic"] == pytest.approx(test.statistic_, rel=1e-12)
    assert row["permutation_p"] == test.permutation_pvalue_
    assert row["r2"] == pytest.approx(test.r2_, rel=1e-12)


def test_three_groups_give_a_pairwise_table_per_bone(table, tmp_path):
    result = run_study(table, "arm", covariates="age", **FAST)
    pairs = result.pairwise
    assert pairs is not None
    assert pairs.columns.tolist()[:3] == ["side", "bone", "descriptor"]
    assert {"group_1", "group_2", "n_1", "n_2", "statistic", "permutation_pvalue",
            "holm_pvalue"} <= set(pairs.columns)
    assert len(pairs) == 2 * 2 * 2 * 3  # sides x bones x descriptors x pairs
    write_report(result, tmp_path / "out", figures=False)
    text = (tmp_path / "out" / "report.md").read_text()
    for heading in ("### Pairwise comparisons: Lunate (Right wrist)",
                    "### Pairwise comparisons: Hamate (Left wrist)"):
        start = text.index(heading)
        assert "Model: shape ~ age + arm (MANCOVA)." in text[start:start + 400]
        assert "control vs injured (3, 3)" in text[start:start + 2000]
    assert len(pd.read_csv(tmp_path / "out" / "pairwise.csv")) == len(pairs)


def test_cli_covariates_and_permanova(table, tmp_path, capsys):
    database = tmp_path / "db"
    metadata = write_database(database, table)  # subject, sex, age
    out = tmp_path / "out"
    code = main(["study", str(database), "--metadata", str(metadata), "--covariates", "age",
                 "--test", "permanova", "--descriptors", "gps", "--n-eigs", "11",
                 "--n-permutations", "49", "--n-jobs", "1", "--out", str(out), "--no-figures",
                 "--quiet"])
    assert code == 0, capsys.readouterr().err
    text = (out / "report.md").read_text()
    for side in ("## Right wrist", "## Left wrist"):
        start = text.index(side)
        assert text[start:].split("\n")[2] == "Model: shape ~ age + sex (PERMANOVA)."
    results = pd.read_csv(out / "results.csv")
    assert results["manova_p"].isna().all() and results["permutation_p"].notna().all()
    assert "sensitivity grid skipped: it is a one-way MANOVA grid" in text


def test_a_categorical_covariate_counts_its_encoded_columns_in_the_pca_cap(table):
    """A covariate of 3 levels takes 2 columns: n - g - c = 9 - 2 - 2 = 5 components (the
    study capped at 6 by counting names, and the test then refused 6 features)."""
    subjects = sorted(table["subject"].unique())
    site = {s: ("A", "B", "C")[i % 3] for i, s in enumerate(subjects)}
    with_site = table.assign(site=table["subject"].map(site))
    result = run_study(with_site, "sex", covariates=["site"], **{**FAST, "n_components": 6})
    gps = result.results.query("descriptor == 'gps'")
    assert (gps["n_components"] == 5).all() and gps["manova_p"].notna().all()
    assert gps["note"].str.contains("capped at 5").all()
