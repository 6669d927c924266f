"""The ``gsgw`` command line: help, exit codes, describe, demo, and study == Python API."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sklearn_gsgw.cli import main
from sklearn_gsgw.datasets import make_carpal_cohort, make_sphere
from sklearn_gsgw.descriptors import GSGWTransformer
from sklearn_gsgw.spectrum import LBOSpectrum
from sklearn_gsgw.study import run_study
from tests.helpers.cohorts import write_database, write_mesh_iv
from tests.helpers.tables import read_csv_exact

REPO_ROOT = Path(__file__).resolve().parents[2]


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------- help and usage


def test_help_documents_every_option(capsys):
    code, out, _ = run(["--help"], capsys)
    assert code == 0
    for command in ("demo", "study", "describe"):
        assert command in out
    expected = {
        "demo": ["--out", "--n-jobs", "--n-permutations", "--n-components", "--quick", "--seed",
                 "--no-figures", "--quiet"],
        "study": ["DATA", "--metadata", "--pattern", "--sides", "--bones", "--group-column",
                  "--covariates", "--test", "--on-error", "--out", "--overwrite",
                  "--descriptors", "--n-eigs", "--resolution", "--n-components",
                  "--n-permutations", "--n-jobs", "--cache", "--seed", "--statistic"],
        "describe": ["MESH", "--n-eigs", "--resolution", "--repair", "--save"],
    }
    for command, options in expected.items():
        code, out, _ = run([command, "--help"], capsys)
        assert code == 0
        for option in options:
            assert option in out, (command, option)


def test_python_dash_m_runs_the_command_line():
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT) + os.pathsep + os.environ.get("PYTHONPATH",
                                                                                   ""))
    completed = subprocess.run([sys.executable, "-m", "sklearn_gsgw", "--help"], cwd=REPO_ROOT,
                               env=env, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    assert "usage: gsgw" in completed.stdout and "describe" in completed.stdout


@pytest.mark.parametrize("argv", [
    [],
    ["frobnicate"],
    ["study"],  # DATA is required
    ["study", "x", "--on-error", "ignore"],
    ["study", "x", "--test", "anova"],
    ["demo", "--n-permutations", "0"],
    ["demo", "--n-jobs", "zero"],
    ["demo", "--n-components", "0"],
    ["demo", "--n-components", "automatic"],
    ["study", "x", "--metadata", "m.csv", "--descriptors", "gsgw,nope"],
    ["describe"],
])
def test_usage_errors_exit_2_with_a_message(argv, capsys):
    code, _, err = run(argv, capsys)
    assert code == 2
    assert "usage: gsgw" in err and "error:" in err
    assert "Traceback" not in err


def test_data_errors_exit_1_with_one_clear_message(tmp_path, capsys):
    code, _, err = run(["describe", tmp_path / "missing.iv"], capsys)
    assert code == 1 and err.startswith("gsgw: error:") and "missing.iv" in err
    garbage = tmp_path / "garbage.iv"
    garbage.write_text("not a mesh at all\n")
    code, _, err = run(["describe", garbage], capsys)
    assert code == 1 and "garbage.iv" in err and "Traceback" not in err
    code, _, err = run(["study", tmp_path / "nowhere", "--metadata", garbage, "--quiet"], capsys)
    assert code == 1 and "nowhere" in err
    # subjects missing from the metadata
    table = make_carpal_cohort(n_female=2, n_male=2, n_vertices=102, bones=["lun"])
    metadata = write_database(tmp_path / "db", table)
    pd.read_csv(metadata).iloc[:2].to_csv(metadata, index=False)
    code, _, err = run(["study", tmp_path / "db", "--metadata", metadata, "--quiet",
                        "--out", tmp_path / "o"], capsys)
    assert code == 1 and "metadata" in err.lower() and err.count("\n") == 1


def test_a_folder_with_an_interrupted_report_is_refused_naming_the_commands_flag(tmp_path,
                                                                                capsys):
    out = tmp_path / "r8"
    out.mkdir()
    (out / "results.csv").write_text("side,bone\n")  # what a run stopped while writing leaves
    code, _, err = run(["demo", "--quick", "--out", out, "--quiet"], capsys)
    assert code == 1
    assert err == (f"gsgw: error: {out}: holds an incomplete report (results.csv, no "
                   "report.html: its run was interrupted); choose another folder or replace "
                   "it with gsgw demo --overwrite\n")
    assert [p.name for p in out.iterdir()] == ["results.csv"]


def test_unknown_group_column_and_failed_solves_exit_1(tmp_path, capsys, monkeypatch):
    table = make_carpal_cohort(n_female=2, n_male=2, n_vertices=102, bones=["lun"])
    metadata = write_database(tmp_path / "db", table)
    code, _, err = run(["study", tmp_path / "db", "--metadata", metadata, "--quiet",
                        "--group-column", "handedness", "--out", tmp_path / "o"], capsys)
    assert code == 1 and "handedness" in err and err.count("\n") == 1

    import sklearn_gsgw.spectrum.job as spectrum_job

    def unsolvable(*args, **kwargs):
        raise ValueError("lun.iv: no eigensolver produced verified eigenpairs")

    monkeypatch.setattr(spectrum_job, "solve_eigenpairs", unsolvable)
    path = tmp_path / "db" / table["subject"].iloc[0] / "LeftIV"
    code, _, err = run(["describe", next(path.iterdir())], capsys)
    assert code == 1 and err == "gsgw: error: lun.iv: no eigensolver produced verified " \
                               "eigenpairs\n"


@pytest.mark.parametrize("error", [KeyError("x"), RuntimeError("a bug"), TypeError("a bug")])
def test_errors_other_than_input_errors_show_their_traceback(tmp_path, capsys, monkeypatch,
                                                               error):
    """Only ValueError and OSError are input errors; anything else is a bug to report."""
    import sklearn_gsgw.spectrum.job as spectrum_job

    def broken(*args, **kwargs):
        raise error

    path = tmp_path / "sphere_cap_R.iv"
    write_mesh_iv(path, make_sphere(102))
    monkeypatch.setattr(spectrum_job, "solve_eigenpairs", broken)
    with pytest.raises(type(error)):
        main(["describe", str(path), "--n-eigs", "4"])
    assert "gsgw: error" not in capsys.readouterr().err


def test_a_bug_prints_a_traceback_from_the_console_script(tmp_path):
    """End to end: the uncaught exception reaches Python, which prints the traceback."""
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT) + os.pathsep + os.environ.get("PYTHONPATH",
                                                                                   ""))
    code = ("import sys, sklearn_gsgw.cli.entry as entry\n"
            "def broken(args): raise KeyError('not an input error')\n"
            "entry.COMMANDS['describe'] = broken\n"
            "sys.exit(entry.main(['describe', 'x.iv']))\n")
    completed = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 1
    assert "Traceback (most recent call last)" in completed.stderr
    assert "KeyError: 'not an input error'" in completed.stderr
    assert "gsgw: error" not in completed.stderr


# --------------------------------------------------------------------------- describe


def test_describe_prints_check_report_spectrum_and_gsgw(tmp_path, capsys):
    path = tmp_path / "sphere_cap_R.iv"
    write_mesh_iv(path, make_sphere(402))
    save = tmp_path / "gsgw.csv"
    code, out, err = run(["describe", path, "--n-eigs", "16", "--resolution", "5", "--save",
                          save], capsys)
    assert code == 0, err
    assert "sphere_cap_R.iv" in out
    assert "first 16 Laplace-Beltrami eigenvalues" in out
    assert "GSGW (R = 5, 20 features" in out
    saved = pd.read_csv(save)
    # what the API computes for the same mesh (GSGWTransformer is checked against a naive
    # dense implementation in tests/descriptors/test_gsgw.py)
    gsgw = GSGWTransformer(resolution=5)
    expected = gsgw.fit_transform(LBOSpectrum(n_eigs=16).fit_transform([make_sphere(402)]))[0]
    assert saved["feature"].tolist() == gsgw.get_feature_names_out().tolist()
    np.testing.assert_allclose(saved["value"], expected, rtol=1e-12)


# --------------------------------------------------------------------------- study and demo


@pytest.mark.slow
def test_study_on_a_database_folder_equals_the_python_api(tmp_path, capsys):
    table = make_carpal_cohort(n_female=4, n_male=4, n_vertices=202, bones=["cap", "ham"])
    metadata = write_database(tmp_path / "db", table)
    out = tmp_path / "report"
    options = dict(descriptors=("gsgw", "gps"), n_eigs=21, resolution=10, n_components=5,
                   n_permutations=49, random_state=7)
    code, stdout, err = run(["study", tmp_path / "db", "--metadata", metadata, "--out", out,
                             "--descriptors", "gsgw,gps", "--n-eigs", 21, "--resolution", 10,
                             "--n-components", 5, "--n-permutations", 49, "--seed", 7,
                             "--no-figures", "--cache", tmp_path / "cache"], capsys)
    assert code == 0, err
    assert "report:" in stdout
    from_cli = read_csv_exact(out / "results.csv")
    api_result = run_study(table, **options)  # the CLI's defaults otherwise, grid included
    api = api_result.results
    numbers = ["manova_p", "permutation_p", "statistic", "manova_p_holm", "permutation_p_fdr_bh"]
    np.testing.assert_array_equal(from_cli[numbers].to_numpy(), api[numbers].to_numpy())
    assert from_cli[["side", "bone", "descriptor"]].equals(api[["side", "bone", "descriptor"]])
    grid = pd.read_csv(out / "sensitivity.csv", index_col=0)
    assert grid.shape == (6, 5)
    np.testing.assert_array_equal(grid.to_numpy(), api_result.sensitivity.to_numpy())
    assert (out / "report.html").is_file() and not (out / "figures").exists()


@pytest.mark.slow
def test_demo_quick_writes_the_full_report(tmp_path, capsys):
    out = tmp_path / "demo"
    code, stdout, err = run(["demo", "--quick", "--out", out, "--n-permutations", "49"], capsys)
    assert code == 0, err
    html = (out / "report.html").read_text()
    assert html.count("<figure id=\"fig-") == 5
    assert "Right wrist" in html and "Left wrist" in html
    results = pd.read_csv(out / "results.csv")
    assert len(results) == 2 * 9 * 4
    assert set(results["descriptor"]) == {"gsgw", "gps", "gsgw_unit_area", "gsgw_normalized"}
    # 20 subjects of two groups: the default PCA size ("auto") is the paper-style 10
    assert (results["n_components"] == 10).all()
    assert '"n_components": "auto"' in (out / "parameters.json").read_text()
    assert "Right wrist" in stdout and "Left wrist" in stdout and "timings:" in stdout
    capitate = [line for line in stdout.splitlines() if line.startswith("Capitate")]
    assert len(capitate) == 2  # one row per side: 4 descriptors, MANOVA p / permutation p
    assert all(line.count(" / ") == 4 and len(line) < 100 for line in capitate)
    assert "%" in err or "it/s" in err or "mesh" in err  # tqdm progress bars go to stderr
