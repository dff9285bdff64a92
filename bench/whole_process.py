"""fdsc against OSP libcosim and Ecos at every run length, whole processes (issue 21, items 1 and 2).

Each tool runs ``build/FuzzyDSCPlatformNative.ssp`` in a fresh interpreter, timed from spawn to exit:
``fdsc run`` recording every output to CSV; libcosimpy (import, load the SSP, simulate_until, no observer);
ecospy (import, load, init, step_until, terminate). Run lengths: one 1 ms step, 30 s and 300 s at 1 ms. The
three tools alternate within each repetition, so that all see the same load; figures are medians. The
per-step cost of ``fdsc run`` is the difference of the 300 s and 30 s medians over the 270 000 steps, split
from the sidecar's statistics into the FMUs' steps, the transfers (get/set) and the rest (the loop's own
work and recording); ``fdsc --help`` is timed too.

Run: ``.venv/bin/python bench/whole_process.py [--quick]``.
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from _common import ROOT, emit, finish, fmt, line, median, parse_args, repetitions
from cosim_speed import LIBCOSIM_CHILD, run_child
from native_speed import ECOS_CHILD, FDSC, NATIVE_SSP, _ensure_native, fdsc_run, load_text

LENGTHS = (0.001, 30.0, 300.0)
TARGETS = {
    ("libcosim", 30.0): "<= 0.6",
    ("libcosim", 300.0): "<= 0.35",
    ("Ecos", 30.0): "<= 0.8",
    ("Ecos", 300.0): "<= 0.5",
}
CHILDREN = {"libcosim": LIBCOSIM_CHILD, "Ecos": ECOS_CHILD}


def other_tool(name: str, stop: float) -> float | None:
    """Whole-process wall time of libcosim or Ecos on the native SSP for ``stop`` seconds (None: failed)."""
    started = time.perf_counter()
    data = run_child(CHILDREN[name], str(NATIVE_SSP), repr(stop), timeout=1800)
    wall = time.perf_counter() - started
    return wall if data.get("ok") else None


def help_time(reps: int) -> float:
    """Median wall time of ``fdsc --help`` [s]."""
    times = []
    for _ in range(reps):
        started = time.perf_counter()
        subprocess.run([str(FDSC), "--help"], check=True, capture_output=True, cwd=ROOT)
        times.append(time.perf_counter() - started)
    return median(times)


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(argv, __doc__.splitlines()[0])
    reps = repetitions(args, full=5, quick=2)
    _ensure_native()
    lines: list[str] = []
    emit(lines, line("whole.load average at start (1 / 5 / 15 min)", load_text(), ""))
    emit(lines, line("whole.fdsc --help, whole process (median)", help_time(2 * reps + 1), "s", "<= 0.15"))
    walls: dict[tuple[str, float], list[float]] = {}
    stats: dict[float, list[dict]] = {}
    with tempfile.TemporaryDirectory(prefix="fdsc_whole_") as tmp:
        folder = Path(tmp)
        for stop in LENGTHS:
            for _ in range(reps if stop < 300 else max(2, reps - 2)):
                wall, statistics = fdsc_run(NATIVE_SSP, folder, "--stop-time", repr(stop))
                walls.setdefault(("fdsc", stop), []).append(wall)
                stats.setdefault(stop, []).append(statistics)
                for tool in CHILDREN:
                    other = other_tool(tool, stop)
                    if other is not None:
                        walls.setdefault((tool, stop), []).append(other)
    for stop in LENGTHS:
        fdsc = median(walls[("fdsc", stop)])
        label = "one 1 ms step" if stop < 1 else f"{stop:g} s at 1 ms"
        target = "<= 0.3" if stop < 1 else None
        emit(lines, line(f"whole.fdsc run, {label}, every output to CSV (median)", fdsc, "s", target))
        for tool in CHILDREN:
            if (tool, stop) not in walls:
                emit(lines, line(f"whole.{tool}, {label}", "failed", ""))
                continue
            other = median(walls[(tool, stop)])
            emit(lines, line(f"  whole.{tool}, {label} (median)", other, "s"))
            emit(lines, line(f"whole.fdsc / {tool}, {label}", fdsc / other, "x", TARGETS.get((tool, stop))))
    long, short = LENGTHS[2], LENGTHS[1]
    steps = round((long - short) / 1e-3)
    per_step = (median(walls[("fdsc", long)]) - median(walls[("fdsc", short)])) / steps * 1e6
    emit(lines, line("whole.fdsc run per step, every output recorded (300 s - 30 s)", per_step, "us", "<= 3"))

    def part(stop: float, key: str) -> float:
        values = []
        for s in stats[stop]:
            fmus = s["per_fmu"].values()
            if key == "steps":
                values.append(sum(v["do_step_s"] for v in fmus))
            elif key == "transfers":
                values.append(sum(v["get_set_s"] for v in fmus))
            else:
                values.append(s["wall_time_s"])
        return median(values)

    split = {key: (part(long, key) - part(short, key)) / steps * 1e6 for key in ("steps", "transfers", "run")}
    rest = median(walls[("fdsc", long)]) - median(walls[("fdsc", short)])
    writing = rest / steps * 1e6 - split["run"]
    emit(
        lines,
        line(
            "  whole.fdsc per step: FMU steps / transfers / the loop's own / after the loop (writing the CSV)",
            f"{fmt(split['steps'])} / {fmt(split['transfers'])} / "
            f"{fmt(split['run'] - split['steps'] - split['transfers'])} / {fmt(writing)}",
            "us",
        ),
    )
    emit(lines, line("whole.load average at end (1 / 5 / 15 min)", load_text(), ""))
    return finish(lines, args)


if __name__ == "__main__":
    main()
