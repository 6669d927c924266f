"""``gsgw`` on the inputs a new user has: 3D Slicer exports, one-sided scans, a defective
CT mesh, files that do not match, odd file names, a subject listed twice, and a pipe."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sklearn_gsgw.cli import main
from sklearn_gsgw.cli.parser import SLICER_PATTERN
from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.io import load_mesh, save_mesh
from sklearn_gsgw.mesh import TriMesh, check_mesh, validate_mesh
from tests.helpers.cohorts import write_database, write_mesh_iv
from tests.helpers.shared_data import REAL_MESHES, shared_mesh_path
from tests.helpers.study_settings import GSGW_GPS_STUDY_ARGV

REPO_ROOT = Path(__file__).resolve().parents[2]
SLICER_NAMES = {"ControlSample1_R_Capitate_Mesh.vtk": ("ControlSample1", "R", "Capitate"),
                "ControlSample1_R_Lunate_Mesh2.vtk": ("ControlSample1", "R", "Lunate"),
                "Patient_07_L_Ulna_Mesh.vtk": ("Patient_07", "L", "Ulna")}
BONE_NAMES = {"cap": "Capitate", "lun": "Lunate"}


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def with_defects(mesh: TriMesh) -> TriMesh:
    """``mesh`` plus a copy of triangle 20 and a fin on the edge of triangle 10's first two
    corners (a new vertex off the surface): a duplicate triangle and a non-manifold edge."""
    a, b, c = mesh.faces[10]
    tip = mesh.vertices[[a, b]].mean(axis=0) + 0.5 * (mesh.vertices[c] - mesh.vertices[a])
    return TriMesh(np.vstack([mesh.vertices, tip]),
                   np.vstack([mesh.faces, mesh.faces[20], [a, b, len(mesh.vertices)]]))


def slicer_folder(root: Path, table: pd.DataFrame) -> Path:
    """Write ``table`` as 3D Slicer exports, <subject>_<side>_<Bone>_Mesh.vtk, and a
    metadata CSV beside the folder; returns the CSV."""
    root.mkdir(parents=True, exist_ok=True)
    for row in table.itertuples(index=False):
        save_mesh(row.mesh, root / f"{row.subject}_{row.side}_{BONE_NAMES[row.bone]}_Mesh.vtk")
    metadata = root.parent / "subjects.csv"
    table[["subject", "sex"]].drop_duplicates().to_csv(metadata, index=False)
    return metadata


@pytest.fixture(scope="module")
def one_sided(tmp_path_factory):
    """4 subjects (2 F, 2 M) as Slicer exports: 90001 (F) and 90003 (M) scanned on the left,
    90002 and 90004 on the right, capitate and lunate."""
    cohort = make_carpal_cohort(n_female=2, n_male=2, n_vertices=102, bones=["cap", "lun"])
    left = cohort["subject"].isin(["90001", "90003"])
    table = cohort[np.where(cohort["side"] == "L", left, ~left)]
    root = tmp_path_factory.mktemp("slicer") / "meshes"
    return root, slicer_folder(root, table)


# --------------------------------------------------------------------------- patterns


def _readme_pattern() -> str:
    text = (REPO_ROOT / "README.md").read_text(encoding="utf-8")
    return re.search(r"--pattern '([^']+)'", text).group(1)


@pytest.mark.parametrize("source", ["help", "readme"])
def test_the_documented_patterns_match_slicer_exports(source, capsys):
    if source == "help":
        code, out, _ = run(["study", "--help"], capsys)
        assert code == 0
        pattern = re.search(r"--pattern '([^']+)'", out).group(1)  # on one line, to copy
        assert pattern == SLICER_PATTERN
    else:
        pattern = _readme_pattern()
    regex = re.compile(pattern)
    for name, (subject, side, bone) in SLICER_NAMES.items():
        match = regex.fullmatch(name)
        assert match is not None, (source, name)
        assert (match["subject"], match["side"], match["bone"]) == (subject, side, bone)
    assert regex.fullmatch("14819_cap_R.iv") is None


# --------------------------------------------------------------------------- pooled sides


def test_a_one_sided_cohort_stops_with_one_line_naming_sides_pooled(one_sided, tmp_path,
                                                                     capsys):
    root, metadata = one_sided
    out = tmp_path / "report"
    code, _, err = run(["study", root, "--pattern", SLICER_PATTERN, "--metadata", metadata,
                        "--out", out, "--quiet", *GSGW_GPS_STUDY_ARGV], capsys)
    assert code == 1
    assert err.count("\n") == 1 and err.startswith("gsgw: error: no bone-side can be tested: ")
    assert "pass sides='pooled' (gsgw study --sides pooled)" in err
    assert f"the reason of each bone-side is in {out / 'not_tested.csv'}" in err
    assert len(err) < 500
    untested = pd.read_csv(out / "not_tested.csv")
    assert len(untested) == 4 and untested["reason"].str.contains("fewer than 2").all()
    assert not (out / "report.html").exists()


def test_a_pooled_study_of_a_one_sided_cohort_exits_0(one_sided, tmp_path, capsys):
    root, metadata = one_sided
    out = tmp_path / "report"
    code, stdout, err = run(["study", root, "--pattern", SLICER_PATTERN, "--metadata", metadata,
                             "--out", out, "--sides", "pooled", "--bones", "cap,lunate",
                             *GSGW_GPS_STUDY_ARGV], capsys)
    assert code == 0, err
    results = pd.read_csv(out / "results.csv")
    assert set(results["side"]) == {"pooled"} and set(results["bone"]) == {"capitate", "lunate"}
    assert set(results["group_sizes"]) == {"F:2;M:2"} and results["manova_p"].notna().all()
    meshes = pd.read_csv(out / "meshes.csv")
    assert meshes.groupby("side")["mirrored"].all().to_dict() == {"L": True, "R": False}
    assert (out / "table_pooled.csv").is_file()
    assert "Both wrists (left mirrored onto right)" in stdout
    assert "left bones mirrored onto the right (x → −x" in (out / "report.md").read_text()
    code, _, err = run(["study", root, "--sides", "pooled,L", "--pattern", SLICER_PATTERN],
                       capsys)
    assert code == 2 and "'pooled' pools all sides and stands alone" in err


def test_a_manifest_side_pooled_is_refused_with_the_route(tmp_path, capsys):
    mesh = tmp_path / "a.iv"
    write_mesh_iv(mesh, make_carpal_cohort(n_female=1, n_male=0, n_vertices=102,
                                      bones=["lun"])["mesh"].iloc[0])
    manifest = tmp_path / "cohort.csv"
    manifest.write_text("path,subject,bone,side,sex\na.iv,1,lun,pooled,F\n")
    code, _, err = run(["study", manifest, "--quiet", "--out", tmp_path / "o"], capsys)
    assert code == 1
    assert "side(s) that are neither left nor right (L/R/left/right): line 2 ('pooled')" in err
    assert "keep L/R here and pass --sides pooled (run_study(sides='pooled'))" in err


# --------------------------------------------------------------------------- repair


def _repair_cohort(root: Path, mesh: TriMesh) -> Path:
    """Four right 'Ulna' exports: the first with a duplicate triangle and a fin, the others
    scaled, jittered copies (2 groups of 2); returns the metadata CSV."""
    rng = np.random.default_rng(0)
    root.mkdir(parents=True)
    subjects = ["Ctrl1", "Ctrl2", "Pat1", "Pat2"]
    for k, subject in enumerate(subjects):
        copy = mesh.with_vertices(mesh.vertices * (1 + 0.04 * k)
                                  + rng.normal(scale=1e-3, size=mesh.vertices.shape))
        save_mesh(with_defects(copy) if k == 0 else copy, root / f"{subject}_R_Ulna_Mesh.vtk")
    metadata = root.parent / "groups.csv"
    pd.DataFrame({"subject": subjects, "group": ["c", "c", "p", "p"]}).to_csv(metadata,
                                                                             index=False)
    return metadata


def _check_repair_route(mesh: TriMesh, tmp_path, capsys):
    root = tmp_path / "meshes"
    metadata = _repair_cohort(root, mesh)
    out = tmp_path / "report"
    common = ["study", root, "--pattern", SLICER_PATTERN, "--metadata", metadata,
              "--group-column", "group", "--out", out, "--quiet", *GSGW_GPS_STUDY_ARGV]
    code, _, err = run(common, capsys)
    assert code == 1 and "Ctrl1_R_Ulna_Mesh.vtk: 1 duplicate triangle, 1 non-manifold edge" in err
    assert "gsgw study --repair" in err and "gsgw describe FILE --repair --out" in err
    code, _, err = run([*common, "--repair"], capsys)
    assert code == 0, err
    meshes = pd.read_csv(out / "meshes.csv", keep_default_na=False)
    a, b = sorted(mesh.faces[10][:2])
    assert meshes["repairs"].iloc[0].startswith(
        f"1 duplicate triangle removed, 1 fin triangle removed at edge ({a}, {b})")
    assert meshes["repairs"].iloc[1:].eq("").all() and meshes["status"].eq("used").all()
    assert meshes["n_faces"].iloc[0] == mesh.n_faces
    assert "1 fin triangle removed" in (out / "report.html").read_text()
    # the same repair written to a file, which the readers load and check_mesh accepts
    fixed = tmp_path / "fixed.vtk"
    source = root / "Ctrl1_R_Ulna_Mesh.vtk"
    code, stdout, err = run(["describe", source, "--repair", "--out", fixed, "--n-eigs", "5",
                             "--resolution", "3"], capsys)
    assert code == 0, err
    assert stdout.count("duplicate triangle") == 2  # found once, then removed
    assert "found:" not in stdout and f"mesh written to {fixed}" in stdout
    again = load_mesh(fixed)
    checked, report = check_mesh(again)
    assert checked is again and report.is_valid
    assert (again.n_vertices, again.n_faces) == (mesh.n_vertices, mesh.n_faces)
    code, _, err = run(["describe", source, "--n-eigs", "5"], capsys)
    assert code == 1 and "pass --repair to repair them (and --out FIXED.vtk" in err
    code, _, err = run(["describe", fixed, "--out", fixed, "--n-eigs", "5"], capsys)
    assert code == 1 and "--out is the input file" in err


@pytest.mark.shared_data
def test_a_real_ct_mesh_with_a_duplicate_triangle_and_a_fin_runs_under_repair(tmp_path,
                                                                                capsys):
    path = shared_mesh_path("ControlSample1_R_Ulna_Mesh.vtk")
    mesh = load_mesh(path)
    assert (mesh.n_vertices, mesh.n_faces) == REAL_MESHES[path.name]
    _check_repair_route(mesh, tmp_path, capsys)


def test_a_synthetic_mesh_with_a_duplicate_triangle_and_a_fin_runs_under_repair(tmp_path,
                                                                                 capsys):
    mesh = make_carpal_cohort(n_female=1, n_male=0, n_vertices=302, bones=["lun"])["mesh"][0]
    assert validate_mesh(with_defects(mesh)).problem_summary() == (
        "1 duplicate triangle, 1 non-manifold edge (shared by more than 2 triangles)")
    _check_repair_route(mesh, tmp_path, capsys)


# --------------------------------------------------------------------------- files said aloud


def test_the_start_line_names_the_mesh_files_that_do_not_match(one_sided, tmp_path, capsys):
    root, metadata = one_sided
    extra = tmp_path / "meshes"
    extra.mkdir()
    for name in os.listdir(root):
        (extra / name).write_bytes((root / name).read_bytes())
    write_mesh_iv(extra / "14819_cap_R.iv", load_mesh(root / "90002_R_Capitate_Mesh.vtk"))
    (extra / "README.txt").write_text("exported from 3D Slicer")
    argv = ["study", extra, "--pattern", SLICER_PATTERN, "--metadata", metadata, "--sides",
            "pooled", "--out", tmp_path / "report", *GSGW_GPS_STUDY_ARGV]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    start = next(line for line in err.splitlines() if "computing the spectra" in line)
    assert start == (f"gsgw: 8 meshes (4 subjects, 2 bones, 2 sides); 1 mesh file(s) under "
                     f"{extra} do not match --pattern and are not studied: 14819_cap_R.iv "
                     "(--strict refuses them); checking the table, then computing the "
                     "spectra and the tests")
    code, _, err = run([*argv, "--strict", "--overwrite"], capsys)
    assert code == 1 and "1 mesh file name(s) do not match pattern" in err
    assert err.rstrip().endswith("(strict): 14819_cap_R.iv")


def test_bone_codes_select_anatomical_names_and_back(tmp_path, capsys):
    cohort = make_carpal_cohort(n_female=2, n_male=2, n_vertices=102, bones=["cap", "lun"])
    right = cohort[cohort["side"] == "R"]
    metadata = write_database(tmp_path / "db", right)  # files say cap, lun
    code, _, err = run(["study", tmp_path / "db", "--metadata", metadata, "--bones",
                        "Capitate", "--out", tmp_path / "a", "--quiet", *GSGW_GPS_STUDY_ARGV],
                       capsys)
    assert code == 0, err
    assert set(pd.read_csv(tmp_path / "a" / "results.csv")["bone"]) == {"cap"}
    slicer = slicer_folder(tmp_path / "slicer" / "meshes", right)  # files say Capitate, Lunate
    code, _, err = run(["study", tmp_path / "slicer" / "meshes", "--pattern", SLICER_PATTERN,
                        "--metadata", slicer, "--bones", "cap", "--out", tmp_path / "b",
                        "--quiet", *GSGW_GPS_STUDY_ARGV], capsys)
    assert code == 0, err
    assert set(pd.read_csv(tmp_path / "b" / "results.csv")["bone"]) == {"capitate"}


def test_a_stopped_run_lists_the_meshes_it_had_skipped(tmp_path, capsys):
    cohort = make_carpal_cohort(n_female=2, n_male=2, n_vertices=102, bones=["lun"])
    metadata = write_database(tmp_path / "db", cohort[cohort["side"] == "R"])
    victim = sorted((tmp_path / "db").rglob("*.iv"))[0]
    victim.write_text("#Inventor V2.1 ascii\n\nSeparator {\n")
    out = tmp_path / "report"
    code, _, err = run(["study", tmp_path / "db", "--metadata", metadata, "--on-error", "skip",
                        "--out", out, "--quiet", *GSGW_GPS_STUDY_ARGV], capsys)
    assert code == 1
    lines = err.splitlines()
    assert lines[0] == (f"gsgw: warning: 1 of 4 meshes could not be read or solved and were "
                        f"left out; all are listed in {out / 'skipped.csv'}")
    assert lines[1].startswith(f"  {victim}: ")
    assert lines[-1].startswith("gsgw: error: no bone-side can be tested after leaving out the "
                                "meshes that could not be read or solved")
    assert pd.read_csv(out / "skipped.csv")["path"].tolist() == [str(victim)]
    assert pd.read_csv(out / "meshes.csv")["status"].tolist() == ["skipped"] + ["used"] * 3


def test_a_non_utf8_file_name_survives_into_every_output(tmp_path, capsys):
    """A broken, matching file named with the byte 0xE9 (latin-1): before, the run ended
    with "'utf-8' codec can't encode character '\\udce9'", only results.csv written."""
    cohort = make_carpal_cohort(n_female=3, n_male=3, n_vertices=102, bones=["cap"])
    cohort = cohort[cohort["side"] == "R"]
    root = tmp_path / "meshes"
    root.mkdir()
    for row in cohort.iloc[1:].itertuples():
        save_mesh(row.mesh, root / f"{row.subject}_cap_R.vtk")
    bad = os.fsencode(root) + b"/90001_cap_R\xe9.vtk"
    with open(bad, "wb") as handle:
        handle.write(b"# vtk DataFile Version 4.2\ntruncated\n")
    metadata = tmp_path / "subjects.csv"
    cohort[["subject", "sex"]].to_csv(metadata, index=False)
    out = tmp_path / "report"
    code, stdout, err = run(["study", root, "--pattern", r"(?P<subject>\d+)_(?P<bone>[a-z]+)_"
                             r"(?P<side>[LR]).*\.vtk", "--metadata", metadata, "--on-error",
                             "skip", "--out", out, *GSGW_GPS_STUDY_ARGV], capsys)
    assert code == 0, err
    shown = os.fsdecode(bad).encode("utf-8", "surrogateescape").decode("utf-8", "replace")
    assert f"  {shown}: " in err  # the file named on stderr, U+FFFD for the odd byte
    assert (out / "report.html").is_file() and "report:" in stdout
    skipped = pd.read_csv(out / "skipped.csv", encoding_errors="surrogateescape")
    assert os.fsencode(skipped["path"].item()) == bad  # the name that opens the file
    meshes = pd.read_csv(out / "meshes.csv", encoding_errors="surrogateescape")
    assert os.fsencode(meshes["path"].iloc[0]) == bad
    assert "90001_cap_R\ufffd.vtk" in (out / "report.html").read_text(encoding="utf-8")
    assert "90001_cap_R\ufffd.vtk" in (out / "report.md").read_text(encoding="utf-8")


def test_one_subject_listed_under_two_ids_is_refused_from_the_command_line(tmp_path, capsys):
    cohort = make_carpal_cohort(n_female=2, n_male=2, n_vertices=102, bones=["lun"])
    rows = []
    for row in cohort[cohort["side"] == "R"].itertuples():
        save_mesh(row.mesh, tmp_path / f"{row.subject}.vtk")
        rows.append(f"{row.subject}.vtk,{row.subject},lun,R,{row.sex}")
    rows.append("90002.vtk,090002,lun,R,F")  # the same file under a second ID
    manifest = tmp_path / "cohort.csv"
    manifest.write_text("path,subject,bone,side,sex\n" + "\n".join(rows) + "\n")
    code, _, err = run(["study", manifest, "--out", tmp_path / "a", "--quiet",
                        *GSGW_GPS_STUDY_ARGV], capsys)
    assert code == 1 and err.count("\n") == 1
    assert "2 rows list the same mesh (file content identical)" in err
    assert "subject 090002, Right wrist, Lunate" in err and "subject 90002, Right wrist" in err
    code, _, err = run(["study", manifest, "--out", tmp_path / "b", "--quiet",
                        "--allow-duplicate-meshes", *GSGW_GPS_STUDY_ARGV], capsys)
    assert code == 0, err
    assert "2 rows list the same mesh (mesh content identical; allow_duplicate_meshes=True)" in \
        (tmp_path / "b" / "report.md").read_text()


# --------------------------------------------------------------------------- pipes


def test_a_closed_pipe_ends_describe_quietly(tmp_path):
    """gsgw describe FILE | head -1 ended in "gsgw: error: [Errno 32] Broken pipe"."""
    path = tmp_path / "lunate.iv"
    write_mesh_iv(path, make_carpal_cohort(n_female=1, n_male=0, n_vertices=102,
                                      bones=["lun"])["mesh"].iloc[0])
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT) + os.pathsep
               + os.environ.get("PYTHONPATH", ""))
    process = subprocess.Popen([sys.executable, "-m", "sklearn_gsgw", "describe", str(path),
                                "--n-eigs", "6", "--resolution", "3"], cwd=tmp_path, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()  # the reader is gone before the first line is written
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=120) == 1
    assert stderr == ""


def test_a_missing_covariate_or_group_says_how_to_fix_it(tmp_path, capsys):
    """gsgw study said "covariate 'age' is missing for 1 subject(s): 90003" and no more."""
    for name in "abc":  # the check comes before any mesh is read
        (tmp_path / f"{name}.vtk").write_text("")
    manifest = tmp_path / "cohort.csv"
    manifest.write_text("path,subject,bone,side,sex,age\na.vtk,90001,lun,R,F,30\n"
                        "b.vtk,90002,lun,R,M,31\nc.vtk,90003,lun,R,M,\n")
    code, _, err = run(["study", manifest, "--covariates", "age", "--quiet", "--out",
                        tmp_path / "o"], capsys)
    assert code == 1
    assert err == (f"gsgw: error: covariate 'age' is missing for 1 subject(s): 90003; fill "
                   f"it in {manifest}, delete those subjects' rows from {manifest} or leave "
                   "'age' out of --covariates\n")
    # a value missing in one row of a subject whose other row has it: that row is named
    manifest.write_text("path,subject,bone,side,sex,age\na.vtk,90001,lun,R,F,30\n"
                        "b.vtk,90002,lun,R,M,31\nc.vtk,90002,cap,L,M,\n")
    code, _, err = run(["study", manifest, "--covariates", "age", "--quiet", "--out",
                        tmp_path / "o"], capsys)
    assert code == 1
    assert err == (f"gsgw: error: covariate 'age' is missing for 1 subject(s): 90002 (only "
                   f"its Left wrist, Capitate row); fill it in {manifest}, delete those rows "
                   f"from {manifest} or leave 'age' out of --covariates\n")
    metadata = tmp_path / "subjects.csv"
    metadata.write_text("subject,sex\n90001,F\n90002,\n90003,M\n")
    manifest.write_text("path,subject,bone,side\na.vtk,90001,lun,R\nb.vtk,90002,lun,R\n"
                        "c.vtk,90003,lun,R\n")
    code, _, err = run(["study", manifest, "--metadata", metadata, "--quiet", "--out",
                        tmp_path / "o"], capsys)
    assert code == 1
    assert err == (f"gsgw: error: group column 'sex' is missing for 1 subject(s): 90002; "
                   f"fill it in {metadata}\n")


# --------------------------------------------------------------------------- describe's outputs


def test_describe_checks_where_it_writes_before_it_describes(tmp_path, capsys, monkeypatch):
    """gsgw describe MESH --out missing_folder/x.ply printed the whole report, then failed
    with "the folder missing_folder does not exist"."""
    path = save_mesh(make_carpal_cohort(n_female=1, n_male=0, n_vertices=102,
                                        bones=["lun"])["mesh"].iloc[0], tmp_path / "lunate.ply")
    monkeypatch.chdir(tmp_path)
    missing = Path("missing_folder")
    refusals = {
        ("--out", missing / "x.ply"): "gsgw: error: missing_folder/x.ply: the folder "
                                      "missing_folder does not exist; create it or choose "
                                      "another --out",
        ("--save", missing / "gsgw.csv"): "gsgw: error: missing_folder/gsgw.csv: the folder "
                                          "missing_folder does not exist; create it or "
                                          "choose another --save",
        ("--out", Path("x.xyz")): "gsgw: error: x.xyz: --out cannot write '.xyz'; it writes "
                                  ".vtk, .vtp, .ply, .stl, .obj, .off",
        ("--out", path): f"gsgw: error: {path}: --out is the input file; write the mesh to "
                         "another file",
    }
    for (option, target), message in refusals.items():
        code, out, err = run(["describe", path, option, target, "--n-eigs", "5",
                              "--resolution", "3"], capsys)
        assert (code, out, err.strip()) == (1, "", message)
    assert not missing.exists()
    code, out, err = run(["describe", path, "--out", "x.ply", "--save", "gsgw.csv",
                          "--n-eigs", "5", "--resolution", "3"], capsys)
    assert code == 0, err
    assert "mesh written to x.ply" in out and "GSGW written to gsgw.csv" in out
    assert Path("x.ply").is_file() and Path("gsgw.csv").is_file()


def test_describe_refuses_a_file_in_the_output_path_before_it_describes(tmp_path, capsys):
    path = tmp_path / "lunate.iv"
    write_mesh_iv(path, make_carpal_cohort(n_female=1, n_male=0, n_vertices=102,
                                      bones=["lun"])["mesh"].iloc[0])
    a_file = tmp_path / "notes.txt"
    a_file.write_text("not a folder")
    code, out, err = run(["describe", path, "--out", a_file / "x.ply"], capsys)
    assert (code, out) == (1, "")
    assert f"{a_file}: cannot write the mesh there; choose another --out (" in err
