"""The ``gsgw`` process: ``python -m sklearn_gsgw`` and the ``gsgw`` console script.

Importing this module imports the command line (numpy, pandas, scikit-learn,
matplotlib: seconds); Ctrl-C during those imports ends the process with status 130 and
the line ``gsgw: interrupted``, not a traceback. :func:`run` runs
:func:`sklearn_gsgw.cli.main` and, when the command was interrupted (status 130, Ctrl-C)
or terminated (143, SIGTERM), starts the watchdog of
:func:`~sklearn_gsgw.study.console.end_stuck_shutdown`, so that the process exits with
that status even when the interpreter's shutdown blocks.
"""

from __future__ import annotations

import sys

try:  # Ctrl-C during the imports ends like Ctrl-C later: one line, status 130
    from .cli import main
    from .cli.parser import PROG
    from .study.console import SHUTDOWN_GRACE, end_stuck_shutdown
except KeyboardInterrupt:
    sys.stderr.write("gsgw: interrupted\n")
    raise SystemExit(130) from None

#: The exit statuses of an interrupted command: Ctrl-C (128 + SIGINT) and SIGTERM.
INTERRUPTED = (130, 143)


def run(argv: list[str] | None = None, *, shutdown_grace: float = SHUTDOWN_GRACE) -> int:
    """Run ``gsgw`` with ``argv`` (default: ``sys.argv[1:]``); return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name.
    shutdown_grace : float, default=SHUTDOWN_GRACE
        Seconds the process may take to exit after an interrupt before it is ended.

    Returns
    -------
    int
        The status of :func:`sklearn_gsgw.cli.main`.
    """
    status = main(argv)
    if status in INTERRUPTED:
        end_stuck_shutdown(status, PROG, shutdown_grace)
    return status


if __name__ == "__main__":
    raise SystemExit(run())
