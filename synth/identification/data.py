"""Recorded data: CSV files with a header row of column names.

Lines starting with ``#`` are comments (the shipped files carry their provenance
there).  Every error names the file and the column or line.
"""

from __future__ import annotations

import csv
import math
import os
import re
import stat
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from synth.errors import DataError

#: Largest data file read (a 1 kHz record of an hour with a few columns is about 100 MiB less).
MAX_DATA_BYTES = 256 * 2**20
# What a column name may look like for an error message to echo it (a file that is not a record,
# e.g. a password file, is not repeated on the terminal).
_ECHO = re.compile(r"[A-Za-z0-9_ .()\[\]/+-]{1,40}")


def _shown(text: str) -> str:
    """``text`` quoted when it looks like a column name or a number, else a placeholder."""
    return repr(text) if _ECHO.fullmatch(text) else "(a field that is not a column name or a number)"


def read_csv(path: str | Path, columns: Sequence[str], *, time_column: str | None = None) -> dict[str, np.ndarray]:
    """Read the named columns of a CSV file, validated.

    Parameters
    ----------
    path : str or Path
        The file: ``#`` comment lines, then a header row of names, then rows of numbers.
    columns : sequence of str
        Names to return (others in the file are ignored).
    time_column : str, optional
        The column that must be strictly increasing; default ``columns[0]``.

    Returns
    -------
    dict of str to ndarray
        One float array per requested column.

    Raises
    ------
    DataError
        Unreadable file, no header, a requested column missing (the message lists
        those found), a row of the wrong length, a value that is not a finite
        number (file line and column named), fewer than two rows, or a time column
        that is not strictly increasing (the first offending line named).
    """
    path = Path(path)
    src = str(path)
    time_column = columns[0] if time_column is None else time_column
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            info = os.fstat(fh.fileno())
            if not stat.S_ISREG(info.st_mode):
                raise DataError("expected a regular file (not a device, a FIFO or a folder)", source=src)
            if info.st_size > MAX_DATA_BYTES:
                raise DataError(f"the data file is larger than {MAX_DATA_BYTES // 2**20} MiB, the limit of a "
                                "record", source=src)
            lines = [(n, line) for n, line in enumerate(fh, start=1)]
    except OSError as exc:
        raise DataError(f"cannot read the data file: {exc.strerror}", source=src) from None
    except UnicodeDecodeError:
        raise DataError("the data file is not UTF-8 text", source=src) from None
    body = [(n, line) for n, line in lines if line.strip() and not line.lstrip().startswith("#")]
    if not body:
        raise DataError("expected a header row of column names, found no data", source=src)
    rows = list(csv.reader([line for _, line in body]))
    numbers = [n for n, _ in body]
    header = [h.strip() for h in rows[0]]
    wanted = list(dict.fromkeys([*columns, time_column]))
    missing = [c for c in wanted if c not in header]
    if missing:
        if all(_ECHO.fullmatch(h) for h in header) and len(header) <= 50:
            found = f"has: {', '.join(repr(h) for h in header)}"
        else:
            found = "is not a row of column names (is this a CSV record?)"
        raise DataError(f"missing column {', '.join(repr(c) for c in missing)}; the header (line {numbers[0]}) "
                        f"{found}", source=src, key=missing[0])
    if len(rows) < 3:
        raise DataError(f"expected at least two rows of data, found {len(rows) - 1}", source=src)
    index = {c: header.index(c) for c in wanted}
    out = {c: np.empty(len(rows) - 1) for c in wanted}
    for r, (row, line_no) in enumerate(zip(rows[1:], numbers[1:])):
        if len(row) != len(header):
            raise DataError(f"line {line_no}: expected {len(header)} fields, found {len(row)}", source=src)
        for c, j in index.items():
            text = row[j].strip()
            try:
                value = float(text)
            except ValueError:
                raise DataError(f"line {line_no}: expected a number, found {_shown(text)}", source=src,
                                key=c) from None
            if not math.isfinite(value):
                raise DataError(f"line {line_no}: expected a finite number, found {_shown(text)}", source=src,
                                key=c) from None
            out[c][r] = value
    t = out[time_column]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise DataError(f"time is not strictly increasing: line {numbers[k + 1]} has {t[k]:g} after "
                        f"{t[k - 1]:g}", source=src, key=time_column)
    return {c: out[c] for c in wanted}
