"""The ``gsgw`` command line: a thin argparse layer over :mod:`sklearn_gsgw.study`.

``gsgw demo``      the full population study on the embedded synthetic cohort;
``gsgw study``     the same study on your data: a folder in the wrist-database layout, a
                   folder of mesh files named by ``--pattern``, or a manifest ``.csv``;
``gsgw describe``  mesh check report, spectrum and GSGW of one mesh file (and, with
                   ``--template``, its correspondence checks against a template).

Exit status: 0 on success, 2 for usage errors (bad options), 1 for the project's input
errors (``ValueError``, ``OSError``: unreadable files, invalid meshes, missing metadata),
each with one message on stderr and no traceback, 1 without a message when stdout is a
pipe whose reader has gone (``gsgw describe m.vtk | head -1``), 130 for Ctrl-C and 143
for SIGTERM (the worker processes are stopped first). Any other exception is a bug and
shows its traceback. Every line survives any file name the system allows (undecodable
bytes are shown as U+FFFD).

The package parses the options, calls the loaders, the checks of
:mod:`sklearn_gsgw.study.table_checks`, :func:`~sklearn_gsgw.study.run_study` and
:func:`~sklearn_gsgw.study.write_report`, and prints; it decides nothing about the data.
Its modules:

- :mod:`~sklearn_gsgw.cli.parser`: the argparse parser, the option types and the help;
- :mod:`~sklearn_gsgw.cli.demo`, :mod:`~sklearn_gsgw.cli.study`,
  :mod:`~sklearn_gsgw.cli.describe`: one command each;
- :mod:`~sklearn_gsgw.cli.reporting`: what ``demo`` and ``study`` share (the run, the
  summary, the files of a run that stops);
- :mod:`~sklearn_gsgw.cli.entry`: :func:`main`, which parses, runs the command and turns
  its errors into the exit status.

The ``gsgw`` console script is :func:`sklearn_gsgw.__main__.run`: it imports this package
(a Ctrl-C during the imports is status 130 too) and, after an interrupt, ends a shutdown
that blocks (:func:`~sklearn_gsgw.study.console.end_stuck_shutdown`).
"""

from .entry import main

__all__ = ["main"]
