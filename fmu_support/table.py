"""The strict CSV table reader shared by the FMUs that read table files (a time column and signal columns).

The reference's profile 2 (controller_fmu/reference.py, "reference table") and the vehicle's manoeuvre 3
(vehicle_fmu/table.py, "vehicle table") read their files with these rules and messages; only the word
naming the table and the header differ (a :class:`TableFormat`). The native twin is
fmu_support/native/common/csv_table.{c,h}, with the same messages.

Rules: an optional UTF-8 byte-order mark; lines end in LF or CRLF and hold at most MAX_LINE_LENGTH
characters, ASCII only; the header names the columns (blanks " \\t\\r" around a cell are ignored); every data
row has one decimal number per column; blank lines are skipped; times (column 1) strictly increase; 2 to
MAX_TABLE_ROWS rows; regular files only (never blocks on a FIFO). Messages name the file and the line and
never quote the file's content.
"""

from __future__ import annotations

import math
import os
import stat
from dataclasses import dataclass

MAX_TABLE_BYTES = 64 * 1024 * 1024
"""Largest table file accepted [bytes]."""

MAX_TABLE_ROWS = 1_000_000
"""Most data rows accepted in a table."""

MAX_LINE_LENGTH = 1024
"""Longest line accepted in a table [characters, line end excluded]."""

_BLANKS = " \t\r"
_DIGITS = "0123456789"
_NON_FINITE = {"inf": math.inf, "infinity": math.inf, "nan": math.nan}


class TableError(ValueError):
    """A table file cannot be used; the message names the file, the line and what was expected."""


@dataclass(frozen=True)
class TableFormat:
    """What a table file looks like: the word naming it in messages and its header (the first is time)."""

    kind: str
    header: tuple[str, ...]

    def file_error(self, path: str, message: str) -> TableError:
        """``<kind> 'path': message``."""
        return TableError(f"{self.kind} {path!r}: {message}")

    def line_error(self, path: str, line: int, message: str) -> TableError:
        """``<kind> 'path', line <line>: message``."""
        return TableError(f"{self.kind} {path!r}, line {line}: {message}")


def _digits_end(text: str, i: int) -> int:
    """The index after the run of ASCII digits that starts at text[i]."""
    while i < len(text) and text[i] in _DIGITS:
        i += 1
    return i


def is_decimal_number(text: str) -> bool:
    """[+-] digits [. digits] [e [+-] digits] with at least one mantissa digit (what the C reader accepts)."""
    n = len(text)
    i = 1 if n and text[0] in "+-" else 0
    end = _digits_end(text, i)
    digits = end - i
    i = end
    if i < n and text[i] == ".":
        end = _digits_end(text, i + 1)
        digits += end - (i + 1)
        i = end
    if digits == 0:
        return False
    if i < n and text[i] in "eE":
        i += 2 if i + 1 < n and text[i + 1] in "+-" else 1
        end = _digits_end(text, i)
        if end == i:
            return False
        i = end
    return i == n


def _non_finite_word(text: str) -> float | None:
    """inf, infinity or nan with an optional sign, any case; None for anything else."""
    sign = -1.0 if text[:1] == "-" else 1.0
    word = text[1:] if text[:1] in "+-" else text
    value = _NON_FINITE.get(word.lower())
    return None if value is None else sign * value


def read_table_bytes(table_format: TableFormat, path: str, max_bytes: int = MAX_TABLE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; never blocks on a FIFO or a device."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise table_format.file_error(path, f"cannot read the file ({exc.strerror or exc})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise table_format.file_error(
                path, "is not a regular file (a directory, FIFO, socket or device); refused"
            )
        if info.st_size > max_bytes:
            raise table_format.file_error(
                path, f"has {info.st_size} bytes, more than the limit of {max_bytes} bytes"
            )
        chunks = []
        size = 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            size += len(chunk)
            if size > max_bytes:  # the file grew while it was read
                raise table_format.file_error(path, f"has more than the limit of {max_bytes} bytes")
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise table_format.file_error(path, f"cannot read the file ({exc.strerror or exc})") from None
    finally:
        os.close(fd)


def parse_columns(
    table_format: TableFormat, path: str, data: bytes, max_rows: int = MAX_TABLE_ROWS
) -> tuple[list[float], list[list[float]]]:
    """The times [s] and the signal columns of the CSV ``data`` of the file ``path`` (used in messages only)."""
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    header = table_format.header
    expected = ",".join(header)
    if not lines:
        raise table_format.file_error(path, f"is empty; the header {expected} is expected")
    width = len(header)
    times: list[float] = []
    columns: list[list[float]] = [[] for _ in range(width - 1)]
    for number, raw in enumerate(lines, start=1):
        if len(raw) > MAX_LINE_LENGTH + (1 if raw.endswith(b"\r") else 0):
            raise table_format.line_error(path, number, f"is longer than {MAX_LINE_LENGTH} characters")
        if not raw.isascii():
            raise table_format.line_error(path, number, "holds a byte that is not ASCII text")
        cells = [cell.strip(_BLANKS) for cell in raw.decode("ascii").split(",")]
        if number == 1:
            if len(cells) != width:
                raise table_format.line_error(
                    path, number, f"header must be {expected} ({width} fields), got {len(cells)} fields"
                )
            for column, (cell, name) in enumerate(zip(cells, header), start=1):
                if cell != name:
                    raise table_format.line_error(
                        path, number, f"header must be {expected}; field {column} is not {name!r}"
                    )
            continue
        if len(cells) == 1 and not cells[0]:
            continue  # blank line
        if len(cells) != width:
            raise table_format.line_error(path, number, f"expected {width} cells, got {len(cells)}")
        if len(times) >= max_rows:
            raise table_format.line_error(path, number, f"more than {max_rows} data rows")
        values = []
        for column, (cell, name) in enumerate(zip(cells, header), start=1):
            if is_decimal_number(cell):
                value = float(cell)
            else:
                word = _non_finite_word(cell)
                if word is None:
                    raise table_format.line_error(path, number, f"{name} (column {column}) is not a number")
                value = word
            if not math.isfinite(value):
                raise table_format.line_error(
                    path, number, f"{name} (column {column}) = {value:g} is not finite"
                )
            values.append(value)
        if times and values[0] <= times[-1]:
            raise table_format.line_error(
                path, number, f"time {values[0]:g} s does not increase (previous {times[-1]:g} s)"
            )
        times.append(values[0])
        for column_values, value in zip(columns, values[1:]):
            column_values.append(value)
    if len(times) < 2:
        raise table_format.line_error(path, len(lines), f"at least 2 data rows are needed, got {len(times)}")
    return times, columns


def resolve_table_file(table_file: str, resources: str | None = None) -> str:
    """The file a ``table_file`` parameter names: a bare file name is looked up in the FMU's ``resources``
    folder first, then (like any other path) taken relative to the working directory; ``~`` is expanded."""
    name = os.path.expanduser(table_file)
    if resources and os.path.basename(name) == name and name not in ("", ".", ".."):
        candidate = os.path.join(resources, name)
        if os.path.isfile(candidate):
            return candidate
    return name
