"""Simulation results: an in-memory table with metadata, written as CSV (or HDF5) plus a JSON sidecar, streamed
while a run goes (:mod:`cosim.streaming`), and read back (:func:`read_results`)."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MissingFileError, ResultsFileError
from .native_loop.text import write_rows


@dataclass
class SimulationResult:
    """Recorded rows (time first), their column names, run metadata and per-run statistics."""

    columns: list[str]
    rows: np.ndarray  # shape (n, len(columns)), float64
    metadata: dict[str, Any] = field(default_factory=dict)
    statistics: dict[str, Any] = field(default_factory=dict)

    @property
    def time(self) -> np.ndarray:
        """Communication points at which the recorded values hold [s]."""
        return self.rows[:, 0]

    def __getitem__(self, column: str) -> np.ndarray:
        try:
            return self.rows[:, self.columns.index(column)]
        except ValueError:
            raise KeyError(
                f"no column {column!r} in the result; columns are {', '.join(self.columns)}"
            ) from None

    def structured(self) -> np.ndarray:
        """The table as a numpy structured array with one field per column."""
        dtype = np.dtype([(name, np.float64) for name in self.columns])
        out = np.empty(len(self.rows), dtype=dtype)
        for i, name in enumerate(self.columns):
            out[name] = self.rows[:, i]
        return out

    @property
    def status(self) -> str:
        """How the run ended: ``finished``, ``interrupted at t = ...``, ``failed at t = ...: ...``, or
        ``running`` for a run that never finished (its process crashed or was killed, or it still runs)."""
        return str(self.metadata.get("status", "finished"))

    @property
    def finished(self) -> bool:
        """Whether the run reached its stop time."""
        return self.status == "finished"

    def write_csv(self, path: Path | str) -> Path:
        """Write the table as CSV (full double precision: every value as repr() writes it) and the metadata
        to ``<path>.json``.

        Metadata values that say they are ``transient`` (an open SSP package keeping its extraction folder
        alive) are left out of the sidecar: they mean nothing once the run is over.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.columns)
            if not write_rows(handle, self.rows):  # the same text in C (cosim.native_loop.text), if built
                for row in self.rows:
                    writer.writerow([repr(float(v)) for v in row])
        write_sidecar(path, self.metadata, self.statistics)
        return path


def sidecar_path(path: Path | str) -> Path:
    """The JSON sidecar of a results CSV: ``results.csv`` -> ``results.csv.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def read_results(path: Path | str) -> SimulationResult:
    """Read a results file of either format (by its suffix: ``.h5``/``.hdf5`` is HDF5, anything else CSV)."""
    path = Path(path)
    if path.suffix.lower() in HDF5_SUFFIXES:
        return read_hdf5(path)
    return read_csv(path)


HDF5_SUFFIXES = (".h5", ".hdf5")
"""Suffixes of results files written and read as HDF5."""


def read_csv(path: Path | str) -> SimulationResult:
    """Read a results CSV written by :meth:`SimulationResult.write_csv` or streamed by a run (the sidecar is
    optional). A last line without its line end (a run killed while writing it) is dropped."""
    path = Path(path)
    if not path.exists():
        raise MissingFileError(f"results file {path} does not exist")
    with path.open(newline="") as handle:
        text = handle.read()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # a torn last line: the run was killed while writing it
    reader = csv.reader(text.splitlines())
    try:
        columns = next(reader)
    except StopIteration:
        raise ResultsFileError(f"{path}: the file is empty") from None
    rows = []
    for line, row in enumerate(reader, start=2):
        if len(row) != len(columns):
            raise ResultsFileError(f"{path}, line {line}: {len(row)} values for {len(columns)} columns")
        try:
            rows.append([float(v) for v in row])
        except ValueError:
            raise ResultsFileError(f"{path}, line {line}: a value is not a number: {row!r}") from None
    if not columns or columns[0] != "time":
        raise ResultsFileError(f"{path}: the first column must be 'time', got {columns[:1]!r}")
    data = np.array(rows, dtype=float).reshape(len(rows), len(columns))
    metadata: dict[str, Any] = {}
    statistics: dict[str, Any] = {}
    sidecar = sidecar_path(path)
    if sidecar.exists():
        try:
            content = json.loads(sidecar.read_text())
        except ValueError as exc:
            raise ResultsFileError(f"{sidecar}: not a JSON sidecar: {exc}") from None
        metadata = content.get("metadata", {})
        statistics = content.get("statistics", {})
    return SimulationResult(columns, data, metadata, statistics)


def write_sidecar(path: Path, metadata: dict[str, Any], statistics: dict[str, Any]) -> None:
    """Write the JSON sidecar of ``path`` atomically (a temporary file, then a rename); metadata values that
    say they are ``transient`` are left out."""
    sidecar = sidecar_path(path)
    kept = {key: value for key, value in metadata.items() if not getattr(value, "transient", False)}
    temporary = sidecar.with_name(sidecar.name + ".tmp")
    temporary.write_text(sidecar_text(kept, statistics))
    temporary.replace(sidecar)


def sidecar_text(metadata: dict[str, Any], statistics: dict[str, Any]) -> str:
    """The sidecar's JSON text."""
    return json.dumps({"metadata": metadata, "statistics": statistics}, indent=2, default=str)


def error_summary(
    result: SimulationResult, columns: list[str], t_from: float = 2.0, t_to: float = math.inf
) -> dict[str, dict[str, float]]:
    """Max, min and RMS of |column| over t in [t_from, t_to] for each named column."""
    mask = (result.time >= t_from - 1e-12) & (result.time <= t_to + 1e-12)
    out = {}
    for name in columns:
        values = np.abs(result[name][mask])
        out[name] = {
            "max": float(values.max()),
            "min": float(values.min()),
            "rms": float(np.sqrt(np.mean(values**2))),
        }
    return out


def statistics_line(stats: dict[str, Any]) -> str:
    """One line: wall time, real-time factor, and the time spent per FMU in doStep and get/set."""
    per = ", ".join(
        f"{name}: doStep {v['do_step_s']:.3f} s, get/set {v['get_set_s']:.3f} s"
        for name, v in stats.get("per_fmu", {}).items()
    )
    loop = "compiled loop; " if stats.get("compiled") else ""
    return (
        f"simulated {stats['simulated_time_s']:.6g} s in {stats['wall_time_s']:.3f} s wall, "
        f"real-time factor {stats['real_time_factor']:.2f} ({loop}{per})"
    )


def format_cell(value: Any) -> str:
    """A value as a CSV cell of a table: '' for None and NaN, true/false, floats at full precision."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def pacing_line(speed: float, stats: dict[str, Any]) -> str:
    """One line: the lateness distribution of a paced run."""
    ms = {
        key: 1e3 * stats.get(key, 0.0) for key in ("lateness_median_s", "lateness_p99_s", "lateness_p999_s")
    }
    return (
        f"real-time pacing at speed {speed:g}: {stats['overruns']} overruns, lateness median "
        f"{ms['lateness_median_s']:.3f} ms, p99 {ms['lateness_p99_s']:.3f} ms, p99.9 "
        f"{ms['lateness_p999_s']:.3f} ms, worst {1e3 * stats['worst_lateness_s']:.3f} ms"
    )


def read_hdf5(path: Path) -> SimulationResult:
    """Read a results file written by :class:`cosim.streaming.Hdf5Writer` (also the ``.running`` file of a dead run)."""
    import h5py  # only for HDF5 files

    path = Path(path)
    if not path.exists():
        raise MissingFileError(f"results file {path} does not exist")
    try:
        # swmr: also the file of a run that still writes it or whose process died
        with h5py.File(path, "r", locking=False, swmr=True) as handle:
            group = handle["results"]
            columns = json.loads(group.attrs["columns"])
            datasets = [group[name] for name in columns]
            n = min(len(d) for d in datasets) if datasets else 0
            rows = np.empty((n, len(columns)))
            for i, dataset in enumerate(datasets):
                rows[:, i] = dataset[:n]
            metadata = json.loads(handle.attrs.get("metadata", "{}"))
            statistics = json.loads(handle.attrs.get("statistics", "{}"))
    except (OSError, KeyError, ValueError) as exc:
        raise ResultsFileError(f"{path}: not a readable results file: {exc}") from None
    if not columns or columns[0] != "time":
        raise ResultsFileError(f"{path}: the first column must be 'time', got {columns[:1]!r}")
    return SimulationResult(columns, rows, metadata, statistics)
