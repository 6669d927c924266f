"""What the ``gsgw`` command prints and writes besides the report: lines that survive any
file name and any terminal, the study's summaries on stderr, and the files of a run that
stopped.

- :func:`say`: one line on a stream, with the undecodable bytes of file names shown as
  U+FFFD and any character the stream cannot encode escaped;
- :func:`sigterm_raises`: SIGTERM raised as :class:`Terminated` while a command runs, so
  that its workers are stopped and its files closed;
- :func:`end_stuck_shutdown`: after an interrupt has been reported, a watchdog that ends
  the process with its exit status if the interpreter's shutdown has not finished within
  :data:`SHUTDOWN_GRACE` seconds;
- :func:`silence_stdout`: after a broken pipe (``gsgw describe m.vtk | head -1``), point
  stdout at the null device so that the interpreter's final flush stays quiet (the
  recipe of the Python documentation's note on SIGPIPE);
- :func:`skipped_lines`, :func:`unmatched_line`, :func:`repaired_lines`,
  :func:`maps_line`: the summaries;
- :func:`described_check`: the mesh check of ``gsgw describe``, its hints in its options;
- :func:`write_abort_files`: ``skipped.csv``, ``meshes.csv`` and ``not_tested.csv`` of a
  :class:`~sklearn_gsgw.study.StudyAbortedError`, next to where the report would have been.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

from .._filesystem import printable, text_bytes
from .._messages import listing
from ..mesh import MeshCheckError, check_mesh
from .names import DESCRIPTORS

__all__ = ["SHUTDOWN_GRACE", "Terminated", "described_check", "end_stuck_shutdown",
           "maps_line", "repaired_lines", "say", "sigterm_raises", "silence_stdout",
           "skipped_lines", "unmatched_line", "write_abort_files"]

#: Items a summary line names before "and k more".
SHOWN = 3

#: Seconds an interrupted run's shutdown (worker processes, temporary folders, the
#: interpreter's exit) may take before :func:`end_stuck_shutdown` ends the process.
SHUTDOWN_GRACE = 10.0


def say(text: str, stream=None) -> None:
    """Print ``text`` on ``stream`` (default: stdout) whatever file names it holds."""
    stream = sys.stdout if stream is None else stream
    text = printable(str(text))
    try:
        print(text, file=stream, flush=stream is sys.stderr)
    except UnicodeEncodeError:  # a terminal in another encoding than UTF-8
        encoding = getattr(stream, "encoding", None) or "ascii"
        print(text.encode(encoding, "backslashreplace").decode(encoding), file=stream,
              flush=stream is sys.stderr)


def silence_stdout() -> None:
    """Redirect the stdout file descriptor to the null device (nothing when stdout has no
    descriptor, e.g. captured in memory)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


def _more(items, shown: int = SHOWN) -> str:
    items = list(items)
    return listing(items[:shown]) + (f", ... ({len(items) - shown} more)"
                                     if len(items) > shown else "")


def skipped_lines(prog: str, skipped, n_meshes: int, where) -> list[str]:
    """The warning of the meshes ``on_error='skip'`` left out (the first few with their
    reason), and where all are listed."""
    if skipped is None or skipped.empty:
        return []
    lines = [f"{prog}: warning: {len(skipped)} of {n_meshes} meshes could not be read or "
             f"solved and were left out; {where}"]
    lines += [f"  {reason}" for reason in skipped["reason"].head(SHOWN)]
    if len(skipped) > SHOWN:
        lines.append(f"  ... and {len(skipped) - SHOWN} more")
    return lines


def unmatched_line(table, data, pattern) -> str:
    """``"2 mesh file(s) under DATA do not match --pattern and are not studied: a.vtk,
    b.iv (--strict refuses them)"``, or ``""``: the loader's ``attrs["unmatched"]``."""
    unmatched = table.attrs.get("unmatched") or []
    if not unmatched:
        return ""
    what = "do not match --pattern" if pattern else "do not follow the database layout"
    return (f"{len(unmatched)} mesh file(s) under {data} {what} and are not studied: "
            f"{_more(unmatched)} (--strict refuses them)")


def repaired_lines(prog: str, meshes, where) -> list[str]:
    """The meshes that were repaired, the first few with what was done."""
    if meshes is None:
        return []
    repaired = meshes[meshes["repairs"] != ""]
    if repaired.empty:
        return []
    lines = [f"{prog}: {len(repaired)} mesh(es) were repaired before their spectra were "
             f"computed; all meshes are listed in {where}"]
    lines += [f"  {row.path}: {row.repairs}" for row in repaired.head(SHOWN).itertuples()]
    if len(repaired) > SHOWN:
        lines.append(f"  ... and {len(repaired) - SHOWN} more")
    return lines


def maps_line(result, folder) -> str:
    """What ``--maps`` made: ``"maps: 4 bone-side(s) in r12/maps, 3 with a significant
    region (...)"``, or why none was mapped, and the bone-sides asked for but not mapped
    (their reasons are in the notes); ``""`` for a study without maps."""
    record = result.parameters.get("maps")
    if record is None:
        return ""
    alpha = record["alpha"]
    if result.maps:
        regions = sum(bool(m.significant.any()) for m in result.maps.values())
        line = (f"maps: {len(result.maps)} bone-side(s) in {folder}, {regions} with a "
                f"significant region (vertices with corrected p < {alpha})")
    elif record["choice"] == "significant":
        first = result.parameters["descriptors"][0]
        line = (f"maps: none (no bone-side's {DESCRIPTORS.get(first, first)} group test "
                f"rejects at {alpha} after the Holm correction; --maps all maps every "
                "testable one)")
    else:
        line = "maps: none"
    marker = " not mapped: "
    not_mapped = [note.removeprefix("maps: ").split(marker)[0] for note in result.notes
                  if note.startswith("maps: ") and marker in note]
    if not_mapped:
        line += f"; not mapped: {_more(not_mapped)} (the report's notes say why)"
    return line


def write_abort_files(exc, out) -> dict:
    """Write what a stopped run had found into ``out``: ``skipped.csv`` (when meshes were
    left out), ``meshes.csv`` (when the spectra were computed) and ``not_tested.csv``
    (when no bone-side could be tested). File names are written losslessly
    (:func:`~sklearn_gsgw._filesystem.text_bytes`). Returns the files written by name;
    a folder that cannot be written gets none (the error message still says why the run
    stopped)."""
    tables = {"skipped.csv": exc.skipped if exc.skipped is not None and len(exc.skipped)
              else None, "meshes.csv": exc.meshes, "not_tested.csv": exc.untested}
    written = {}
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
        for name, table in tables.items():
            if table is not None:
                path = Path(out) / name
                path.write_bytes(text_bytes(table.to_csv(index=False), lossless=True))
                written[name] = path
    except OSError:
        pass
    return written


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the workers are stopped and the files closed."""


def _raise_terminated(signum, frame):
    raise Terminated


@contextmanager
def sigterm_raises():
    """While a command runs, SIGTERM (``kill PID``, a scheduler's time limit) raises
    :class:`Terminated` instead of ending the process at once (which would leave the
    worker processes running and the temporary files in place); the previous handler is
    restored afterwards. Only the main thread can set a handler; elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:  # None: a handler not set from Python (an embedding program's); keep ours off
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def end_stuck_shutdown(status: int, prog: str, seconds: float = SHUTDOWN_GRACE,
                       ) -> threading.Timer:
    """Start a daemon watchdog that ends the process with ``status`` if it is still alive
    ``seconds`` from now.

    Called once an interrupt (Ctrl-C, SIGTERM) has been reported, just before the process
    exits: the interpreter's shutdown (the atexit handlers, joblib's worker processes and
    temporary folders, the garbage collector) then runs as usual, and if it blocks, e.g.
    on a lock that the interrupt left held, the watchdog writes one line on stderr's file
    descriptor (not through ``sys.stderr``, whose lock a blocked thread may hold) and calls
    ``os._exit(status)``. A shutdown that finishes in time ends the process, and the
    watchdog with it, since its thread is a daemon. The watchdog needs a running Python
    thread, so it covers a shutdown blocked before the interpreter stops its threads (the
    atexit handlers and what they collect), not one blocked after.

    Parameters
    ----------
    status : int
        The exit status of the process (130 for Ctrl-C, 143 for SIGTERM).
    prog : str
        The program's name, which starts the line.
    seconds : float, default=SHUTDOWN_GRACE
        The time the shutdown is given.

    Returns
    -------
    threading.Timer
        The started watchdog (``cancel()`` disarms it).
    """
    def end() -> None:
        line = (f"{prog}: the shutdown did not finish within {seconds:g} s; exiting "
                "without waiting for it\n")
        try:
            fd = sys.stderr.fileno()
        except (AttributeError, OSError, ValueError):  # no stderr, or one without a descriptor
            fd = 2
        try:
            os.write(fd, line.encode("ascii", "backslashreplace"))
        except OSError:
            pass
        os._exit(status)

    watchdog = threading.Timer(seconds, end)
    watchdog.daemon = True
    watchdog.start()
    return watchdog


#: The options of ``gsgw describe`` that repair a mesh (the hints of a MeshCheckError).
_DESCRIBE_ROUTES = dict(fix="pass --repair to repair them (and --out FIXED.vtk to write the "
                        "repaired mesh)", others="--repair fixes the others")


def described_check(mesh, *, repair: bool):
    """``check_mesh(mesh)`` for ``gsgw describe``: repaired with ``--repair``, else its
    error, whose repair hint names the options of ``gsgw describe``."""
    try:
        return check_mesh(mesh, on_invalid="repair" if repair else "raise")
    except ValueError as exc:
        message = exc.message(**_DESCRIBE_ROUTES) if isinstance(exc, MeshCheckError) else str(exc)
        raise ValueError(message) from None
