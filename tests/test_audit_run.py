"""Long runs from the command line and the API: progress output, interruption (Ctrl-C,
SIGTERM), the output and cache folders checked before the run, and write failures."""

from __future__ import annotations

import pytest

from sklearn_gsgw._parallel import parallel_map


def _interrupt_at(item):
    if item == 3:
        raise KeyboardInterrupt
    return item


def test_progress_bar_is_closed_when_interrupted(capsys):
    # before: the bar was left open, so "gsgw: interrupted" was printed on the bar's line
    # and the bar printed its last state again, after the message, when it was collected
    try:
        parallel_map(_interrupt_at, range(10), n_jobs=1, verbose=1, desc="LBO spectra")
    except KeyboardInterrupt:  # what the handler sees, while the traceback holds the frames
        err = capsys.readouterr().err
    else:
        pytest.fail("KeyboardInterrupt was not raised")
    assert "LBO spectra" in err
    assert err.endswith("\n"), repr(err[-80:])
