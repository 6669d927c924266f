"""run_study's checks of a new user's table: misspelt columns, relative or unexpanded mesh
paths, each refused before any solve with what to do."""

from __future__ import annotations

import pandas as pd
import pytest

from sklearn_gsgw.study import run_study
from tests.helpers.study_settings import DEFAULT_DESCRIPTORS_STUDY


def test_a_misspelt_column_is_named_with_a_suggestion(right_hamates):
    with pytest.raises(ValueError, match=r"missing the column\(s\) \['Sex'\] \(did you mean "
                                         r"'sex' for 'Sex'\?\)"):
        run_study(right_hamates, "Sex", **DEFAULT_DESCRIPTORS_STUDY)
    with pytest.raises(ValueError, match=r"\['agee'\] \(did you mean 'age' for 'agee'\?\)"):
        run_study(right_hamates, "sex", covariates=["agee"], **DEFAULT_DESCRIPTORS_STUDY)
    with pytest.raises(ValueError, match=r"missing the column\(s\) \['injured'\]; it has"):
        run_study(right_hamates, "injured", **DEFAULT_DESCRIPTORS_STUDY)


def test_relative_mesh_paths_are_refused_before_any_solve_with_what_to_do(right_hamates,
                                                                           tmp_path,
                                                                           monkeypatch):
    """Paths relative to another folder: before, the first solve failed with
    "meshes/m0.off: no such file" (and on_error="skip" left every mesh out, then failed);
    now one error counts and lists them and says how to resolve them."""
    table = right_hamates.copy()
    table["mesh"] = [f"meshes/m{i}.off" for i in range(len(table))]
    monkeypatch.chdir(tmp_path)
    for on_error in ("fail", "skip"):
        with pytest.raises(ValueError, match=r"^6 of the 6 mesh file\(s\) in the table's 'mesh' "
                                             r"column do not exist: meshes/m0.off, .*relative "
                                             r"paths are read from the current folder .*"
                                             r"load_manifest") as info:
            run_study(table, "sex", on_error=on_error, **DEFAULT_DESCRIPTORS_STUDY)
        assert str(tmp_path) in str(info.value)


def test_a_path_with_a_tilde_gets_the_expanduser_hint(right_hamates):
    """'~/data/m0.off' was told to be a relative path read from the current folder."""
    table = right_hamates.assign(mesh=[f"~/no-such-gsgw-folder/m{i}.off"
                                       for i in range(len(right_hamates))])
    with pytest.raises(ValueError, match=r"'~' is not expanded: pass os.path.expanduser"):
        run_study(table, "sex", **DEFAULT_DESCRIPTORS_STUDY)


def test_a_value_missing_in_some_rows_of_a_subject_names_those_rows():
    from sklearn_gsgw.study.table_checks import subjects_missing

    table = pd.DataFrame({"subject": ["s1", "s1", "s1", "s2", "s3"],
                          "side": ["R", "L", "R", "R", "R"],
                          "bone": ["sca", "sca", "cap", "cap", "cap"],
                          "age": [30.0, None, None, None, 31.0]})
    assert subjects_missing(table, "age") == [
        "s1 (only its Left wrist, Scaphoid; Right wrist, Capitate rows)", "s2"]
