"""Real-time pacing measured (issue 23 item 4): ``fdsc run --real-time`` on the native SSP at 1 kHz.

The run (60 s real time, ``--quick``: 10 s) is pinned to one core; its sidecar's statistics give the
lateness distribution of the communication points (median, p99, p99.9, worst, overruns above 1 ms). It runs
twice: with the other core left alone, then with a busy loop pinned to the other core (a load beside the
simulator). Targets on the first run: p99 <= 0.2 ms, worst <= 2 ms; the loaded run is reported beside it.
The machine's load average at the start is printed too: on a shared machine "the other core left alone" is
only as idle as the other users leave it. ``--fifo`` runs ``fdsc`` under ``chrt -f 50`` (SCHED_FIFO: root or
CAP_SYS_NICE), what a real-time set-up does (README, "Real-time runs").

Run: ``.venv/bin/python bench/realtime_pacing.py [--quick] [--fifo]``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from _common import ROOT, emit, finish, line, parse_args
from native_speed import FDSC, NATIVE_SSP, _ensure_native

TARGETS = {"lateness_p99_s": "<= 0.2", "worst_lateness_s": "<= 2"}
NAMES = {
    "lateness_median_s": "median",
    "lateness_p99_s": "p99",
    "lateness_p999_s": "p99.9",
    "worst_lateness_s": "worst",
}
BUSY = "while True: pass"


def paced_run(stop: float, core: int, fifo: bool) -> dict:
    """The statistics of one paced run pinned to ``core``."""
    with tempfile.TemporaryDirectory() as folder:
        output = Path(folder) / "paced.csv"
        command = [
            str(FDSC),
            "run",
            str(NATIVE_SSP),
            "--stop-time",
            str(stop),
            "--real-time",
            "-o",
            str(output),
        ]
        command += ["-q", "--record", "plant.l1"]
        if fifo:
            command = ["chrt", "-f", "50", *command]
        subprocess.run(
            command,
            check=True,
            capture_output=True,
            cwd=ROOT,
            preexec_fn=lambda: os.sched_setaffinity(0, {core}),
        )
        return json.loads(Path(f"{output}.json").read_text())["statistics"]


def report(lines: list[str], label: str, stats: dict, targets: bool) -> None:
    for key, name in NAMES.items():
        target = TARGETS.get(key) if targets else None
        emit(lines, line(f"realtime_pacing.{label} lateness {name}", 1e3 * stats[key], "ms", target))
    emit(
        lines,
        line(f"realtime_pacing.{label} overruns (> 1 ms) of {stats['paced_points']}", stats["overruns"], ""),
    )


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(
        argv,
        __doc__.splitlines()[0],
        lambda p: p.add_argument("--fifo", action="store_true", help="run fdsc under chrt -f 50"),
    )
    _ensure_native()
    stop = 10.0 if args.quick else 60.0
    cores = sorted(os.sched_getaffinity(0))
    core, other = cores[-1], cores[0]
    lines: list[str] = []
    emit(lines, line("realtime_pacing.load average at the start (1 min)", os.getloadavg()[0], ""))
    report(lines, f"idle other core, {stop:g} s", paced_run(stop, core, args.fifo), True)
    busy = subprocess.Popen([sys.executable, "-c", BUSY], preexec_fn=lambda: os.sched_setaffinity(0, {other}))
    try:
        stats = paced_run(stop, core, args.fifo)
    finally:
        busy.kill()
        busy.wait()
    report(lines, f"busy other core, {stop:g} s", stats, False)
    return finish(lines, args)


if __name__ == "__main__":
    main()
