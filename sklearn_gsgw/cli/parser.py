"""The ``gsgw`` argparse parser: its commands, their options, the option types and the help.

The option types turn an option's text into the value the command passes on (a positive
integer, ``-1`` for all cores, a list of names, a regular expression, a ``BONE:SIDE``
pair, the descriptors, the maps), or raise :class:`argparse.ArgumentTypeError`, which
argparse reports as a usage error (exit status 2). The help texts are those that
``gsgw --help`` and ``gsgw COMMAND --help`` print; ``gsgw study --help`` ends with
examples, among them the ``--pattern`` of 3D Slicer's model exports
(:data:`SLICER_PATTERN`).
"""

from __future__ import annotations

import argparse
import re
import textwrap
from pathlib import Path

from .._version import __version__
from ..stats import STATISTICS
from ..study.features import check_descriptors
from ..study.group_tests import TESTS
from ..study.maps import check_maps
from ..study.names import DEFAULT_DESCRIPTORS, DESCRIPTORS
from ..study.parameters import ON_ERROR
from ..study.sides import POOLED

PROG = "gsgw"
#: The ``--pattern`` of 3D Slicer's model exports, <subject>_<L|R>_<Bone>_Mesh[<n>].vtk.
SLICER_PATTERN = r"(?P<subject>\w+)_(?P<side>[LR])_(?P<bone>\w+)_Mesh\d*\.vtk"


def _checked_int(text: str, expected: str, accept) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not accept(value):
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    return _checked_int(text, "a positive integer", lambda value: value >= 1)


def _n_components(text: str) -> int | str:
    if text.strip().lower() == "auto":
        return "auto"
    return _checked_int(text, "a positive integer or auto", lambda value: value >= 1)


def _n_jobs(text: str) -> int:
    return _checked_int(text, "a positive integer or -1 (all cores)",
                        lambda value: value >= 1 or value == -1)


def _descriptor_list(text: str) -> tuple[str, ...]:
    try:
        return check_descriptors(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _name_list(text: str) -> tuple[str, ...]:
    names = tuple(dict.fromkeys(k.strip() for k in text.split(",") if k.strip()))
    if not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}")
    return names


def _sides(text: str) -> tuple[str, ...]:
    """``--sides``: a list of sides, or ``pooled`` alone."""
    names = _name_list(text)
    if POOLED in (n.lower() for n in names):
        if len(names) > 1:
            raise argparse.ArgumentTypeError(f"'{POOLED}' pools all sides and stands alone, "
                                             f"got {text!r}")
        return (POOLED,)
    return names


def _regex(text: str) -> str:
    try:
        re.compile(text)
    except re.error as exc:
        raise argparse.ArgumentTypeError(
            f"not a valid regular expression ({exc}): {text!r}") from None
    return text


def _bone_side(text: str):
    """``"ham:R"`` -> ``("R", "ham")`` (run_study's (side, bone)); ``"none"`` -> None,
    ``"auto"`` as it is."""
    if text.strip().lower() in ("none", "auto"):
        return None if text.strip().lower() == "none" else "auto"
    bone, _, side = text.rpartition(":")
    if not bone.strip() or not side.strip():
        raise argparse.ArgumentTypeError(f"expected BONE:SIDE (e.g. ham:R), auto or none, "
                                         f"got {text!r}")
    return side.strip(), bone.strip()


def _maps(text: str):
    try:
        return check_maps(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_run_options(parser: argparse.ArgumentParser, *, default_out: str) -> None:
    parser.add_argument("--out", type=Path, default=Path(default_out), metavar="DIR",
                        help=f"folder for report.md, report.html, CSV files and figures "
                             f"(default: {default_out})")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace a report already in --out (refused otherwise)")
    parser.add_argument("--n-permutations", type=_positive_int, default=None, metavar="N",
                        help="label permutations per test (default: 1000)")
    parser.add_argument("--n-jobs", type=_n_jobs, default=-1, metavar="N",
                        help="parallel worker processes for the spectra; -1 = all cores "
                             "(default: -1)")
    parser.add_argument("--n-components", type=_n_components, default="auto", metavar="N",
                        help="PCA components before each test, capped at n - g - c and the "
                             "rank (default: auto, the most up to 10 whose MANOVA F keeps 5 "
                             "denominator degrees of freedom: 10 for 20 subjects, 4 for 5 + "
                             "5; the paper's 18 leaves 20 subjects one residual degree of "
                             "freedom and almost no power)")
    parser.add_argument("--seed", type=int, default=0, metavar="N",
                        help="random seed of the permutation tests (default: 0)")
    parser.add_argument("--sensitivity", type=_bone_side, default="auto", metavar="BONE:SIDE",
                        help="bone-side of the parameter-sensitivity grid, e.g. ham:R or "
                             "hamate:right (one not in the data is refused before the run), "
                             "or none (default: auto, the right hamate when testable, as in "
                             "the paper, else the first testable bone-side)")
    parser.add_argument("--maps", type=_maps, nargs="?", const="significant", default=None,
                        metavar="WHICH",
                        help="also map where the groups differ on each bone (dense "
                             "correspondence, vertex-wise test, shape model): maps/<side>_"
                             "<bone>.vtp/.vtk/.csv, figures and a 3-D view; WHICH is "
                             "significant (the default: the bone-sides whose group test "
                             "rejects after correction), all, or BONE:SIDE pairs such as "
                             "cap:R,lunate:left (a bone by code or name, as in --bones)")
    parser.add_argument("--no-figures", action="store_true",
                        help="write tables only, without the PNG figures")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bars, stage lines or summary (warnings and errors "
                             "are still shown on stderr)")


def _add_demo(commands) -> None:
    demo = commands.add_parser(
        "demo", help="run the full study on the embedded synthetic cohort",
        description="Run the population study on make_carpal_cohort(): 20 subjects (10 F, "
                    "10 M) x 9 bones x 2 wrists = 360 meshes of 1,502 vertices, and write "
                    "the report.")
    _add_run_options(demo, default_out="gsgw-demo")
    demo.add_argument("--quick", action="store_true",
                      help="a fast smoke run: 502-vertex meshes, 199 permutations and a "
                           "3 x 3 sensitivity grid (not the paper's setting)")


def _add_study_data(study_parser) -> None:
    """The options that say where the meshes and the groups come from."""
    study_parser.add_argument("data", type=Path, metavar="DATA",
                              help="database folder, pattern folder, or manifest .csv")
    study_parser.add_argument(
        "--metadata", type=Path, default=None, metavar="CSV",
        help="CSV with a 'subject' column and the group column (optional for a manifest "
             "that has the group column)")
    study_parser.add_argument(
        "--pattern", type=_regex, default=None, metavar="REGEX",
        help="regular expression matched in full by the file names, with named groups "
             "subject, bone and side (the examples below show the one of 3D Slicer exports); "
             "the mesh files that do not match are named at the start")
    study_parser.add_argument("--strict", action="store_true",
                              help="refuse mesh files in DATA that --pattern (or the database "
                                   "layout) does not match, instead of naming them")
    study_parser.add_argument("--sides", type=_sides, default=None, metavar="LIST",
                              help="sides to study, e.g. R or L,R (default: all present), or "
                                   "'pooled': left bones mirrored onto the right (x -> -x) and "
                                   "each bone tested across all subjects, for cohorts scanned "
                                   "on different sides")
    study_parser.add_argument("--bones", type=_name_list, default=None, metavar="LIST",
                              help="bones to study by code or name, e.g. cap,lunate,radius "
                                   "(cap selects Capitate files and capitate cap files; "
                                   "default: all present)")
    study_parser.add_argument("--group-column", default="sex", metavar="NAME",
                              help="metadata column that defines the groups, two or more of "
                                   "any type (default: sex)")
    study_parser.add_argument("--covariates", type=_name_list, default=None, metavar="LIST",
                              help="metadata columns tested before the group, e.g. age,height "
                                   "(model shape ~ age + height + group); with --sides pooled, "
                                   "side is the side scanned")


def _add_study_model(study_parser) -> None:
    """The options of the descriptors and the tests."""
    study_parser.add_argument("--test", default="manova", choices=TESTS,
                              help="MANOVA after PCA, or PERMANOVA on the descriptors without "
                                   "PCA (default: manova)")
    study_parser.add_argument("--on-error", default="fail", choices=ON_ERROR,
                              help="a mesh that cannot be read or solved: stop with its error "
                                   "(fail), or leave it out and list it in the report and "
                                   "skipped.csv (skip) (default: fail)")
    study_parser.add_argument("--repair", action="store_true",
                              help="repair mesh defects (duplicate vertices or triangles, "
                                   "zero-area triangles, fins, extra components) before the "
                                   "spectra; every repair is listed in the report and "
                                   "meshes.csv")
    study_parser.add_argument("--allow-duplicate-meshes", action="store_true",
                              help="let rows with identical meshes run (listed in the notes); "
                                   "by default they are refused as one scan counted twice")
    _add_run_options(study_parser, default_out="gsgw-study")
    study_parser.add_argument(
        "--descriptors", type=_descriptor_list, default=DEFAULT_DESCRIPTORS, metavar="LIST",
        help=f"comma-separated descriptors to test, from {', '.join(DESCRIPTORS)} "
             f"(default: {','.join(DEFAULT_DESCRIPTORS)})")
    study_parser.add_argument("--n-eigs", type=_positive_int, default=31, metavar="K",
                              help="Laplace-Beltrami eigenpairs per mesh, including 0 "
                                   "(default: 31)")
    study_parser.add_argument("--resolution", type=_positive_int, default=30, metavar="R",
                              help="GSGW resolution R, giving (R+1)(R+2)/2-1 features "
                                   "(default: 30)")
    study_parser.add_argument("--statistic", default="wilks", choices=STATISTICS,
                              help="MANOVA statistic (default: wilks)")
    study_parser.add_argument("--cache", type=Path, default=None, metavar="DIR",
                              help="joblib cache folder for the spectra, reused across runs "
                                   "(also those of an interrupted run); about 8 x vertices x "
                                   "(K + 1) bytes per mesh")


_STUDY_DESCRIPTION = (
    "Run the population study on DATA, one of: a folder in the wrist-database layout "
    "DATA/<subject>/{LeftIV,RightIV}/<subject>_<bone>_<L|R>.iv (any subset of the side "
    "folders); a folder of mesh files in any supported format whose names match --pattern; "
    "or a manifest .csv with columns path, subject, bone, side and metadata columns. Groups "
    "come from --metadata or the manifest.")

_STUDY_EXAMPLES = f"""examples:
  3D Slicer exports (ControlSample1_R_Capitate_Mesh.vtk, ..._Lunate_Mesh2.vtk):
    gsgw study meshes/ --metadata subjects.csv \\
        --pattern '{SLICER_PATTERN}'
  subjects scanned on different sides, a mesh with a duplicate triangle:
    gsgw study meshes/ --metadata subjects.csv --pattern ... --sides pooled --repair
  the wrist-bone database layout, two bones by code or name:
    gsgw study wrist/ --metadata subjects.csv --bones cap,lunate --out report/
"""


def _add_study(commands) -> None:
    study_parser = commands.add_parser(
        "study", help="run the study on your meshes (database folder, pattern or manifest)",
        description=textwrap.fill(_STUDY_DESCRIPTION, width=80), epilog=_STUDY_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_study_data(study_parser)
    _add_study_model(study_parser)


def _add_describe(commands) -> None:
    describe = commands.add_parser(
        "describe", help="check one mesh file and print its spectrum and GSGW",
        description="Print the mesh check report, the first Laplace-Beltrami eigenvalues and "
                    "the GSGW signature of one mesh file.")
    describe.add_argument("mesh", type=Path, metavar="MESH",
                          help="mesh file (.iv, .vtk, .vtp, .stl, .obj, .off, .ply)")
    describe.add_argument("--n-eigs", type=_positive_int, default=31, metavar="K",
                          help="eigenpairs to compute (default: 31)")
    describe.add_argument("--resolution", type=_positive_int, default=30, metavar="R",
                          help="GSGW resolution (default: 30)")
    describe.add_argument("--repair", action="store_true",
                          help="repair mesh defects instead of stopping at them")
    describe.add_argument("--out", type=Path, default=None, metavar="FILE",
                          help="write the mesh (repaired, with --repair) to FILE; its suffix "
                               "picks the format (.vtk, .vtp, .ply, .stl, .obj, .off)")
    describe.add_argument("--save", type=Path, default=None, metavar="CSV",
                          help="also write the full GSGW vector (feature, value) to CSV")
    describe.add_argument("--template", type=Path, default=None, metavar="MESH",
                          help="also map this template onto the mesh and print the "
                               "correspondence checks (residual, ambiguity, orientation, "
                               "coverage), e.g. a study's maps/right_cap.vtp")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Spectral shape analysis of bone surfaces: the GSGW population study of "
                    "Masoumi & Hamza (MANOVA and permutation tests per bone and wrist side).")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_demo(commands)
    _add_study(commands)
    _add_describe(commands)
    return parser
