"""Long runs of ``gsgw study``: interruption (Ctrl-C, SIGTERM) and its workers, the output
and cache folders checked before the run, what the run says on stderr, usage errors."""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from sklearn_gsgw.cli import main
from sklearn_gsgw.datasets import make_carpal_cohort
from tests.helpers.cohorts import write_database


@pytest.fixture(scope="module")
def table():
    return make_carpal_cohort(n_female=3, n_male=3, n_vertices=102, bones=["lun", "ham"])

@pytest.fixture(scope="module")
def database(table, tmp_path_factory):
    root = tmp_path_factory.mktemp("database")
    return root, write_database(root, table)


def _study_argv(database, out, *options):
    root, metadata = database
    return ["study", str(root), "--metadata", str(metadata), "--out", str(out), "--quiet",
            "--no-figures", "--descriptors", "gps", "--n-eigs", "8", "--resolution", "3",
            "--n-permutations", "9", "--n-jobs", "1", *options]


REPO = Path(__file__).resolve().parents[2]


def _no_run(*args, **kwargs):
    raise AssertionError("the study ran although its output could not be written")


# --------------------------------------------------------------------------- output folder


def test_an_unwritable_output_folder_is_refused_before_the_run(database, tmp_path, monkeypatch,
                                                               capsys):
    # before: the check passed (the folder did not exist yet), the whole study ran, and only
    # write_report failed, with "[Errno 20] Not a directory" (or 30, read-only file system)
    a_file = tmp_path / "notes.txt"
    a_file.write_text("not a folder")
    monkeypatch.setattr("sklearn_gsgw.study.run_study", _no_run)
    assert main(_study_argv(database, a_file / "report")) == 1
    err = capsys.readouterr().err
    assert f"{a_file / 'report'}: cannot write the report there" in err
    assert "Traceback" not in err


def test_a_path_with_spaces_and_non_ascii_characters_works(database, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = Path("résultats poignet") / "étude 1"  # relative, with a space and accents
    assert main(_study_argv(database, out)) == 0
    assert (tmp_path / out / "report.html").is_file()


# --------------------------------------------------------------------------- feedback


def test_the_run_says_what_it_processes_and_when_it_writes_the_report(database, tmp_path,
                                                                       capsys):
    # before: nothing said how many meshes were found, and the report (seconds to minutes
    # of figures on a large cohort) was written in silence after the last progress bar
    argv = [a for a in _study_argv(database, tmp_path / "out") if a != "--quiet"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "gsgw: 24 meshes (6 subjects, 2 bones, 2 sides)" in err
    assert f"gsgw: writing the report to {tmp_path / 'out'}" in err
    assert "gsgw:" not in out  # stage lines on stderr, the summary on stdout
    assert main([*_study_argv(database, tmp_path / "quiet")]) == 0
    assert "gsgw:" not in capsys.readouterr().err


def test_a_run_refused_by_its_checks_never_said_it_was_computing_the_spectra(database,
                                                                            tmp_path, capsys):
    # before: "gsgw: 24 meshes (...); computing the spectra, then the tests", then the refusal
    root, metadata = database
    argv = [a for a in _study_argv(database, tmp_path / "out", "--maps", "femur:R")
            if a != "--quiet"]
    assert main(argv) == 1
    assert capsys.readouterr().err.splitlines() == [
        "gsgw: 24 meshes (6 subjects, 2 bones, 2 sides); checking the table, then computing "
        "the spectra and the tests",
        "gsgw: error: maps: bone-side(s) femur:R not in the table (BONE:SIDE of the meshes: "
        "ham:L, lun:L, ham:R, lun:R)"]
    labels = pd.read_csv(metadata, dtype=str)
    labels.loc[labels.index[0], "sex"] = labels["sex"].iat[0] + "\u200b"  # 'F' and 'F\u200b'
    relabelled = tmp_path / "relabelled.csv"
    labels.to_csv(relabelled, index=False)
    argv = [a for a in _study_argv((root, relabelled), tmp_path / "out") if a != "--quiet"]
    assert main(argv) == 1
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == ("gsgw: 24 meshes (6 subjects, 2 bones, 2 sides); checking the "
                        "table, then computing the spectra and the tests")
    assert len(lines) == 2 and lines[1].startswith("gsgw: error: group column 'sex' has labels "
                                                   "that differ only in case")
    assert "LBO spectra" not in "\n".join(lines)


def test_skipped_meshes_are_summarised_on_stderr_even_when_quiet(table, tmp_path, capsys):
    # before: with --on-error skip, 30 of 360 truncated files were left out without a word
    # on the terminal (only skipped.csv and the report's notes said so)
    root = tmp_path / "database"
    metadata = write_database(root, table)
    broken = sorted(root.rglob("*.iv"))[:5]
    for path in broken:
        path.write_text(path.read_text()[:300])
    argv = _study_argv((root, metadata), tmp_path / "out", "--on-error", "skip")
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert f"gsgw: warning: 5 of {len(table)} meshes could not be read or solved" in err
    assert str(tmp_path / "out" / "skipped.csv") in err
    assert str(broken[0]) in err and "... and 2 more" in err
    assert len(err.splitlines()) == 5  # one summary, not one warning per mesh


# --------------------------------------------------------------------------- cache folder


@pytest.mark.parametrize("on_error", ["fail", "skip"])
def test_an_unusable_cache_folder_is_refused_before_the_run(database, tmp_path, monkeypatch,
                                                            capsys, on_error):
    # before: every mesh failed on the cache folder and the message blamed the first mesh
    # file ("<root>/.../x_cap_L.iv: [Errno 20] Not a directory: '<cache>/joblib'"); with
    # --on-error skip all meshes were skipped as "could not be read or solved"
    a_file = tmp_path / "cache.txt"
    a_file.write_text("not a folder")
    monkeypatch.setattr("sklearn_gsgw.study.run_study", _no_run)
    argv = _study_argv(database, tmp_path / "out", "--cache", str(a_file), "--on-error", on_error)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert f"{a_file}: cannot write the spectrum cache there" in err
    assert "--cache" in err and ".iv" not in err


# --------------------------------------------------------------------------- usage errors


def test_an_invalid_pattern_is_a_usage_error(tmp_path, capsys):
    # before: re.error reached Python, which printed a traceback (exit status 1)
    assert main(["study", str(tmp_path), "--pattern", "(?P<subject>\\d+"]) == 2
    err = capsys.readouterr().err
    assert "argument --pattern: not a valid regular expression" in err
    assert "Traceback" not in err


def test_a_database_without_metadata_says_that_metadata_is_missing(database, tmp_path,
                                                                    capsys):
    # before: "no column(s) ['sex'] in the manifest or --metadata" for a database folder,
    # which has no manifest
    root, _ = database
    assert main(["study", str(root), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"no column(s) ['sex'] in {root} (no --metadata CSV was given)" in err


# --------------------------------------------------------------------------- signals


def _alive_in_session(session: int) -> list[str]:
    """Processes of the session that are still running (zombies excluded: whether they are
    reaped at once depends on the machine's init process)."""
    ps = subprocess.run(["ps", "-s", str(session), "-o", "pid=,stat="], capture_output=True,
                        text=True, check=False)
    return [line for line in ps.stdout.splitlines() if line.split()[1:2] != ["Z"]]


def _default_signals() -> None:
    """In the child: SIGINT and SIGTERM at their defaults, as in a terminal. A test run
    started in the background by a non-interactive shell inherits SIGINT ignored, and a
    Python started so keeps it ignored (it installs KeyboardInterrupt only over the
    default)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_DFL)


def _wait_for_progress(process, deadline: float) -> str:
    """Read stderr until the spectra's bar has ticked at least once."""
    seen = b""
    while time.monotonic() < deadline and process.poll() is None:
        ready, _, _ = select.select([process.stderr], [], [], deadline - time.monotonic())
        if ready:
            seen += os.read(process.stderr.fileno(), 4096)
        if b"LBO spectra" in seen and b"mesh/s]" in seen:
            return seen.decode(errors="replace")
    pytest.fail(f"no progress within the time limit: {seen[-500:]!r}")


@pytest.mark.skipif(sys.platform == "win32" or not hasattr(os, "killpg")
                    or shutil.which("ps") is None, reason="POSIX signals, sessions and ps")
@pytest.mark.parametrize(("signum", "n_jobs", "status", "word"), [
    (getattr(signal, "SIGTERM", None), 2, 143, "terminated"),
    (getattr(signal, "SIGINT", None), 1, 130, "interrupted"),
])
def test_a_signal_during_the_spectra_stops_the_run_and_its_workers(tmp_path, signum, n_jobs,
                                                                   status, word):
    # before (SIGTERM): the process died at once (status -15), leaving the loky workers
    # running, idle, until their timeout, and the task-marker folder in the temp folder
    out = tmp_path / "report"
    process = subprocess.Popen(
        [sys.executable, "-m", "sklearn_gsgw", "demo", "--quick", "--no-figures", "--out",
         str(out), "--n-jobs", str(n_jobs)], cwd=REPO, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, start_new_session=True, preexec_fn=_default_signals)
    try:
        _wait_for_progress(process, time.monotonic() + 60)
        process.send_signal(signum)
        start = time.monotonic()
        rest = process.communicate(timeout=20)[1].decode(errors="replace")
        stopped_after = time.monotonic() - start
        assert process.returncode == status, rest[-500:]
        assert stopped_after < 10
        assert f"gsgw: {word}" in rest and "Traceback" not in rest
        assert not (out / "report.html").exists()
        deadline = time.monotonic() + 5
        while _alive_in_session(process.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _alive_in_session(process.pid) == []
    finally:
        if process.poll() is None or _alive_in_session(process.pid):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def test_a_misspelt_group_column_gets_a_suggestion_from_the_command_line(database, tmp_path,
                                                                         capsys):
    """gsgw checked the columns itself, before run_study's suggestion could be made."""
    root, metadata = database
    assert main(["study", str(root), "--metadata", str(metadata), "--group-column", "Sex",
                 "--covariates", "agee", "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "no column(s) ['Sex', 'agee']" in err
    assert "(did you mean 'sex' for 'Sex', 'age' for 'agee'?)" in err


def test_interrupting_describe_does_not_mention_a_report(monkeypatch, capsys):
    import sklearn_gsgw.cli.entry as entry

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setitem(entry.COMMANDS, "describe", interrupted)
    assert main(["describe", "any.vtk"]) == 130
    assert capsys.readouterr().err.strip() == "gsgw: interrupted"


def test_the_summary_says_what_maps_made_or_why_none(database, tmp_path, capsys):
    """--maps that mapped nothing printed nothing (the reason was only in the report's
    notes), and the maps line did not say how many bone-sides have a significant region."""
    import pandas as pd

    out = tmp_path / "none"
    argv = [a for a in _study_argv(database, out, "--maps") if a != "--quiet"]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert ("maps: none (no bone-side's GPS group test rejects at 0.05 after the Holm "
            "correction; --maps all maps every testable one)") in lines
    out = tmp_path / "all"
    argv = [a for a in _study_argv(database, out, "--maps", "all") if a != "--quiet"]
    assert main(argv) == 0
    stdout = capsys.readouterr().out
    tables = sorted((out / "maps").glob("*_[a-z][a-z][a-z].csv"))
    assert len(tables) == 4
    regions = sum(bool(pd.read_csv(t)["significant"].any()) for t in tables)
    assert (f"maps: 4 bone-side(s) in {out / 'maps'}, {regions} with a significant region "
            "(vertices with corrected p < 0.05)") in stdout.splitlines()


def test_the_maps_line_counts_the_significant_regions_and_names_those_not_mapped():
    from types import SimpleNamespace

    import numpy as np

    from sklearn_gsgw.study.console import maps_line

    record = {"choice": "all", "alpha": 0.05}
    maps = {("R", "cap"): SimpleNamespace(significant=np.array([False, True])),
            ("R", "lun"): SimpleNamespace(significant=np.array([False, False]))}
    result = SimpleNamespace(parameters={"maps": record, "descriptors": ["gsgw"]}, maps=maps,
                             notes=["maps: ham:R not mapped: group(s) M with fewer than 2",
                                    "maps: correspondence checks failed (...): lun:R"])
    assert maps_line(result, "r12/maps") == (
        "maps: 2 bone-side(s) in r12/maps, 1 with a significant region (vertices with "
        "corrected p < 0.05); not mapped: ham:R (the report's notes say why)")
    result.maps = {}
    assert maps_line(result, "r12/maps") == (
        "maps: none; not mapped: ham:R (the report's notes say why)")
    result.parameters = {"descriptors": ["gsgw"]}  # no --maps
    assert maps_line(result, "r12/maps") == ""
