"""File checks shared by the loaders: CSV tables read with the file named in every error,
and symbolic links that must not lead out of the data root."""

from __future__ import annotations

import csv
import difflib
import errno
import os
from pathlib import Path

import pandas as pd

__all__ = ["did_you_mean", "link_problem", "listing", "read_csv_file"]

#: Items named in one error message before the rest are only counted.
MAX_LISTED = 20


def listing(items) -> str:
    """Comma-separated list of at most :data:`MAX_LISTED` items, with a count of the rest."""
    items = [str(item) for item in items]
    shown = ", ".join(items[:MAX_LISTED])
    if len(items) > MAX_LISTED:
        shown += f", ... ({len(items) - MAX_LISTED} more)"
    return shown


def did_you_mean(missing, columns) -> str:
    """`` (did you mean 'sex' for 'Sex'?)`` for the missing names that match a column up to
    case and blanks, or that :func:`difflib.get_close_matches` finds; else ``""``."""
    columns = [c for c in columns if isinstance(c, str)]
    folded = {c.strip().casefold(): c for c in columns}
    guesses = []
    for name in missing:
        match = folded.get(str(name).strip().casefold()) or next(
            iter(difflib.get_close_matches(str(name), columns, n=1)), None)
        if match is not None:
            guesses.append(f"{match!r} for {name!r}")
    return f" (did you mean {', '.join(guesses)}?)" if guesses else ""


def read_csv_file(path, what: str, **options) -> pd.DataFrame:
    """``pandas.read_csv(path, **options)``, with every failure a ValueError naming the file.

    Read as spreadsheets write it. The delimiter is the one of ``,``, ``;`` and tab that
    splits the header line into the most fields (quotes respected; a comma on ties). A
    semicolon file is the CSV of locales with a decimal comma, so ``24,5`` reads as 24.5,
    and a column whose every value is a number with a decimal point reads as numbers too.
    Blank lines and rows whose cells are all empty (``,,,``, a cleared spreadsheet row)
    are left out, and the index of a row is its line number minus 2 (the header is line
    1; a quoted cell over several lines shifts the count).

    Parameters
    ----------
    path : str or path
    what : str
        What the file is ("metadata", "manifest"), for the messages.
    **options
        More ``pandas.read_csv`` options (``dtype``, ``nrows``).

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
    above, delimiter = _layout(name)
    try:
        table = pd.read_csv(name, encoding="utf-8", sep=delimiter, skiprows=above,
                            skip_blank_lines=False, **_DECIMAL.get(delimiter, {}), **options)
    except UnicodeDecodeError as exc:
        raise ValueError(f"{name}: {what} file is not UTF-8 text (byte {exc.start}: "
                         f"{exc.reason}); save it as UTF-8 CSV") from None
    except pd.errors.EmptyDataError:
        raise ValueError(f"{name}: {what} file is empty; expected a CSV table with a header "
                         "row") from None
    except pd.errors.ParserError as exc:
        raise ValueError(f"{name}: {what} file is not a valid CSV table: {exc}") from None
    table.index += above
    if delimiter == ";":
        table = _decimal_points_as_numbers(table, skip=options.get("dtype") or {})
    return table[table.notna().any(axis=1)] if len(table.columns) else table


#: ``read_csv`` options of a delimiter besides ``sep``.
_DECIMAL = {";": {"decimal": ","}}


def _layout(name: str) -> tuple[int, str]:
    """(blank lines above the header, delimiter) of a CSV file (see :func:`read_csv_file`)."""
    with open(name, encoding="utf-8-sig", errors="replace") as file:
        start = file.read(1 << 16)  # the header, not a whole file without line breaks
    lines = start.splitlines()
    above = next((i for i, line in enumerate(lines) if line.strip()), len(lines))
    if above == len(lines):
        return above, ","
    fields = {sep: len(next(csv.reader([lines[above]], delimiter=sep)))
              for sep in (",", ";", "\t")}
    return above, max(fields, key=fields.get)  # the first of the most: a comma on ties


def _decimal_points_as_numbers(table: pd.DataFrame, skip) -> pd.DataFrame:
    """Text columns of a semicolon file whose every value is a number (``24.5``, written
    with a decimal point after all) as numbers; the columns in ``skip`` stay as read."""
    for column in table.columns:
        values = table[column]
        if column in skip or values.dtype.kind in "biufcmM" or not values.notna().any():
            continue
        numbers = pd.to_numeric(values, errors="coerce")
        if numbers.notna().eq(values.notna()).all():
            table[column] = numbers
    return table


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
