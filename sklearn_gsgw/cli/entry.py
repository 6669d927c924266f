"""The command line's :func:`main`: parse, run the command, set the exit status.

:func:`main` parses the options (a usage error is argparse's status 2), runs the command
of :data:`COMMANDS`, and turns what it raises into the exit status and one message on
stderr: the project's input errors (``ValueError``, ``OSError``) 1, a broken pipe on
stdout 1 without a message, Ctrl-C 130 and SIGTERM 143. Any other exception propagates.
The clock of the ``start-up`` timing starts on this module's first line, before the
imports that the command line needs. The ``gsgw`` process (the console script and
``python -m sklearn_gsgw``) runs :func:`main` through :func:`sklearn_gsgw.__main__.run`.
"""

# ruff: noqa: E402 (the clock starts before the imports, which are the start-up time)
from __future__ import annotations

import time

_IMPORTED = time.perf_counter()

import signal
import sys

from ..study.console import Terminated, say, sigterm_raises, silence_stdout
from . import demo, describe, study
from .parser import PROG, build_parser

__all__ = ["main"]

# the project's input errors: ValueError for bad data or options, OSError for unreadable files
DATA_ERRORS = (ValueError, OSError)

#: The function that runs each command, given the parsed options; it returns the exit status.
COMMANDS = {"demo": demo.run, "study": study.run, "describe": describe.run}


def _interrupted(args, what: str) -> str:
    if args.command == "describe":
        return f"{PROG}: {what}"
    message = f"{PROG}: {what}; no report was completed"
    if getattr(args, "cache", None) is not None:
        message += f" (the spectra solved so far are kept in {args.cache} for a rerun)"
    return message


def main(argv: list[str] | None = None) -> int:
    r"""Run ``gsgw`` with ``argv`` (default: ``sys.argv[1:]``) and return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name, e.g. ``["describe", "bone.vtk"]``.

    Returns
    -------
    int
        0 on success, 2 for a usage error, 1 for an input error (its message on stderr),
        130 for Ctrl-C and 143 for SIGTERM (see :mod:`sklearn_gsgw.cli`).

    See Also
    --------
    sklearn_gsgw.study.run_study : The study behind ``gsgw demo`` and ``gsgw study``.
    sklearn_gsgw.study.write_report : The report they write.

    Examples
    --------
    ``gsgw describe`` on a mesh written to a temporary folder; the first lines of what
    it prints are the mesh check:

    >>> import contextlib, io, os, tempfile
    >>> from sklearn_gsgw.cli import main
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.io import save_mesh
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = save_mesh(make_icosphere(2), os.path.join(folder, "sphere.ply"))
    ...     printed = io.StringIO()
    ...     with contextlib.redirect_stdout(printed):
    ...         status = main(["describe", str(path), "--n-eigs", "10", "--resolution", "5"])
    >>> status
    0
    >>> print("\n".join(printed.getvalue().splitlines()[:3]))
    sphere.ply: 162 vertices, 320 triangles
      1 connected component, 0 boundary edges (closed), min angle 54.4 deg, surface area 12.3298
      problems: none

    A file that does not exist is an input error: one line on stderr, status 1:

    >>> errors = io.StringIO()
    >>> with contextlib.redirect_stderr(errors):
    ...     status = main(["describe", "no_such_bone.vtk"])
    >>> status
    1
    >>> print(errors.getvalue().strip())
    gsgw: error: no_such_bone.vtk: no such file
    """
    started = time.perf_counter()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version (0) or a usage error (2)
        return int(exc.code or 0)
    args.started, args.startup = started, started - _IMPORTED if argv is None else None
    try:
        with sigterm_raises():
            status = COMMANDS[args.command](args)
            sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
            return status
    except BrokenPipeError:  # the reader went away (gsgw describe m.vtk | head -1)
        silence_stdout()
        return 1
    except DATA_ERRORS as exc:
        say(f"{PROG}: error: {exc}", sys.stderr)
        return 1
    except Terminated:
        say(_interrupted(args, "terminated (SIGTERM)"), sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        say(_interrupted(args, "interrupted"), sys.stderr)
        return 130
