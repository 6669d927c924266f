"""Install the declared minimum versions of the core dependencies and smoke-test the pipeline.

Reads ``[project].dependencies`` from pyproject.toml, pins every ``name>=X`` to
``name==X`` (environment markers kept), installs the pins into a fresh virtual
environment (wheels only: a floor without a wheel for this Python fails at once
instead of compiling) and runs ``ci/smoke_pipeline.py`` there against this checkout.
A dependency without a ``>=`` floor is an error: every core dependency must declare
the oldest version it is known to work with.

Usage: ``python ci/min_versions.py [--venv DIR]`` (default: a temporary folder,
removed afterwards). Exits non-zero when the install or the smoke test fails.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
_REQUIREMENT = re.compile(r"^\s*(?P<name>[A-Za-z0-9][A-Za-z0-9._-]*)\s*(?P<extras>\[[^\]]*\])?"
                          r"\s*(?P<specifiers>[^;]*?)\s*(?P<marker>;.*)?$")


def minimum_pins(dependencies: list[str]) -> list[str]:
    """``name==X`` for each ``name>=X`` requirement (extras and markers kept).

    Raises
    ------
    ValueError
        For a requirement without a ``>=`` floor, or one that cannot be parsed.
    """
    pins = []
    for requirement in dependencies:
        match = _REQUIREMENT.match(requirement)
        if match is None:
            raise ValueError(f"cannot parse the requirement {requirement!r}")
        floors = re.findall(r">=\s*([^,\s]+)", match["specifiers"])
        if len(floors) != 1:
            raise ValueError(f"{requirement!r} must declare exactly one floor (>=X) to pin")
        pins.append(f"{match['name']}{match['extras'] or ''}=={floors[0]}{match['marker'] or ''}")
    return pins


def declared_dependencies(pyproject: Path = ROOT / "pyproject.toml") -> list[str]:
    with open(pyproject, "rb") as stream:
        return list(tomllib.load(stream)["project"]["dependencies"])


def run(command: list[str]) -> None:
    print("+", " ".join(command), flush=True)
    subprocess.run(command, check=True)


def check(venv: Path) -> None:
    pins = minimum_pins(declared_dependencies())
    run([sys.executable, "-m", "venv", "--clear", str(venv)])
    python = str(venv / ("Scripts" if sys.platform == "win32" else "bin") / "python")
    run([python, "-m", "pip", "install", "--quiet", "--quiet", "--only-binary=:all:", *pins])
    run([python, str(ROOT / "ci" / "smoke_pipeline.py")])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--venv", type=Path, help="virtual environment to (re)create")
    args = parser.parse_args(argv)
    try:
        if args.venv is not None:
            check(args.venv)
        else:
            with tempfile.TemporaryDirectory(prefix="sklearn-gsgw-min-") as folder:
                check(Path(folder) / "venv")
    except (subprocess.CalledProcessError, ValueError) as exc:
        print(f"minimum-versions check failed: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
