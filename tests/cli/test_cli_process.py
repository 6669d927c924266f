"""The ``gsgw`` process: its console-script entry point, Ctrl-C during the imports, and an
interrupted run whose shutdown blocks. Each case runs in a child Python."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: pytest's own dependency
    import tomli as tomllib

from sklearn_gsgw.study.console import end_stuck_shutdown

REPO = Path(__file__).resolve().parents[2]


def _python(code: str, tmp_path, timeout: float = 120) -> tuple[subprocess.CompletedProcess,
                                                                   float]:
    """Run ``code`` in a child Python that imports this checkout; return it and its time."""
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    started = time.monotonic()
    completed = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path,
                               env=env, capture_output=True, text=True, timeout=timeout)
    return completed, time.monotonic() - started


def _console_script() -> tuple[str, str]:
    """The module and function of pyproject.toml's ``gsgw`` console script."""
    with open(REPO / "pyproject.toml", "rb") as stream:
        target = tomllib.load(stream)["project"]["scripts"]["gsgw"]
    module, _, function = target.partition(":")
    return module, function


# --------------------------------------------------------------------------- Ctrl-C in imports

#: In the child: a KeyboardInterrupt raised by the import of pandas, as Ctrl-C in the
#: first seconds of a run raises it in one of the command line's imports.
_INTERRUPT_IMPORTS = """
import sys

class InterruptImports:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "pandas":
            raise KeyboardInterrupt

sys.meta_path.insert(0, InterruptImports())
"""


@pytest.mark.parametrize("how", ["console script", "python -m"])
def test_ctrl_c_during_the_imports_exits_130_with_one_line(tmp_path, how):
    # before: the console script's import of sklearn_gsgw.cli printed a KeyboardInterrupt
    # traceback (status 1)
    if how == "console script":  # what the script pip generates does
        module, function = _console_script()
        start = (f"from {module} import {function}\n"
                 f"sys.exit({function}(['describe', 'any.vtk']))\n")
    else:
        start = ("import runpy\nsys.argv = ['gsgw', 'describe', 'any.vtk']\n"
                 "runpy.run_module('sklearn_gsgw', run_name='__main__', alter_sys=True)\n")
    completed, _ = _python(_INTERRUPT_IMPORTS + start, tmp_path)
    assert completed.returncode == 130, completed.stderr[-2000:]
    assert completed.stderr == "gsgw: interrupted\n"


def test_the_console_script_runs_the_command_line(tmp_path):
    module, function = _console_script()
    completed, _ = _python(f"import sys\nfrom {module} import {function}\n"
                           f"sys.exit({function}(['describe', 'no_such_bone.vtk']))\n",
                           tmp_path)
    assert completed.returncode == 1
    assert completed.stderr.strip() == "gsgw: error: no_such_bone.vtk: no such file"


# --------------------------------------------------------------------------- blocked shutdown

#: In the child: the command raises ``{error}`` after registering an exit handler that,
#: holding a lock, collects garbage whose weak-reference callback takes the same lock (the
#: deadlock of an executor collected at exit); ``{block}`` False lets it finish.
_BLOCKED_SHUTDOWN = """
import atexit, gc, sys, threading, time, weakref
import sklearn_gsgw.cli.entry as entry
from sklearn_gsgw.__main__ import run
from sklearn_gsgw.study.console import Terminated

lock = threading.Lock()
references = []  # alive, as the executor manager's reference to its executor

class Executor:
    pass

def callback(reference):
    with lock:  # blocks: this thread holds the lock already
        pass

def at_exit():
    executor = Executor()
    executor.cycle = executor
    references.append(weakref.ref(executor, callback))
    del executor
    if {block}:
        with lock:
            gc.collect()
    time.sleep(0.5)  # normal cleanup that takes a while, and finishes
    open("cleaned-up", "w").close()

def command(args):
    atexit.register(at_exit)
    raise {error}

entry.COMMANDS["describe"] = command
sys.exit(run(["describe", "any.vtk"], shutdown_grace={grace}))
"""


@pytest.mark.parametrize(("error", "status", "word"), [
    ("KeyboardInterrupt", 130, "interrupted"),
    ("Terminated", 143, "terminated (SIGTERM)"),
])
def test_an_interrupted_run_whose_shutdown_blocks_still_exits(tmp_path, error, status, word):
    # before: the process stayed alive after "gsgw: interrupted" until a second Ctrl-C
    code = _BLOCKED_SHUTDOWN.format(block=True, error=error, grace=1.0)
    completed, seconds = _python(code, tmp_path, timeout=60)
    assert completed.returncode == status, completed.stderr[-2000:]
    assert completed.stderr.splitlines() == [
        f"gsgw: {word}",
        "gsgw: the shutdown did not finish within 1 s; exiting without waiting for it"]
    assert not (tmp_path / "cleaned-up").exists()
    assert seconds < 30  # imports (seconds on a busy machine) + the 1 s grace


def test_a_shutdown_that_finishes_in_time_is_not_cut_short(tmp_path):
    code = _BLOCKED_SHUTDOWN.format(block=False, error="KeyboardInterrupt", grace=5.0)
    completed, _ = _python(code, tmp_path, timeout=60)
    assert completed.returncode == 130, completed.stderr[-2000:]
    assert completed.stderr.splitlines() == ["gsgw: interrupted"]
    assert (tmp_path / "cleaned-up").exists()  # the exit handler ran to its end


def test_the_watchdog_is_a_daemon_that_can_be_cancelled():
    watchdog = end_stuck_shutdown(130, "gsgw", 60.0)
    try:
        assert watchdog.daemon and watchdog.is_alive()
    finally:
        watchdog.cancel()
    watchdog.join(5)
    assert not watchdog.is_alive()
