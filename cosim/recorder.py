"""The recorder: which communication points become rows, and the copy of the recorded outputs into them.

A row is ``[time, value, value, ...]``; the values come straight from the output ports' buffers, one numpy
take/put per port instead of one Python assignment per column. The couplings decide where a row is due
(:meth:`cosim.couplings.Coupling.record_points`) and call :meth:`Recorder.record` at those points.

The rows go into a buffer of at most :data:`CHUNK_ROWS` rows (the compiled loop writes into the same
buffer); :meth:`Recorder.flush` hands the buffer to the sinks (the streamed results file) and empties it,
so a run of any length needs bounded memory. The master advances at most :meth:`Recorder.space` steps at a
time (a step records at most one row) and flushes when the buffer is full, once a second and at every
checkpoint. ``keep``: the flushed rows are also kept in memory for the run's result.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

CHUNK_ROWS = 4096
"""Rows of the recorder's buffer: the most a chunk of the run records before it is handed on."""


class Recorder:
    """A buffer of rows for one run and the plan that fills a row from the port views.

    ``slots``: per recorded column (after ``time``), the port view and the index that holds its value.
    ``due``: per communication point 0..n, whether it is recorded.
    """

    def __init__(
        self,
        columns: list[str],
        slots: Sequence[tuple[np.ndarray, int]],
        due: bytearray,
        capacity: int = CHUNK_ROWS,
        keep: bool = True,
    ) -> None:
        self.columns = columns
        self.due = due
        self.rows = np.empty((max(1, min(capacity, due.count(1))), len(columns)))
        self.count = 0  # rows in the buffer
        self.flushed = 0  # rows handed on before them
        self.keep = keep
        self.kept: list[np.ndarray] = []
        self.sinks: list[Callable[[np.ndarray], None]] = []
        by_port: dict[int, tuple[np.ndarray, list[int], list[int]]] = {}
        for column, (view, index) in enumerate(slots, start=1):
            entry = by_port.setdefault(id(view), (view, [], []))
            entry[1].append(index)
            entry[2].append(column)
        self.plan = [
            (view, np.array(source, dtype=np.intp), np.array(target, dtype=np.intp))
            for view, source, target in by_port.values()
        ]

    @property
    def total(self) -> int:
        """Rows recorded so far (flushed and in the buffer)."""
        return self.flushed + self.count

    def space(self) -> int:
        """Rows the buffer still takes (so steps the run may take before the next flush)."""
        return len(self.rows) - self.count

    def record(self, time: float) -> None:
        """Append a row stamped ``time`` [s] with the current values of the recorded outputs."""
        row = self.rows[self.count]
        row[0] = time
        for view, source, target in self.plan:
            row[target] = view[source]
        self.count += 1

    def flush(self) -> None:
        """Hand the buffered rows to the sinks (and keep a copy with ``keep``); the buffer is empty after.

        A sink that raises leaves the rows in the buffer, so a later flush hands them on again."""
        if not self.count:
            return
        chunk = self.rows[: self.count]
        for sink in self.sinks:
            sink(chunk)
        if self.keep:
            self.kept.append(chunk.copy())
        self.flushed += self.count
        self.count = 0

    def restore(self, rows: np.ndarray) -> None:
        """Start from rows recorded earlier (a checkpoint): they go to the sinks as the first rows."""
        self.count = 0
        self.flushed = 0
        self.kept = []
        rows = np.asarray(rows, dtype=np.float64).reshape(-1, len(self.columns))
        if len(rows):
            for sink in self.sinks:
                sink(rows)
            if self.keep:
                self.kept.append(rows.copy())
            self.flushed = len(rows)

    def recorded(self) -> np.ndarray:
        """The rows kept so far and those in the buffer (a new array)."""
        parts = [*self.kept, self.rows[: self.count]]
        return np.concatenate(parts) if len(parts) > 1 else parts[0].copy()
