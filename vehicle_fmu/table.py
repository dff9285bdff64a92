"""CSV table of recorded head signals for manoeuvre 3, read by the shared reader of fmu_support/table.py.

Header ``time,f_x,f_y,f_z,omega_x,omega_y,omega_z`` (s, m/s2, rad/s); decimal numbers only, ASCII, LF or
CRLF, an optional UTF-8 byte-order mark, blank lines skipped, times strictly increasing, 2 to MAX_TABLE_ROWS
rows, lines of at most MAX_LINE_LENGTH characters, regular files only (never blocks on a FIFO). Messages
name the file and the line and never quote the file's content. Values between rows are interpolated
linearly; before the first row and after the last the end rows hold.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

from fmu_support import table as shared_table
from fmu_support.table import MAX_TABLE_BYTES, MAX_TABLE_ROWS, TableFormat

TableError = shared_table.TableError
"""The error of a vehicle table that cannot be used (the shared reader's)."""

resolve_table_file = shared_table.resolve_table_file
"""The file a ``table_file`` parameter names (the shared reader's rule)."""

TABLE_HEADER: tuple[str, ...] = ("time", "f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
VEHICLE_TABLE = TableFormat("vehicle table", TABLE_HEADER)
"""How a vehicle table looks to the shared reader (fmu_support/table.py): its word and its header."""


@dataclass(frozen=True)
class SignalTable:
    """Times [s] and the six head-signal columns of a vehicle table."""

    file: str
    times: tuple[float, ...]
    columns: tuple[tuple[float, ...], ...]  # f_x, f_y, f_z, omega_x, omega_y, omega_z


def read_table_bytes(path: str, max_bytes: int = MAX_TABLE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; never blocks on a FIFO or a device."""
    return shared_table.read_table_bytes(VEHICLE_TABLE, path, max_bytes)


def parse_table(path: str, data: bytes) -> SignalTable:
    """Parse the CSV ``data`` of the file ``path`` (used in messages only)."""
    times, columns = shared_table.parse_columns(VEHICLE_TABLE, path, data, MAX_TABLE_ROWS)
    return SignalTable(file=path, times=tuple(times), columns=tuple(tuple(c) for c in columns))


def load_table(path: str) -> SignalTable:
    """Read and parse the vehicle table ``path``; :class:`TableError` names the file and the line."""
    return parse_table(path, read_table_bytes(path))


def table_signals(table: SignalTable, t: float) -> tuple[float, ...]:
    """The six head signals at t [s], linear between rows, end rows held outside the table."""
    times = table.times
    if t <= times[0]:
        return tuple(column[0] for column in table.columns)
    if t >= times[-1]:
        return tuple(column[-1] for column in table.columns)
    i = bisect.bisect_right(times, t) - 1
    u = (t - times[i]) / (times[i + 1] - times[i])
    return tuple(column[i] + (column[i + 1] - column[i]) * u for column in table.columns)
