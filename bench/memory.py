"""Memory: peak RSS of one 10 s paper run in a fresh interpreter, and RSS growth over instantiate/free cycles.

* peak RSS (resource.getrusage ru_maxrss) of a fresh interpreter that runs the paper scenario (Fuzzy-DSC,
  10 s at 1 ms, Gauss-Seidel, every output recorded), next to the RSS after the imports and a 1 s run, so
  that the growth per simulated second (the recorded rows) shows;
* RSS growth (psutil) over 200 fmpy FMU2Slave instantiate/freeInstance cycles of each FMU in one fresh
  process, after 10 warm-up cycles: kB per cycle, and the sys.path entries pythonfmu adds (FMI_NOTES.md:
  about 25 kB per cycle, the slave script is re-executed).

Run: ``.venv/bin/python bench/memory.py [--quick]``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Sequence

from _common import FMU_NAMES, ROOT, emit, ensure_fmus, finish, line, median, parse_args

PEAK_CHILD = r"""
import json, resource, sys
import psutil
from cosim.master import simulate
from fdsc_apps.scenario import paper_system
process = psutil.Process()
after_imports = process.memory_info().rss
result = simulate(paper_system(sys.argv[1], use_fuzzy=True), stop_time=float(sys.argv[2]), step=1e-3,
                  progress=False)
after_run = process.memory_info().rss
peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB on Linux
print("RESULT " + json.dumps({"imports_kb": after_imports / 1024, "after_kb": after_run / 1024,
                              "peak_kb": peak_kb, "rows": int(result.rows.shape[0]),
                              "columns": int(result.rows.shape[1])}), flush=True)
"""

CYCLE_CHILD = r"""
import gc, json, shutil, sys, tempfile
import psutil
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path, cycles, warmup = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
description = read_model_description(path, validate=False)
unzip_dir = tempfile.mkdtemp(prefix="fdsc_bench_mem_")
extract(path, unzipdir=unzip_dir)
process = psutil.Process()

def cycle():
    slave = FMU2Slave(guid=description.guid, unzipDirectory=unzip_dir,
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="instance")
    slave.instantiate(loggingOn=False)
    slave.freeInstance()

for _ in range(warmup):
    cycle()
gc.collect()
rss0, path0 = process.memory_info().rss, len(sys.path)
samples = []
for i in range(cycles):
    cycle()
    if (i + 1) % max(1, cycles // 4) == 0:
        gc.collect()
        samples.append(process.memory_info().rss)
gc.collect()
rss1, path1 = process.memory_info().rss, len(sys.path)
shutil.rmtree(unzip_dir, ignore_errors=True)
print("RESULT " + json.dumps({"kb_per_cycle": (rss1 - rss0) / 1024 / cycles, "path_per_cycle": (path1 - path0) / cycles,
                              "samples_kb": [s / 1024 for s in samples], "rss0_kb": rss0 / 1024}), flush=True)
"""


def run_child(code: str, *argv: str) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT, timeout=600
    )
    results = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if not results:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"child failed with exit code {proc.returncode}: {tail[:300]}")
    data = json.loads(results[-1][len("RESULT ") :])
    data["exit_code"] = proc.returncode
    return data


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(argv, __doc__.splitlines()[0])
    fmu_dir = ensure_fmus()
    lines: list[str] = []
    reps = 2 if args.quick else 5
    peaks, growth, imports = [], [], []
    short = []
    for _ in range(reps):
        run10 = run_child(PEAK_CHILD, str(fmu_dir), "10")
        run1 = run_child(PEAK_CHILD, str(fmu_dir), "1")
        peaks.append(run10["peak_kb"])
        imports.append(run10["imports_kb"])
        short.append(run1["peak_kb"])
        growth.append((run10["peak_kb"] - run1["peak_kb"]) / 9.0)
    row_bytes = run10["columns"] * 8
    emit(
        lines,
        line(
            f"memory.peak_rss of one 10 s paper run (fresh interpreter, median of {reps})",
            median(peaks) / 1024,
            "MB",
        ),
    )
    emit(lines, line("memory.rss after imports (before loading the FMUs)", median(imports) / 1024, "MB"))
    emit(lines, line("memory.peak_rss of a 1 s run", median(short) / 1024, "MB"))
    emit(
        lines,
        line(
            f"memory.peak growth per simulated second (rows of {run10['columns']} doubles = "
            f"{row_bytes} B per step, ~{2 * row_bytes * 1000 / 1024:.0f} kB/s with the final copy)",
            median(growth),
            "kB/s",
        ),
    )
    emit(
        lines,
        line(
            "memory.extrapolated peak_rss of a 600 s run (10 s peak + 590 s of growth)",
            (median(peaks) + 590 * median(growth)) / 1024,
            "MB",
        ),
    )
    cycles = 50 if args.quick else 200
    for name in FMU_NAMES:
        data = run_child(CYCLE_CHILD, str(fmu_dir / f"{name}.fmu"), str(cycles), "10")
        trend = ", ".join(f"{s - data['rss0_kb']:.0f}" for s in data["samples_kb"])
        emit(
            lines,
            line(
                f"memory.{name} RSS growth per instantiate/freeInstance cycle ({cycles} cycles; "
                f"growth at quarters {trend} kB; sys.path +{data['path_per_cycle']:g}/cycle)",
                data["kb_per_cycle"],
                "kB/cycle",
                "<= 30 (FMI_NOTES: ~25)",
            ),
        )
        if data["exit_code"]:
            emit(
                lines,
                f"  note: the {name} cycling process exited with code {data['exit_code']} after its result",
            )
    emit(
        lines,
        "  FMI_NOTES.md: ~25 kB per cycle (pythonfmu re-executes the slave script): reuse instances "
        "(fmi2Reset) in long sweeps; the master instantiates each FMU once per run",
    )
    return finish(lines, args)


if __name__ == "__main__":
    main()
