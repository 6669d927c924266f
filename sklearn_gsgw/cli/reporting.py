"""What ``gsgw demo`` and ``gsgw study`` share: run the study on a mesh table and report it.

:func:`run_and_report` checks the report folder before the run, prints the stage lines
(on stderr, with the progress bars; none with ``--quiet``), calls
:func:`~sklearn_gsgw.study.run_study` and :func:`~sklearn_gsgw.study.write_report`,
prints the summary (one table of p-values per side, the timings, the report's path) on
stdout, and names the meshes that were repaired or left out on stderr. A run that stops
(:class:`~sklearn_gsgw.study.StudyAbortedError`) still writes what it had found into
``--out`` and becomes a :class:`ValueError` that names those files.
"""

from __future__ import annotations

import sys
import time

import pandas as pd

from .. import study
from ..study.aborts import StudyAbortedError
from ..study.console import (
    maps_line,
    repaired_lines,
    say,
    skipped_lines,
    unmatched_line,
    write_abort_files,
)
from ..study.names import side_label
from ..study.report import check_report_folder, format_pvalue
from .parser import PROG


def run_and_report(table, args, **study_options) -> int:
    check_report_folder(args.out, overwrite=args.overwrite, writable=True,  # before the run
                        overwrite_hint=f"{PROG} {args.command} --overwrite")
    verbose = 0 if args.quiet else 1
    unmatched = unmatched_line(table, getattr(args, "data", None), getattr(args, "pattern", None))
    if unmatched and args.quiet:
        say(f"{PROG}: warning: {unmatched}", sys.stderr)
    _status(args, _cohort_line(table, unmatched))
    table.attrs["timings"] = _timings_before(args)
    try:
        result = study.run_study(table, n_jobs=args.n_jobs, random_state=args.seed,
                                 verbose=verbose, sensitivity=args.sensitivity,
                                 maps=args.maps, **study_options)
    except StudyAbortedError as exc:
        raise _aborted(exc, table, args) from None
    _status(args, f"writing the report{'' if args.no_figures else ' and its figures'} "
                  f"to {args.out}")
    files = study.write_report(result, args.out, figures=not args.no_figures,
                               overwrite=args.overwrite)
    if not args.quiet:
        _print_summary(result, files)
        for line in repaired_lines(PROG, result.meshes, files["meshes.csv"]):
            say(line, sys.stderr)
    for line in skipped_lines(PROG, result.skipped, len(table),
                              f"all are listed in {files['skipped.csv']}"):
        say(line, sys.stderr)
    return 0


def _timings_before(args) -> dict:
    """The stages before the study: Python's imports (``start-up``, when ``gsgw`` is the
    process's command) and ``loading`` (the options, the table, its checks)."""
    before = {} if args.startup is None else {"start-up": args.startup}
    return {**before, "loading": time.perf_counter() - args.started}


def _aborted(exc: StudyAbortedError, table, args) -> ValueError:
    """Write what the stopped run had found into --out, summarize the meshes it had left
    out on stderr, and return the error to report, naming the files."""
    files = write_abort_files(exc, args.out)
    where = (f"all are listed in {files['skipped.csv']}" if "skipped.csv" in files
             else "the run stopped before the report")
    for line in skipped_lines(PROG, exc.skipped, len(table), where):
        say(line, sys.stderr)
    message = str(exc)
    if "not_tested.csv" in files:
        message += f"; the reason of each bone-side is in {files['not_tested.csv']}"
    if "meshes.csv" in files:
        message += f"; every mesh is listed in {files['meshes.csv']}"
    return ValueError(message)


def _status(args, text: str) -> None:
    """A stage of the run, on stderr with the progress bars (nothing with --quiet)."""
    if not args.quiet:
        say(f"{PROG}: {text}", sys.stderr)


def _cohort_line(table, unmatched: str = "") -> str:
    """What the run is about to process: meshes, subjects, bones and sides, and the mesh
    files of DATA it leaves out. It comes before run_study's checks of the table and the
    options, which may still refuse the run, so it says that they come first."""
    counts = {column: table[column].nunique() for column in ("subject", "bone", "side")
              if column in table.columns}
    what = ", ".join(f"{n} {column}{'s' if n != 1 else ''}" for column, n in counts.items())
    meshes = f"{len(table)} mesh{'es' if len(table) != 1 else ''}"
    left_out = f"; {unmatched}" if unmatched else ""
    return (f"{meshes} ({what}){left_out}; checking the table, then computing the spectra "
            "and the tests")


def _pvalue_cells(table: pd.DataFrame) -> pd.DataFrame:
    """One column per descriptor, each cell its tests' p-values joined, as in the title
    (``"8.4e-04 / 0.005"`` for MANOVA p / permutation p)."""
    descriptors = dict.fromkeys(table.columns.get_level_values(0))
    return pd.DataFrame({d: [" / ".join(map(format_pvalue, row)) for row in table[d].to_numpy()]
                         for d in descriptors}, index=table.index)


def _print_summary(result, files) -> None:
    for side, table in result.tables.items():
        tests = " / ".join(dict.fromkeys(table.columns.get_level_values(1)))
        say(f"\n{side_label(side)} ({tests})")
        say(_pvalue_cells(table).to_string())
    timing = ", ".join(f"{k} {v:.1f} s" for k, v in files.timings.items())
    say(f"\ntimings: {timing}")
    line = maps_line(result, files["report.html"].parent / "maps")
    if line:
        say(line)
    say(f"report: {files['report.html']}")
