"""Sweep scaling: 16 runs of the paper scenario (10 s, 1 ms, varying plant.m_h) serial against 2 Dask workers.

Targets (the issue):
* speed-up of the sweep on a running LocalCluster of 2 single-threaded worker processes over the same sweep
  run serially (in a fresh interpreter): >= 1.7 on 2 cores;
* the distributed results equal the serial ones (same metrics, bit for bit);
* every worker loads the FMUs once (CoSimulation constructions per worker <= 1).

The machine is shared: before measuring, the script waits (up to --idle-wait seconds) until the CPUs are
idle, and it reports the CPU share the runs got (CPU time of the simulating threads / wall time).  A 2-worker
CPU share well below 2 means another process held a core, and the speed-up then measures that contention,
not the sweep.  The serial sweep runs in a fresh interpreter: in this one the LocalCluster's scheduler and
the client keep threads that take the GIL now and then, which slowed a serial baseline run here by about 6%
(and flattered the speed-up).  The cluster start (spawning 2 worker processes) is timed separately and
reported with the end-to-end speed-up for information: it is paid once per cluster, not per sweep.

Figures are medians over repetitions (5; 3 with --quick) of the pair serial sweep, distributed sweep on the
same running cluster, so that a slow spell of the machine hits both sides of a ratio.

Run: ``.venv/bin/python bench/sweep_scaling.py [--quick]`` (--quick: 8 runs of 5 s, 3 repetitions).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from _common import emit, ensure_fmus, finish, line, median, parse_args, repetitions

TARGET = ">= 1.7"


def _cpu_counters() -> tuple[float, float]:
    """(busy, total) jiffies of all CPUs from /proc/stat (Linux)."""
    with open("/proc/stat") as handle:
        fields = [float(v) for v in handle.readline().split()[1:]]
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0.0)
    return sum(fields) - idle, sum(fields)


def busy_cores(seconds: float = 1.0) -> float:
    """Cores other processes kept busy over the last ``seconds`` (nan where /proc/stat is missing)."""
    try:
        b0, t0 = _cpu_counters()
        time.sleep(seconds)
        b1, t1 = _cpu_counters()
    except OSError:
        return float("nan")
    from cosim.sweep import default_workers

    return (b1 - b0) / (t1 - t0) * default_workers() if t1 > t0 else 0.0


def wait_for_idle(limit: float, threshold: float = 0.2) -> tuple[float, float]:
    """Wait up to ``limit`` s until fewer than ``threshold`` cores are busy; return (busy cores, waited s)."""
    started = time.perf_counter()
    busy = busy_cores()
    while busy > threshold and time.perf_counter() - started < limit:
        busy = busy_cores(2.0)
    return busy, time.perf_counter() - started


SERIAL_SCRIPT = """
import json, sys, time
from cosim import sweep as sw
from fdsc_apps.paper import run_paper_sweep
a = json.loads(sys.argv[1])
started = time.perf_counter()
rows = run_paper_sweep(sw.Sweep.grid({"plant.m_h": a["masses"]}), fmu_dir=a["fmu_dir"], stop_time=a["stop"],
                    step=1e-3, output=a["output"], serial=True, progress=False)
print(json.dumps({"wall": time.perf_counter() - started, "rows": rows}))
"""


def serial_sweep(fmu_dir: Path, masses: list[float], stop: float, output: Path) -> tuple[float, list[dict]]:
    """The serial sweep in a fresh interpreter (no scheduler or client threads in it): (wall time, rows)."""
    arguments = json.dumps({"fmu_dir": str(fmu_dir), "masses": masses, "stop": stop, "output": str(output)})
    done = subprocess.run(
        [sys.executable, "-c", SERIAL_SCRIPT, arguments], check=True, capture_output=True, text=True
    )
    result = json.loads(done.stdout.strip().splitlines()[-1])
    return result["wall"], result["rows"]


def main(argv: Sequence[str] | None = None) -> list[str]:
    def extra(parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--idle-wait",
            type=float,
            default=300.0,
            help="wait at most this long for idle CPUs [s] (default 300)",
        )

    args = parse_args(argv, __doc__.splitlines()[0], extra=extra)
    fmu_dir = ensure_fmus()
    from dask.distributed import Client

    from cosim import sweep as sw
    from fdsc_apps.paper import METRIC_COLUMNS, run_paper_sweep

    n_runs, stop = (8, 5.0) if args.quick else (16, 10.0)
    masses = [i * (1500.0 / 9.8) / (n_runs - 1) for i in range(n_runs)]
    runs = sw.Sweep.grid({"plant.m_h": masses})
    lines: list[str] = []
    emit(lines, line("sweep.cores available", sw.default_workers(), "", None))
    busy, waited = wait_for_idle(args.idle_wait)
    emit(
        lines,
        line(f"sweep.cores busy with other processes before the runs (waited {waited:.0f} s)", busy, ""),
    )
    reps = repetitions(args, full=5, quick=3)
    serial_walls, parallel_walls, serial_shares, parallel_shares, speedups = [], [], [], [], []
    serial_means, parallel_means, worst = [], [], 0.0
    failed: list[dict] = []
    started = time.perf_counter()
    cluster = sw.local_cluster(2)  # what run_sweep(workers=2) starts
    client = Client(cluster)
    cluster_start = time.perf_counter() - started
    try:
        client.run(sw.reset_worker_state)
        with tempfile.TemporaryDirectory(prefix="fdsc_sweep_bench_") as tmp:
            for rep in range(reps):  # serial and distributed alternate, so a slow spell hits both
                folder = Path(tmp) / str(rep)
                serial_wall, serial = serial_sweep(fmu_dir, masses, stop, folder / "serial.csv")
                started = time.perf_counter()
                parallel = run_paper_sweep(
                    runs,
                    fmu_dir=fmu_dir,
                    stop_time=stop,
                    step=1e-3,
                    output=folder / "distributed.csv",
                    scheduler=cluster.scheduler_address,
                    progress=False,
                )
                parallel_wall = time.perf_counter() - started
                failed += [r for r in serial + parallel if r["status"] != "ok"]
                serial_walls.append(serial_wall)
                parallel_walls.append(parallel_wall)
                speedups.append(serial_wall / parallel_wall)
                serial_shares.append(sum(r["cpu_time_s"] for r in serial) / serial_wall)
                parallel_shares.append(sum(r["cpu_time_s"] for r in parallel) / parallel_wall)
                serial_means.append(statistics.mean(r["wall_time_s"] for r in serial))
                parallel_means.append(statistics.mean(r["wall_time_s"] for r in parallel))
                worst = max(
                    [
                        worst,
                        *(
                            abs(a[m] - b[m])
                            for a, b in zip(serial, parallel)
                            for m in METRIC_COLUMNS
                            if a[m] is not None and b[m] is not None
                        ),
                    ]
                )
                print(
                    f"  repetition {rep + 1}/{reps}: serial {serial_wall:.2f} s, 2 workers "
                    f"{parallel_wall:.2f} s (CPU share {parallel_shares[-1]:.2f} cores), speed-up "
                    f"{speedups[-1]:.3f}",
                    flush=True,
                )
        states = client.run(sw.worker_state)
    finally:
        client.close()
        cluster.close()

    if failed:
        emit(lines, f"sweep: {len(failed)} runs failed, first: {failed[0]['error']}")
    label = f"{n_runs} x {stop:g} s runs, median of {reps}"
    emit(lines, line(f"sweep.serial wall time ({label})", median(serial_walls), "s"))
    emit(lines, line("sweep.serial per-run mean", median(serial_means), "s"))
    emit(lines, line("sweep.serial CPU share (CPU time / wall time)", median(serial_shares), "cores"))
    emit(lines, line(f"sweep.2_workers wall time ({label}, cluster running)", median(parallel_walls), "s"))
    emit(lines, line("sweep.2_workers per-run mean (on the workers)", median(parallel_means), "s"))
    emit(
        lines,
        line(
            "sweep.2_workers CPU share (CPU time of both workers / wall time)",
            median(parallel_shares),
            "cores",
        ),
    )
    speedup = median(speedups)
    emit(
        lines,
        line(
            f"sweep.speedup_2_workers (median; range {min(speedups):.3f}-{max(speedups):.3f})",
            speedup,
            "x",
            TARGET,
        ),
    )
    emit(
        lines,
        line(
            "sweep.speedup_2_workers from the fastest serial and the fastest distributed repetition",
            min(serial_walls) / min(parallel_walls),
            "x",
        ),
    )
    if median(parallel_shares) < 1.7:
        emit(
            lines,
            "sweep: the 2 workers got less than 1.7 cores between them (other processes were busy): "
            "the speed-up is bounded by that share",
        )
    emit(lines, line("sweep.cluster start (2 worker processes)", cluster_start, "s"))
    emit(
        lines,
        line(
            "sweep.speedup_2_workers of the first repetition including the cluster start",
            serial_walls[0] / (parallel_walls[0] + cluster_start),
            "x",
        ),
    )
    emit(lines, line("sweep.max |serial - distributed| over all metrics", worst, "", "<= 0"))
    emit(
        lines,
        line(
            "sweep.FMU loads per worker (max, all repetitions)",
            max(s["constructions"] for s in states.values()),
            "",
            "<= 1",
        ),
    )
    emit(lines, line("sweep.runs per worker", " / ".join(str(s["runs"]) for s in states.values()), ""))
    return finish(lines, args)


if __name__ == "__main__":
    main()
