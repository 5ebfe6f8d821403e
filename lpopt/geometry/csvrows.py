"""One reader for every CSV input: a header naming the columns, then one record per row.

Trajectory CSVs (:func:`lpopt.geometry.walks.csvfile.load_trajectories_csv`), waypoint and
odometry CSVs (:func:`lpopt.geometry.walks.waypoints.waypoint_trajectories`) and candidate
or installed-marker CSVs (:func:`lpopt.geometry.candidates.read_points_csv`) read their
rows through :class:`CsvRows`, so they agree on what a file must be: UTF-8 text (a leading
byte-order mark is dropped), a header row holding the required columns (in any order,
surrounding spaces ignored, other columns allowed), blank rows skipped wherever they are,
every other row with at least as many fields as the header; candidate CSVs also allow
``#`` comments. Every fault is one :class:`~lpopt.errors.InputError` naming the file
(``where``) and the line.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Iterator, Sequence

from ..errors import InputError

__all__ = ["CsvRows", "read_text", "row_weight", "MAX_COORD_M", "MAX_TIME_S"]

#: Largest absolute coordinate [m] and time [s] of a CSV row: 10^7 m is beyond any
#: building's map frame; 10^9 s is 31 years of logging. Beyond them path lengths and step
#: counts overflow (a waypoint time of 1e308 gave an OverflowError).
MAX_COORD_M = 1e7
MAX_TIME_S = 1e9


def read_text(path, where: str) -> str:
    """``path``'s text; a missing or unreadable file, or one that is not UTF-8 text, is one
    InputError naming ``where``."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{where} does not exist") from None
    except OSError as exc:
        raise InputError(f"{where} cannot be read: {exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{where} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                         f"{exc.start}); expected a CSV file") from None
    return text.removeprefix("\ufeff")


def _uncommented(text: str, comment: str | None) -> Iterator[str]:
    """The lines of ``text`` (line ends kept), each cut at ``comment``: one line out per
    line in, so the csv module's line numbers stay the file's."""
    for line in io.StringIO(text, newline=""):
        if comment is not None and comment in line:
            end = line[len(line.rstrip("\r\n")):]
            line = line[:line.index(comment)] + end
        yield line


def _blank(row: list[str]) -> bool:
    return not row or all(not c.strip() for c in row)


class CsvRows:
    """The rows of a CSV file with a header, checked as the module docstring says.

    Parameters
    ----------
    path : str or Path
    where : str
        How the file is named in messages (``"waypoint CSV '...'"``).
    required : sequence of str
        Columns the header must hold.
    optional : sequence of str
        Columns used when present.
    expected : str
        The expected header as messages word it (default: the required columns).
    comment : str, optional
        Text from this character to the end of its line is ignored (``"#"``).
    skipinitialspace : bool
        Spaces after a delimiter are ignored (``csv`` dialect option).

    Attributes
    ----------
    header : list of str
        The header's column names, stripped.
    col : dict of str to int
        Position of every required column and of the optional ones present.
    """

    def __init__(self, path, where: str, required: Sequence[str], optional: Sequence[str] = (),
                 *, expected: str | None = None, comment: str | None = None,
                 skipinitialspace: bool = False):
        self.where = where
        expected = ",".join(required) if expected is None else expected
        lines = _uncommented(read_text(path, where), comment)
        self._reader = csv.reader(lines, skipinitialspace=skipinitialspace)
        self._rows = self._checked(self._reader)
        header = next((row for row in self._rows if not _blank(row)), None)
        if header is None:
            raise InputError(f"{where} is empty; expected header {expected}")
        self.header = [h.strip() for h in header]
        missing = [c for c in required if c not in self.header]
        if missing:
            raise InputError(f"{where} is missing column {missing[0]!r}; expected columns "
                             f"{expected}, got {','.join(self.header)}")
        self.col = {c: self.header.index(c) for c in (*required, *optional)
                    if c in self.header}

    def _checked(self, reader) -> Iterator[list[str]]:
        """``reader``'s rows; a row the csv module cannot split (a NUL byte, an unclosed
        quote at the end) is an InputError naming the line."""
        try:
            yield from reader
        except csv.Error as exc:
            raise InputError(f"{self.where} line {reader.line_num}: not a CSV row "
                             f"({exc})") from None

    def has(self, column: str) -> bool:
        """Whether the header holds ``column``."""
        return column in self.col

    def __iter__(self) -> Iterator[tuple[int, list[str]]]:
        """``(line number, fields)`` of every row after the header that is not blank; a row
        with fewer fields than the header is an InputError naming the line."""
        for row in self._rows:
            line_no = self._reader.line_num
            if _blank(row):
                continue
            if len(row) < len(self.header):
                raise InputError(f"{self.where} line {line_no}: expected {len(self.header)} "
                                 f"fields, got {len(row)}")
            yield line_no, row

    def numbers(self, row: list[str], line_no: int, columns: Sequence[str],
                what: str) -> list[float]:
        """The fields ``columns`` of ``row`` as finite floats; a field that is not a number
        is an InputError ``"<where> line <n>: <what>, got <row>"``, a non-finite one
        ``"... values must be finite"``."""
        try:
            vals = [float(row[self.col[c]]) for c in columns]
        except ValueError:
            raise InputError(f"{self.where} line {line_no}: {what}, got {row}") from None
        if not all(math.isfinite(v) for v in vals):
            raise InputError(f"{self.where} line {line_no}: values must be finite, got {row}")
        return vals

    def check_position(self, x: float, y: float, row: list[str], line_no: int) -> None:
        """Refuse a position farther than :data:`MAX_COORD_M` from the origin."""
        if max(abs(x), abs(y)) > MAX_COORD_M:
            raise InputError(f"{self.where} line {line_no}: x_m, y_m must be within "
                             f"{MAX_COORD_M:g} m of the origin, got {row}")


def row_weight(text: str, previous: float | None, where: str, line_no: int,
               name: str) -> float:
    """The ``weight`` field of one CSV row: a number > 0, the same on every row of a path."""
    try:
        w = float(text)
    except ValueError:
        raise InputError(f"{where} line {line_no}: weight must be a number > 0, got "
                         f"{text!r}") from None
    if not math.isfinite(w) or w <= 0:
        raise InputError(f"{where} line {line_no}: weight must be a finite number > 0, got "
                         f"{text!r}")
    if previous is not None and w != previous:
        raise InputError(f"{where} line {line_no}: trajectory {name!r} has weight {w:g} here "
                         f"but {previous:g} on an earlier row; give one weight per trajectory")
    return w
