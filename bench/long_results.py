"""Results of a long run in both formats (issue 23 item 2): size and write time of CSV and HDF5.

The native SSP (``build/FuzzyDSCPlatformNative.ssp``) runs 300 s at 1 ms recording every output (300 001
rows, 46 columns) once, in memory; then the rows go through each format's streamed writer
(:func:`cosim.streaming.open_writer`) in the recorder's chunks, as a run hands them on, the two formats
alternating within each repetition (medians). The whole ``fdsc run`` process is timed too, to each format
(alternating, medians). Targets: the HDF5 file at most 15 % of the CSV's size, and no slower to write.

Run: ``.venv/bin/python bench/long_results.py [--quick]``.
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from _common import ROOT, emit, finish, line, median, parse_args, repetitions
from native_speed import FDSC, NATIVE_SSP, _ensure_native

from cosim.master import simulate
from cosim.recorder import CHUNK_ROWS
from cosim.ssp import load_ssp
from cosim.streaming import open_writer

STOP = 300.0
FORMATS = ("csv", "h5")


def write(rows, columns, metadata, path: Path) -> float:
    """Stream ``rows`` to ``path`` in the recorder's chunks, as a run does; the wall time [s]."""
    started = time.perf_counter()
    writer = open_writer(path, columns, metadata)
    for start in range(0, len(rows), CHUNK_ROWS):
        writer.write(rows[start : start + CHUNK_ROWS])
    writer.sync()
    writer.finish("finished", metadata, {})
    return time.perf_counter() - started


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(argv, __doc__.splitlines()[0])
    _ensure_native()
    reps = repetitions(args, full=5, quick=3)
    stop = 30.0 if args.quick else STOP
    lines: list[str] = []
    result = simulate(load_ssp(NATIVE_SSP), stop_time=stop)
    metadata = {
        key: value for key, value in result.metadata.items() if not getattr(value, "transient", False)
    }
    label = f"{stop:g} s, {result.rows.shape[0]} rows x {result.rows.shape[1]} columns"
    times: dict[str, list[float]] = {f: [] for f in FORMATS}
    wholes: dict[str, list[float]] = {f: [] for f in FORMATS}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(reps):
            for fmt_ in FORMATS:
                path = Path(folder) / f"r.{fmt_}"
                times[fmt_].append(write(result.rows, result.columns, metadata, path))
                sizes[fmt_] = path.stat().st_size
        for _ in range(max(3, reps - 2)):
            for fmt_ in FORMATS:
                output = Path(folder) / f"run.{fmt_}"
                command = [
                    str(FDSC),
                    "run",
                    str(NATIVE_SSP),
                    "--stop-time",
                    str(stop),
                    "-o",
                    str(output),
                    "-q",
                ]
                started = time.perf_counter()
                subprocess.run(command, check=True, capture_output=True, cwd=ROOT)
                wholes[fmt_].append(time.perf_counter() - started)
    mb = {f: sizes[f] / 1e6 for f in FORMATS}
    emit(lines, line(f"long_results.csv size, {label}", mb["csv"], "MB"))
    emit(lines, line(f"long_results.hdf5 size, {label}", mb["h5"], "MB"))
    emit(lines, line("long_results.hdf5 / csv size", mb["h5"] / mb["csv"], "", "<= 0.15"))
    write_s = {f: median(times[f]) for f in FORMATS}
    emit(lines, line("long_results.csv write time (median)", write_s["csv"], "s"))
    emit(lines, line("long_results.hdf5 write time (median)", write_s["h5"], "s"))
    emit(lines, line("long_results.hdf5 / csv write time", write_s["h5"] / write_s["csv"], "", "<= 1.0"))
    whole = {f: median(wholes[f]) for f in FORMATS}
    emit(lines, line(f"long_results.fdsc run {stop:g} s to .csv, whole process (median)", whole["csv"], "s"))
    emit(lines, line(f"long_results.fdsc run {stop:g} s to .h5, whole process (median)", whole["h5"], "s"))
    emit(lines, line("long_results.fdsc run .h5 / .csv", whole["h5"] / whole["csv"], "", "<= 1.0"))
    return finish(lines, args)


if __name__ == "__main__":
    main()
