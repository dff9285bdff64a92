"""The results file of a sweep: a CSV journal, one row per run, appended (flushed and fsynced) as each run
finishes (runs that finish together: one fsync), so that a killed sweep loses only the runs in flight.

Columns: :data:`HEAD_COLUMNS`, the swept parameters (``instance.variable``), the metrics plug-in's columns,
:data:`TAIL_COLUMNS`. The last row of a run id wins; a file with repeated ids or a partial last line is
compacted at the next start. A ``.parquet`` copy can be written at the end (needs pyarrow).
"""

from __future__ import annotations

import csv
import logging
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import SweepError
from ..results import format_cell

log = logging.getLogger(__name__)

HEAD_COLUMNS = ("run_id", "status")
TAIL_COLUMNS = (
    "wall_time_s",
    "cpu_time_s",
    "stop_time_s",
    "step_s",
    "window_start_s",
    "system",
    "worker",
    "failed_at_s",
    "error",
)
TEXT_COLUMNS = frozenset(("run_id", "status", "system", "worker", "error"))
"""Columns that hold text; every other column that is not a parameter holds a number."""

Row = Mapping[str, Any]


def table_columns(parameter_names: Iterable[str], metric_columns: Sequence[str]) -> list[str]:
    """Column order of a sweep table with these parameters and metric columns."""
    names = list(dict.fromkeys(parameter_names))
    return [*HEAD_COLUMNS, *names, *metric_columns, *TAIL_COLUMNS]


def parse_cell(column: str, text: str) -> Any:
    """A cell of the file as a value: None (empty), a number, a bool or text."""
    if text == "":
        return None
    if column in TEXT_COLUMNS:
        return text
    if "." not in column:  # a metric or setting
        try:
            return float(text)
        except ValueError:
            return None
    lowered = text.lower()  # a parameter
    if lowered in ("true", "false"):
        return lowered == "true"
    try:
        number = float(text)
    except ValueError:
        return text
    return int(text) if text.lstrip("+-").isdigit() else number


def read_table(path: Path | str) -> list[dict[str, Any]]:
    """Every row of a sweep CSV (the last row of a repeated id), values typed (numbers, bools, None)."""
    _, rows, _ = read_journal(Path(path))
    return [{k: parse_cell(k, v) for k, v in row.items()} for row in rows.values()]


def read_journal(path: Path) -> tuple[list[str], dict[str, dict[str, str]], bool]:
    """(header, rows by id with the last one winning, whether the file needs a rewrite)."""
    if not path.exists() or path.stat().st_size == 0:
        return [], {}, False
    rows: dict[str, dict[str, str]] = {}
    dirty = False
    with path.open(newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, [])
        if "run_id" not in header or "status" not in header:
            raise SweepError(
                f"{path} is not a sweep results file (no run_id/status columns); choose another output"
            )
        for line_no, row in enumerate(reader, start=2):
            if len(row) != len(header) or not row[header.index("run_id")]:
                log.warning("%s, line %d: incomplete row (killed sweep?) dropped", path, line_no)
                dirty = True
                continue
            record = dict(zip(header, row))
            if record["run_id"] in rows:
                dirty = True
                del rows[record["run_id"]]  # last one wins and moves to the end
            rows[record["run_id"]] = record
    return header, rows, dirty


def write_journal(path: Path, columns: list[str], rows: Iterable[Row]) -> None:
    """Replace the file by ``rows`` (text cells), atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with temporary.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, restval="", extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow(row)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def append_row(path: Path, columns: list[str], row: Row) -> None:
    """Append one run's row (values formatted as cells) and make it durable."""
    append_rows(path, columns, (row,))


def append_rows(path: Path, columns: list[str], rows: Iterable[Row]) -> None:
    """Append the rows of runs that finished together and make them durable with one fsync (a sweep
    appends what the cluster returned while it wrote the previous batch: one fsync per batch, not per run)."""
    with path.open("a", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, restval="", extrasaction="ignore")
        for row in rows:
            writer.writerow({k: format_cell(v) for k, v in row.items()})
        handle.flush()
        os.fsync(handle.fileno())


def write_parquet(path: Path, columns: list[str], rows: list[Mapping[str, str]]) -> None:
    """A Parquet copy of the journal's rows (numbers as float64, bools as bool, the rest as text)."""
    import pyarrow as pa  # optional: not a dependency of fdsc
    import pyarrow.parquet as pq

    data: dict[str, list[Any]] = {}
    for column in columns:
        values = [parse_cell(column, row.get(column, "")) for row in rows]
        present = [v for v in values if v is not None]
        numbers = present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present)
        if ("." not in column and column not in TEXT_COLUMNS) or numbers:
            data[column] = [None if v is None else float(v) for v in values]
        elif present and all(isinstance(v, bool) for v in present):
            data[column] = values
        else:
            data[column] = [row.get(column, "") or None for row in rows]
    pq.write_table(pa.table(data), path)
