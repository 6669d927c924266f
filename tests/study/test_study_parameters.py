"""run_study's parameters: one validator in the estimators' terms, the random states that
GroupShapeTest accepts, memory= and its deprecated alias cache=, and descriptors computed
without touching the process-wide warnings filters."""

from __future__ import annotations

import json
import re
import warnings

import numpy as np
import pandas as pd
import pytest

import sklearn_gsgw.spectrum.job as spectrum_job
from sklearn_gsgw._params import InvalidParameterError
from sklearn_gsgw.cli import main
from sklearn_gsgw.cli.parser import SLICER_PATTERN
from sklearn_gsgw.datasets import load_mesh_folder, make_carpal_cohort
from sklearn_gsgw.descriptors import GSGWTransformer, MixedResolutionWarning
from sklearn_gsgw.io import save_mesh
from sklearn_gsgw.spectrum import LBOSpectrum
from sklearn_gsgw.study import features as features_module
from sklearn_gsgw.study import run_study, sensitivity_grid
from sklearn_gsgw.study import sensitivity as sensitivity_module
from sklearn_gsgw.study.features import descriptor_matrices
from sklearn_gsgw.study.names import bone_sides_as_written
from tests.helpers.study_settings import GPS_STUDY


@pytest.fixture(scope="module")
def table():
    return make_carpal_cohort(n_female=3, n_male=3, n_vertices=102, bones=["lun"])


def _never_solve(monkeypatch):
    def unreachable(*args, **kwargs):
        raise AssertionError("a mesh was solved before the parameters were checked")

    monkeypatch.setattr(spectrum_job, "solve_eigenpairs", unreachable)


@pytest.mark.parametrize(("options", "message"), [
    (dict(n_eigs=1), "The 'n_eigs' parameter of run_study must be an int in the range "
                     "[2, inf). Got 1 instead."),
    (dict(n_permutations=2.5), "The 'n_permutations' parameter of run_study must be an int in "
                               "the range [1, inf). Got 2.5 instead."),
    (dict(statistic="wilk"), "The 'statistic' parameter of run_study must be one of "
                             "{'hotelling-lawley', 'pillai', 'roy', 'wilks'}. Got 'wilk' "
                             "instead."),
    (dict(random_state=-1), "The 'random_state' parameter of run_study must be None, an int "
                            "in the range [0, 4294967295] or a numpy RandomState or an instance "
                            "of 'Generator'. Got -1 instead."),
    (dict(n_jobs="all"), "The 'n_jobs' parameter of run_study must be an instance of "
                         "'Integral' or None. Got 'all' instead."),
    (dict(sensitivity=("R", "ham"), sensitivity_n_eigs=(2, 8)),
     "The 'sensitivity_n_eigs[0]' parameter of run_study must be an int in the range "
     "[3, inf). Got 2 instead."),
    (dict(sensitivity=("R",)), "The 'sensitivity' parameter of run_study must be a (side, "
                               "bone) pair, 'auto' or None. Got ('R',) instead."),
    (dict(sensitivity="hamate"), "The 'sensitivity' parameter of run_study must be one of "
                                 "{'auto'}, an array-like or None. Got 'hamate' instead."),
    (dict(memory=3), "The 'memory' parameter of run_study must be None, an instance of 'str', "
                     "an instance of 'PathLike' or an object with the methods 'cache'. "
                     "Got 3 instead."),
])
def test_each_parameter_is_checked_before_any_mesh_is_solved(table, monkeypatch, options,
                                                             message):
    _never_solve(monkeypatch)
    with pytest.raises(InvalidParameterError) as info:
        run_study(table, **{**GPS_STUDY, **options})
    assert str(info.value) == message
    assert isinstance(info.value, ValueError)


def test_a_generator_or_random_state_seeds_the_run_as_group_shape_test_accepts(table):
    """run_study refused a numpy Generator that GroupShapeTest accepts; one draw from it is
    the run's seed, recorded so that the int repeats the run."""
    drawn = int(np.random.default_rng(5).integers(0, 2**32))
    by_generator = run_study(table, **{**GPS_STUDY, "random_state": np.random.default_rng(5)})
    assert by_generator.parameters["random_state"] == drawn
    by_int = run_study(table, **{**GPS_STUDY, "random_state": drawn})
    pd.testing.assert_frame_equal(by_generator.results, by_int.results)
    legacy = np.random.RandomState(3)
    seed = int(np.random.RandomState(3).randint(0, 2**32, dtype=np.int64))
    by_legacy = run_study(table, **{**GPS_STUDY, "random_state": legacy})
    assert by_legacy.parameters["random_state"] == seed
    pd.testing.assert_frame_equal(by_legacy.results,
                                  run_study(table, **{**GPS_STUDY, "random_state": seed}).results)
    assert not by_int.results["permutation_p"].equals(by_legacy.results["permutation_p"])


def test_memory_is_the_disk_cache_and_cache_its_deprecated_alias(table, tmp_path):
    first = run_study(table, memory=tmp_path / "spectra", **GPS_STUDY)
    assert (tmp_path / "spectra" / "joblib").is_dir()
    with pytest.warns(FutureWarning, match=r"run_study\(cache=\.\.\.\) is deprecated: pass "
                                           r"the same value as memory=") as record:
        again = run_study(table, cache=tmp_path / "spectra", **GPS_STUDY)
    assert record[0].filename == __file__  # the warning names the caller's line
    pd.testing.assert_frame_equal(first.results, again.results)
    with pytest.raises(ValueError, match="both memory= and its deprecated alias cache="):
        run_study(table, memory=tmp_path / "a", cache=tmp_path / "b", **GPS_STUDY)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning without cache=
        run_study(table, memory=tmp_path / "spectra", **GPS_STUDY)


def _mixed_resolution_spectra():
    """Six hamates, the men's meshes with 3x the women's vertices: the seed GSGW's mean
    vertex areas differ more than 1.5x (its warning condition)."""
    women = make_carpal_cohort(n_female=3, n_male=0, n_vertices=102, bones=["ham"])
    men = make_carpal_cohort(n_female=0, n_male=3, n_vertices=302, bones=["ham"])
    meshes = [*women.query("side == 'R'")["mesh"], *men.query("side == 'R'")["mesh"]]
    return LBOSpectrum(n_eigs=8, cache=False).fit_transform(meshes), ["F"] * 3 + ["M"] * 3


class _UntouchableWarnings:
    """Stands for the ``warnings`` module in the study's modules: changing a filter fails."""

    def __getattr__(self, name):
        raise AssertionError(f"the study called warnings.{name}, which changes the "
                             "process-wide filters")


@pytest.mark.parametrize("module", [features_module, sensitivity_module])
def test_the_study_silences_the_gsgw_warning_without_the_warnings_filters(monkeypatch, module):
    """descriptor_matrices and sensitivity_grid suppressed MixedResolutionWarning with
    warnings.catch_warnings, which changes the process-wide filters (not thread-safe)."""
    spectra, y = _mixed_resolution_spectra()
    with pytest.warns(MixedResolutionWarning):  # the condition holds for a plain transformer
        GSGWTransformer(resolution=3).fit_transform(spectra)
    monkeypatch.setattr(module, "warnings", _UntouchableWarnings(), raising=False)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        features, _ = descriptor_matrices(spectra, ("gsgw", "gsgw_unit_area", "gps"), 3, 8)
        grid = sensitivity_grid(spectra, y, resolutions=(2, 3), n_eigs=(4, 8), n_components=1)
    assert not [w for w in seen if issubclass(w.category, MixedResolutionWarning)]
    assert features["gsgw"].shape == (6, 9) and grid[0].shape == (2, 2)


def test_run_study_refuses_an_unusable_cache_before_any_mesh(tmp_path):
    """run_study(memory=<a file>, on_error='skip') skipped every mesh, each with the cache's
    error ('Not a directory: <cache>/joblib') as its reason."""
    not_a_folder = tmp_path / "cache.txt"
    not_a_folder.write_text("")
    table = make_carpal_cohort(n_female=2, n_male=2, n_vertices=102, bones=["lun"])
    with pytest.raises(OSError, match=re.escape(f"{not_a_folder}: cannot write the spectrum "
                                                "cache there") + ".*pass another memory= folder"):
        run_study(table, memory=not_a_folder, on_error="skip", sensitivity=None)


# ------------------------------------------------- bone-side selections, as --bones reads them


def test_bone_sides_are_read_by_code_or_name_and_side_word():
    present = [("R", "capitate"), ("L", "lun"), ("R", "Tibia"), ("R", "cap")]
    assert bone_sides_as_written(
        [("right", "cap"), ("left", "Lunate"), ("R", "tibia"), ("X", "cap"), ("r", "hamate")],
        present) == (("R", "cap"), ("L", "lun"), ("R", "Tibia"), ("X", "cap"), ("r", "hamate"))
    # the exact spelling wins; "capitate" when only it is present
    assert bone_sides_as_written([("R", "cap")], present[:1]) == (("R", "capitate"),)


@pytest.fixture(scope="module")
def slicer_folder(tmp_path_factory):
    """3 + 3 subjects' right capitates and lunates as 3D Slicer names them
    (S90001_R_Capitate_Mesh.vtk: the bone "capitate"), and their metadata CSV."""
    folder = tmp_path_factory.mktemp("slicer")
    cohort = make_carpal_cohort(3, 3, n_vertices=302, bones=["cap", "lun"], random_state=1)
    cohort = cohort[cohort["side"] == "R"]
    names = {"cap": "Capitate", "lun": "Lunate"}
    for row in cohort.itertuples(index=False):
        save_mesh(row.mesh, folder / f"S{row.subject}_R_{names[row.bone]}_Mesh.vtk")
    metadata = cohort.drop_duplicates("subject")[["subject", "sex"]]
    metadata.assign(subject="S" + metadata["subject"]).to_csv(folder / "subjects.csv",
                                                              index=False)
    return folder


def test_maps_and_sensitivity_take_a_bone_code_and_side_words_like_bones(slicer_folder,
                                                                         tmp_path, capsys):
    """--bones cap selected the Capitate files, but --maps cap:R failed ("bone-side(s)
    cap:R not in the table") and --sensitivity cap:R was skipped with a note."""
    table = load_mesh_folder(slicer_folder, SLICER_PATTERN,
                             metadata=slicer_folder / "subjects.csv")
    assert set(table["bone"]) == {"capitate", "lunate"}
    study = dict(descriptors=("gps",), n_eigs=8, n_components=2, n_permutations=9,
                 sensitivity_resolutions=(3,), sensitivity_n_eigs=(6, 8), n_jobs=1)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        result = run_study(table, maps="cap:right, lun:R", sensitivity=("right", "cap"),
                           **study)
    # 9 permutations cannot reach 0.05: said in the notes, not by each map's test
    assert not [w for w in seen if "VertexwiseGroupTest" in str(w.message)]
    assert list(result.maps) == [("R", "capitate"), ("R", "lunate")]
    assert result.parameters["sensitivity"] == ["R", "capitate"]
    assert result.sensitivity is not None
    assert not [note for note in result.notes if "sensitivity grid skipped" in note]
    out = tmp_path / "cli"
    argv = ["study", slicer_folder, "--pattern", SLICER_PATTERN, "--metadata",
            slicer_folder / "subjects.csv", "--bones", "cap", "--maps", "cap:R",
            "--sensitivity", "capitate:right", "--descriptors", "gps", "--n-eigs", "8",
            "--n-components", "2", "--n-permutations", "9", "--n-jobs", "1", "--no-figures",
            "--quiet", "--out", out]
    assert main([str(a) for a in argv]) == 0, capsys.readouterr().err
    parameters = json.loads((out / "parameters.json").read_text())
    assert parameters["sensitivity"] == ["R", "capitate"]
    assert parameters["maps"]["bone_sides"] == ["capitate:R"]
    assert (out / "maps" / "right_capitate.vtk").is_file()


def test_a_given_sensitivity_bone_side_that_the_table_lacks_is_refused_before_any_spectrum(
        monkeypatch, tmp_path, capsys):
    """--sensitivity capitate:X ran the whole study and only noted 'sensitivity grid
    skipped: no meshes for side 'X'', while --maps femur:R was refused at once."""
    table = make_carpal_cohort(n_female=3, n_male=3, n_vertices=102, bones=["cap", "lun"])
    _never_solve(monkeypatch)
    present = "(BONE:SIDE of the meshes: cap:R, lun:R, cap:L, lun:L)"
    for pair, shown in [(("X", "capitate"), "capitate:X"), (("R", "hma"), "hma:R")]:
        with pytest.raises(ValueError, match=re.escape(
                f"sensitivity: bone-side {shown} not in the table {present}")):
            run_study(table, **{**GPS_STUDY, "sensitivity": pair})
    with pytest.raises(ValueError, match=re.escape(
            "sensitivity: bone-side ham:pooled not in the table (BONE:SIDE of the meshes: "
            "cap:pooled, lun:pooled)")):
        run_study(table, **{**GPS_STUDY, "sensitivity": ("R", "ham"), "sides": "pooled"})
    monkeypatch.setattr("sklearn_gsgw.cli.demo.make_carpal_cohort", lambda **kwargs: table)
    out = tmp_path / "cli"
    assert main(["demo", "--quick", "--out", str(out), "--no-figures", "--quiet",
                 "--sensitivity", "capitate:X"]) == 1
    assert capsys.readouterr().err.strip() == (
        f"gsgw: error: sensitivity: bone-side capitate:X not in the table {present}")
    assert not out.exists()


def test_a_given_sensitivity_bone_side_with_untestable_groups_skips_the_grid_with_a_note(
        table):
    right_men = (table["side"] == "R") & (table["sex"] == "M")
    one_man = table[~right_men | (table["subject"] == table.loc[right_men, "subject"].iat[0])]
    result = run_study(one_man, **{**GPS_STUDY, "n_components": 2, "sensitivity": ("R", "lun"),
                                   "sensitivity_resolutions": (3,),
                                   "sensitivity_n_eigs": (6, 8)})
    assert result.sensitivity is None
    assert "sensitivity grid skipped: Right wrist, Lunate has group sizes {'F': 3, 'M': 1}, " \
           "not two or more groups of at least 2" in result.notes
