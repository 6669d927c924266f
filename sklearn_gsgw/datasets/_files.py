"""File checks shared by the loaders: CSV tables read with the file named in every error,
and symbolic links that must not lead out of the data root."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pandas as pd

__all__ = ["link_problem", "listing", "read_csv_file"]

#: Items named in one error message before the rest are only counted.
MAX_LISTED = 20


def listing(items) -> str:
    """Comma-separated list of at most :data:`MAX_LISTED` items, with a count of the rest."""
    items = [str(item) for item in items]
    shown = ", ".join(items[:MAX_LISTED])
    if len(items) > MAX_LISTED:
        shown += f", ... ({len(items) - MAX_LISTED} more)"
    return shown


def read_csv_file(path, what: str, **options) -> pd.DataFrame:
    """``pandas.read_csv(path, **options)``, with every failure a ValueError naming the file.

    The delimiter is read off the header line, as spreadsheets write it: a comma; else a
    semicolon (the CSV of locales with a decimal comma, so ``24,5`` is read as 24.5); else
    a tab. Rows whose cells are all empty (``,,,``, a deleted spreadsheet row) are left out
    like blank lines; the other rows keep their position, so ``index + 2`` is the line
    number of a row in a file without blank lines.

    Parameters
    ----------
    path : str or path
    what : str
        What the file is ("metadata", "manifest"), for the messages.

    Raises
    ------
    ValueError
        If the file is missing, not UTF-8 text, empty or not a CSV table.
    """
    name = os.fspath(path)
    problem = link_problem(Path(name))
    if problem == "symlink loop":
        raise ValueError(f"{name}: {what} file is a symlink loop")
    if not os.path.isfile(name):
        raise ValueError(f"{name}: {what} file does not exist")
    try:
        table = pd.read_csv(name, encoding="utf-8", **_delimiter_options(name), **options)
    except UnicodeDecodeError as exc:
        raise ValueError(f"{name}: {what} file is not UTF-8 text (byte {exc.start}: "
                         f"{exc.reason}); save it as UTF-8 CSV") from None
    except pd.errors.EmptyDataError:
        raise ValueError(f"{name}: {what} file is empty; expected a CSV table with a header "
                         "row") from None
    except pd.errors.ParserError as exc:
        raise ValueError(f"{name}: {what} file is not a valid CSV table: {exc}") from None
    return table[table.notna().any(axis=1)] if len(table.columns) else table


def _delimiter_options(name: str) -> dict:
    """``read_csv`` options for the delimiter of the file's header line (see
    :func:`read_csv_file`)."""
    with open(name, encoding="utf-8-sig", errors="replace") as file:
        start = file.read(1 << 16)  # a header line, not a whole file without line breaks
    header = next((line for line in start.splitlines() if line.strip()), "")
    if "," in header:
        return {}
    if ";" in header:
        return {"sep": ";", "decimal": ","}
    if "\t" in header:
        return {"sep": "\t"}
    return {}


def link_problem(path: Path, root: Path | None = None) -> str | None:
    """Why the symbolic link ``path`` is not followed, or None for anything else.

    A link is refused when it loops, dangles, or (given ``root``) leads outside
    ``root``: ``"symlink loop"``, ``"dangling symlink to ..."``, ``"symlink to ...,
    outside the data root ..."``.
    """
    if not path.is_symlink():
        return None
    try:
        target = path.resolve(strict=True)
    except RuntimeError:  # Python < 3.13 reports a loop so
        return "symlink loop"
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "symlink loop"
        return f"dangling symlink to {os.readlink(path)}"
    if root is not None and not target.is_relative_to(root.resolve()):
        return f"symlink to {target}, outside the data root {root}"
    return None


def links_under(path: Path, root: Path) -> str | None:
    """The first problem of a link on the way from ``root`` down to ``path``, named."""
    relative = path.relative_to(root)
    current = root
    for part in relative.parts:
        current = current / part
        problem = link_problem(current, root)
        if problem:
            return f"{current.relative_to(root).as_posix()} ({problem})"
    return None
