"""Write a :class:`~sklearn_gsgw.study.StudyResult` as Markdown, CSV, PNG and one HTML page.

Layout of the output folder::

    report.md          tables (n, permutations, smallest p, p-values, effect sizes, the
                       dispersion test; marks explained under each table), methods, notes
    report.html        the same, self-contained: CSS inline, figures as base64 PNG
    results.csv        one row per (side, bone, descriptor) test, all p-values
    skipped.csv        the meshes left out by on_error="skip" (path, subject, bone, side,
                       reason); only the header when none was
    meshes.csv         the QC table: every input mesh, its size, quality, repairs, status
    table_<side>.csv   the paper's table for one side (bones x descriptor x test)
    corrected_<side>.csv  Holm and Benjamini-Hochberg corrected p-values
    pairwise.csv       with three or more groups: every pair of groups per test
    sensitivity.csv    MANOVA p over resolution x number of eigenvalues
    parameters.json    every parameter, the package version and the seed
    figures/*.png      (a) GSGW codes, (b) kernel bank, (c) sensitivity, (d) eigenfunctions,
                       (e) group scores; with maps map_<side>_<bone> and modes_<side>_<bone>
    maps/<side>_<bone>.vtp, .vtk   with maps (run_study(maps=...)): the mean bone with its
                       arrays (:mod:`.map_files`); .csv one row per vertex; _qc.csv the
                       correspondence checks per mesh

Every file is written to a temporary name in its folder and renamed into place
(``os.replace``), and ``report.html`` comes last, so an interrupted run never leaves a
half-written file, nor a ``report.html`` that looks complete. A folder that already holds
a report is refused unless ``overwrite=True``.

The pages are composed by :mod:`.report_pages` (tables in :mod:`.report_tables`, the
methods paragraph in :mod:`.report_methods`, the style in :mod:`.report_style`) and the
figures drawn by :mod:`.report_figures`; this module writes the files.
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import pandas as pd

from .._filesystem import check_writable_folder, os_error, text_bytes
from .map_files import write_map_files
from .mesh_qc import mesh_qc_csv
from .plotting import figure_to_png
from .report_figures import FIGURE_CAPTIONS, make_figures
from .report_maps import make_map_figures
from .report_methods import methods_text
from .report_pages import html_page, html_sections, markdown_page
from .report_style import embedded_image
from .report_tables import format_pvalue
from .result import StudyResult

__all__ = ["ReportFiles", "check_report_folder", "format_pvalue", "make_figures",
           "methods_text", "side_file_suffix", "write_report"]

SIDE_FILES = {"R": "right", "L": "left", "pooled": "pooled"}
#: Files whose presence means that a folder already holds a report.
REPORT_MARKERS = ("report.html", "report.md", "results.csv")
#: How a report is replaced from Python (the hint of a refused folder).
PYTHON_OVERWRITE = "write_report(..., overwrite=True)"
# every file name write_report may write (stale ones are removed on overwrite)
_REPORT_FILES = re.compile(r"(report\.(md|html)|(results|skipped|pairwise|sensitivity|meshes|"
                           r"not_tested)\.csv|"
                           r"parameters\.json|(table|corrected)_[A-Za-z0-9_-]+\.csv|"
                           rf"figures/({'|'.join(FIGURE_CAPTIONS)})\.png|"
                           r"figures/(map|modes)_[A-Za-z0-9_-]+\.png|"
                           r"maps/[A-Za-z0-9_-]+\.(vtp|vtk|csv))")


class ReportFiles(dict):
    """What :func:`write_report` returns: every file written, by short name (a dict of
    str to Path), and, as ``timings``, the run's stage timings with the report's
    ``figures`` and ``writing`` added and in the ``total`` (those that the report shows)."""

    timings: dict

    def __init__(self, files=(), timings=None):
        super().__init__(files)
        self.timings = dict(timings or {})


def report_timings(timings: dict, figures: float, writing: float) -> dict:
    """``timings`` with the report's stages before ``total``, which includes them."""
    stages = {k: v for k, v in timings.items() if k != "total"}
    total = timings.get("total", sum(stages.values()))
    if figures:
        stages["figures"] = figures
    return {**stages, "writing": writing, "total": total + figures + writing}


def _flat(table: pd.DataFrame) -> pd.DataFrame:
    flat = table.copy()
    flat.columns = [" ".join(str(x) for x in c) for c in table.columns]
    return flat


def side_file_suffix(side: str) -> str:
    """``"right"``, ``"left"``, or ``"side_<code>"`` (file-name safe) for another side."""
    return SIDE_FILES.get(side) or "side_" + re.sub(r"[^A-Za-z0-9_-]", "_", str(side))


def _existing_report(out: Path) -> list[str]:
    return [name for name in REPORT_MARKERS if (out / name).exists()]


def _atomic_write(path: Path, payload: bytes) -> None:
    """Write ``payload`` to a temporary name next to ``path``, then rename it into place."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        temporary.write_bytes(payload)
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def _write_error(exc: OSError, path: Path, out: Path) -> OSError:
    """An OSError (same subclass and errno) that names the file and says the report is
    incomplete: without it a full disk read only '[Errno 28] No space left on device'."""
    return os_error(exc, f"{path}: could not be written; the report in {out} is incomplete "
                         "(no report.html): free space or choose another folder, then write "
                         f"it again ({PYTHON_OVERWRITE}, or gsgw study/demo --overwrite)")


def _stale_files(out: Path, written: dict) -> list[Path]:
    """Report files of an earlier run in ``out`` that this run did not write."""
    candidates = [*out.glob("*"), *out.glob("figures/*"), *out.glob("maps/*")]
    return [path for path in candidates if path.is_file()
            and _REPORT_FILES.fullmatch(path.relative_to(out).as_posix())
            and path.relative_to(out).as_posix() not in written]


def check_report_folder(out_dir, *, overwrite: bool = False, writable: bool = False,
                        overwrite_hint: str = PYTHON_OVERWRITE) -> Path:
    """``out_dir`` as a Path if a report may be written there, else a ValueError.

    A folder with ``results.csv`` or ``report.md`` but no ``report.html`` holds an
    incomplete report (a run interrupted while writing it, since ``report.html`` is
    written last); it is refused like a complete one, and the message says so.

    Parameters
    ----------
    out_dir : str or path
    overwrite : bool, default=False
        Whether a report already in the folder may be replaced.
    overwrite_hint : str, default="write_report(..., overwrite=True)"
        How the caller replaces a report, named in the message of a refused folder
        (the command line passes e.g. ``"gsgw study --overwrite"``).
    writable : bool, default=False
        Also check that the folder can be created and a file written in it (a probe
        file, removed at once; folders created for the check are removed again), so
        that a read-only or mistyped location is refused before a long run rather
        than after it.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        If ``out_dir`` is a file, or holds a report (``report.html``, ``report.md`` or
        ``results.csv``) and ``overwrite`` is False.
    OSError
        With ``writable=True``, if the folder cannot be created or written to (a
        read-only file system, no permission, a file in the path), naming the folder.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: is not a folder")
    existing = _existing_report(out) if out.exists() else []
    if existing and not overwrite:
        what = (f"already holds a report ({', '.join(existing)})" if "report.html" in existing
                else f"holds an incomplete report ({', '.join(existing)}, no report.html: "
                     "its run was interrupted)")
        raise ValueError(f"{out}: {what}; choose another folder or replace it with "
                         f"{overwrite_hint}")
    if writable:
        check_writable_folder(out, what="the report", hint="choose another output folder")
    return out


def write_report(result: StudyResult, out_dir, *, figures: bool = True, dpi: int = 100,
                 overwrite: bool = False) -> dict:
    """Write the report files of ``result`` into ``out_dir`` (created if needed).

    Each file is written to a temporary name and renamed into place, ``report.html``
    last; with ``overwrite=True`` the previous ``report.html`` and ``report.md`` are
    removed first and the previous run's other report files that this run does not
    write (e.g. a side no longer present) afterwards, so the folder never mixes two runs
    under a complete-looking report.

    Parameters
    ----------
    result : StudyResult
    out_dir : str or path
    figures : bool, default=True
        Draw and embed the figures (the slowest part of writing).
    dpi : int, default=100
    overwrite : bool, default=False
        Replace a report already in ``out_dir``; without it such a folder is refused.

    Returns
    -------
    ReportFiles
        A dict of every file written, by short name (``"report.md"``,
        ``"table_right.csv"``, ``"figures/kernel_bank.png"``, ...) to its Path; its
        ``timings`` are the stage timings the report shows: the study's, then
        ``figures`` (drawing and rendering) and ``writing`` (the files before the two
        pages), all in ``total``.

    Raises
    ------
    ValueError
        If ``out_dir`` is a file, or already holds a report and ``overwrite`` is False.
    OSError
        If a file cannot be written (a full disk, a read-only folder): the message names
        the file and says that the report is incomplete (``report.html`` is written
        last, so it is absent).

    See Also
    --------
    run_study : The study whose result is written.
    make_figures : The figures, without writing them.
    methods_text : The methods paragraph of the report.

    Examples
    --------
    A small study of synthetic right hamates and capitates, written without the figures
    (the slow part) into a temporary folder:

    >>> import tempfile
    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> from sklearn_gsgw.study import run_study, write_report
    >>> cohort = make_carpal_cohort(4, 4, n_vertices=150, bones=["ham", "cap"])
    >>> cohort = cohort[cohort["side"] == "R"]
    >>> result = run_study(cohort, "sex", descriptors=("gsgw",), n_eigs=11, resolution=5,
    ...                    n_components=3, n_permutations=99, sensitivity=None)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     files = write_report(result, folder, figures=False)
    ...     try:
    ...         write_report(result, folder, figures=False)
    ...     except ValueError as error:
    ...         refused = str(error)
    >>> sorted(files)
    ['corrected_right.csv', 'meshes.csv', 'parameters.json', 'report.html', 'report.md',
     'results.csv', 'skipped.csv', 'table_right.csv']
    >>> "writing" in files.timings and "total" in files.timings
    True
    >>> print(refused.split(": ", 1)[1])  # after the folder's name
    already holds a report (report.html, report.md, results.csv); choose another folder
    or replace it with write_report(..., overwrite=True)
    """
    started = time.perf_counter()
    out = check_report_folder(out_dir, overwrite=overwrite)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("report.html", "report.md"):  # no complete-looking report while writing
        (out / name).unlink(missing_ok=True)
    written = {}

    def save(name, text=None, data=None):
        path = out / name
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            _atomic_write(path, data if data is not None else
                          text_bytes(text, lossless=name.endswith(".csv")))
        except OSError as exc:
            raise _write_error(exc, path, out) from exc
        written[name] = path

    save("results.csv", result.results.to_csv(index=False))
    save("skipped.csv", result.skipped.to_csv(index=False))
    save("meshes.csv", mesh_qc_csv(result))
    for side in result.sides:
        suffix = side_file_suffix(side)
        save(f"table_{suffix}.csv", _flat(result.tables[side]).to_csv())
        save(f"corrected_{suffix}.csv", _flat(result.corrected[side]).to_csv())
    if result.pairwise is not None and not result.pairwise.empty:
        save("pairwise.csv", result.pairwise.to_csv(index=False))
    if result.sensitivity is not None:
        save("sensitivity.csv", result.sensitivity.to_csv())
    if result.maps:
        written.update(write_map_files(result.maps, out, save))
    pngs, images, figure_files, drawing = {}, {}, {}, 0.0
    if figures:
        drawing = time.perf_counter()
        for name, figure in {**make_figures(result), **make_map_figures(result)}.items():
            pngs[name] = figure_to_png(figure, dpi=dpi)
            images[name] = embedded_image(pngs[name])
            figure_files[name] = f"figures/{name}.png"
        drawing = time.perf_counter() - drawing
        for name, path in figure_files.items():
            save(path, data=pngs[name])
    sections = html_sections(result, images)  # the 3-D view of the maps is built here
    timings = report_timings(result.timings, drawing,
                             time.perf_counter() - started - drawing)
    save("parameters.json", json.dumps(dict(result.parameters, timings=timings,
                                            notes=result.notes), indent=2, default=str) + "\n")
    save("report.md", markdown_page(result, figure_files, timings))
    for path in _stale_files(out, written):
        path.unlink()
    save("report.html", html_page(result, images, timings, sections=sections))
    return ReportFiles(written, timings)
