"""Speed of the co-simulation master on the paper scenario (10 s at 1 ms, Gauss-Seidel, Fuzzy-DSC).

* wall time and real-time factor of cosim.master.simulate, and the ratio to fdsc_apps.inprocess.run_in_process
  (the same cores without FMI: the speed limit), runs alternating so that both see the same noise;
* if build/FuzzyDSCPlatform.ssp exists (checked at run time): libcosimpy (OSP libcosim, C++) and
  fmpy.ssp.simulate_ssp on that archive, each in a fresh subprocess per repetition, against the master;
* where the time goes: per-FMU doStep and get/set from result.statistics, and a cProfile top-10.

Run: ``.venv/bin/python bench/cosim_speed.py [--quick] [--ssp PATH]``.
"""

from __future__ import annotations

import cProfile
import json
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from _common import (
    ROOT,
    SSP_PATH,
    emit,
    ensure_fmus,
    finish,
    fmt,
    line,
    median,
    parse_args,
    profile_top,
    repetitions,
)

STOP_TIME = 10.0
STEP = 1e-3

LIBCOSIM_CHILD = r"""
import json, sys, time
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.WARNING)
started = time.perf_counter()
execution = CosimExecution.from_ssp_file(ssp_path=sys.argv[1], step_size=1_000_000)
loaded = time.perf_counter()
ok = execution.simulate_until(target_time=int(float(sys.argv[2]) * 1e9))
done = time.perf_counter()
print("RESULT " + json.dumps({"load_s": loaded - started, "run_s": done - loaded, "ok": bool(ok)}), flush=True)
"""

FMPY_SSP_CHILD = r"""
import json, sys, time
from fmpy.ssp.simulation import simulate_ssp
started = time.perf_counter()
rows = simulate_ssp(sys.argv[1], stop_time=float(sys.argv[2]), step_size=1e-3)
done = time.perf_counter()
print("RESULT " + json.dumps({"total_s": done - started, "rows": int(len(rows)), "ok": True}), flush=True)
"""

MASTER_CHILD = r"""
import json, sys, time
from cosim.master import simulate
source = "paper_system"
started = time.perf_counter()
try:  # the same archive through cosim.ssp when it can read it, else the same FMUs wired by fdsc_apps.scenario
    from cosim.ssp import load_ssp
    system = load_ssp(sys.argv[1])
    source = "cosim.ssp.load_ssp"
except Exception as exc:
    from fdsc_apps.scenario import paper_system
    system = paper_system(sys.argv[3], use_fuzzy=True)
    source = f"paper_system ({type(exc).__name__})"
result = simulate(system, stop_time=float(sys.argv[2]), step=1e-3, progress=False)
done = time.perf_counter()
print("RESULT " + json.dumps({"total_s": done - started, "wall_s": result.statistics["wall_time_s"],
                              "source": source, "ok": True}), flush=True)
"""


def run_child(code: str, *argv: str, timeout: float = 300.0) -> dict:
    """Run ``code`` in a fresh interpreter; its last 'RESULT {json}' line, or an error description."""
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=timeout, cwd=ROOT
        )
    except subprocess.TimeoutExpired:
        return {"ok": False, "error": f"timed out after {timeout:g} s"}
    results = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if not results:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"ok": False, "error": f"exit code {proc.returncode}: {tail[:200]}"}
    data = json.loads(results[-1][len("RESULT ") :])
    if proc.returncode != 0:
        data["exit_code"] = proc.returncode
    return data


def master_vs_inprocess(fmu_dir: Path, reps: int, stop_time: float) -> tuple[list[str], list[dict]]:
    from cosim.master import simulate
    from fdsc_apps.inprocess import run_in_process
    from fdsc_apps.scenario import paper_system

    walls, totals, limits, ratios, stats, minimal, cpu_ratios = [], [], [], [], [], [], []
    for _ in range(reps):
        # the same run recording a single column: how much of the overhead is the per-step recording
        result = simulate(
            paper_system(fmu_dir, use_fuzzy=True),
            stop_time=stop_time,
            step=STEP,
            progress=False,
            record=("plant.l1",),
        )
        minimal.append(result.statistics["wall_time_s"])
        started, cpu = time.perf_counter(), time.process_time()
        result = simulate(
            paper_system(fmu_dir, use_fuzzy=True), stop_time=stop_time, step=STEP, progress=False
        )
        totals.append(time.perf_counter() - started)
        cpu_master = time.process_time() - cpu
        walls.append(result.statistics["wall_time_s"])
        stats.append(result.statistics)
        cpu = time.process_time()
        limit = run_in_process(use_fuzzy=True, stop_time=stop_time, step=STEP).statistics["wall_time_s"]
        cpu_ratios.append(cpu_master / (time.process_time() - cpu))
        limits.append(limit)
        ratios.append(walls[-1] / limit)
    wall = median(walls)
    out = [
        line(
            f"cosim.master wall time ({stop_time:g} s at 1 ms, Gauss-Seidel, Fuzzy-DSC; median of {reps})",
            wall,
            "s",
        ),
        line("cosim.master real-time factor (simulated / wall)", stop_time / wall, "", ">= 1"),
        line("cosim.master end to end (load, extract, run, free)", median(totals), "s"),
        line("fdsc_apps.inprocess wall time (the speed limit)", median(limits), "s"),
        line("cosim.master / in-process (median of paired ratios)", median(ratios), "x", "<= 1.3"),
        line(
            "cosim.master / in-process in CPU time (whole calls, less sensitive to other processes)",
            median(cpu_ratios),
            "x",
        ),
        line(
            "cosim.master overhead over in-process per step",
            (wall - median(limits)) / (stop_time / STEP) * 1e6,
            "us",
        ),
        line(
            "cosim.master recording one column instead of all 41 (record=('plant.l1',)) / in-process",
            median(minimal) / median(limits),
            "x",
        ),
        line(
            "cosim.master recording cost per step (all columns - one column)",
            (wall - median(minimal)) / (stop_time / STEP) * 1e6,
            "us",
        ),
    ]
    return out, stats


def breakdown(stats: list[dict], stop_time: float) -> list[str]:
    n = stop_time / STEP
    out = [
        f"where the time goes (median over the runs, per step of {fmt(STEP * 1e3)} ms; "
        "get/set includes the controller evaluation its getReal triggers):"
    ]
    accounted = []
    for name in stats[0]["per_fmu"]:
        do_step = median([s["per_fmu"][name]["do_step_s"] for s in stats])
        io = median([s["per_fmu"][name]["get_set_s"] for s in stats])
        accounted.append(do_step + io)
        out.append(
            line(
                f"  {name}: doStep / get+set per step",
                f"{fmt(do_step / n * 1e6)} / {fmt(io / n * 1e6)}",
                "us",
            )
        )
    wall = median([s["wall_time_s"] for s in stats])
    rest = wall - sum(accounted)
    out.append(
        line(
            "  master loop (recording, input gathering, timing, initialization) per step",
            rest / n * 1e6,
            "us",
        )
    )
    return out


def profile_master(fmu_dir: Path, stop_time: float) -> list[str]:
    from cosim.master import simulate
    from fdsc_apps.scenario import paper_system

    profile = cProfile.Profile()
    profile.enable()
    simulate(paper_system(fmu_dir, use_fuzzy=True), stop_time=stop_time, step=STEP, progress=False)
    profile.disable()
    return [
        f"cProfile top-10 by own time of one master run ({stop_time:g} s; the FMUs' Python code runs in this "
        "interpreter, so it shows up as <fmu>/...; the profiler roughly doubles the run time):",
        *profile_top(profile, 10),
    ]


def ssp_comparison(ssp: Path, fmu_dir: Path, reps: int, stop_time: float) -> list[str]:
    if not ssp.exists():
        return [line("ssp.libcosimpy / fmpy.ssp comparison", "skipped (no SSP)", "", None)]
    out = []
    tools = {"master": [], "libcosimpy": [], "fmpy.ssp": []}
    errors: dict[str, str] = {}
    for _ in range(reps):
        m = run_child(MASTER_CHILD, str(ssp), str(stop_time), str(fmu_dir))
        if m.get("source"):
            errors["master source"] = f"the master read the system with {m['source']}"
        c = run_child(LIBCOSIM_CHILD, str(ssp), str(stop_time))
        f = run_child(FMPY_SSP_CHILD, str(ssp), str(stop_time))
        for name, data, key in (
            ("master", m, "total_s"),
            ("libcosimpy", c, None),
            ("fmpy.ssp", f, "total_s"),
        ):
            if not data.get("ok"):
                errors[name] = data.get("error", "failed")
                continue
            if "exit_code" in data:
                errors.setdefault(name + " exit", f"exit code {data['exit_code']} after the result")
            tools[name].append(data[key] if key else data["load_s"] + data["run_s"])
            if name == "libcosimpy":
                tools.setdefault("libcosimpy run only", []).append(data["run_s"])
            if name == "master":
                tools.setdefault("master run only", []).append(data["wall_s"])
    out.append(
        f"SSP {ssp.relative_to(ROOT) if ssp.is_relative_to(ROOT) else ssp}: each tool in a fresh "
        f"interpreter per repetition, {reps} repetitions, timed inside the process (imports excluded)"
    )
    for name, values in tools.items():
        if values:
            out.append(line(f"ssp.{name} wall ({stop_time:g} s at 1 ms)", median(values), "s"))
    for other in ("libcosimpy", "fmpy.ssp"):
        if tools["master"] and tools[other]:
            out.append(
                line(
                    f"ssp.master / {other} (end to end)",
                    median(tools["master"]) / median(tools[other]),
                    "x",
                    "<= 0.8",
                )
            )
        else:
            out.append(
                line(
                    f"ssp.master / {other}",
                    f"failed ({errors.get(other) or errors.get('master')})",
                    "",
                    "<= 0.8",
                    met=False,
                )
            )
    if tools.get("master run only") and tools.get("libcosimpy run only"):
        out.append(
            line(
                "ssp.master / libcosimpy (stepping only, loading excluded)",
                median(tools["master run only"]) / median(tools["libcosimpy run only"]),
                "x",
            )
        )
    for name, text in errors.items():
        out.append(f"  note: {name}: {text}")
    out.append(
        "  note: libcosimpy and fmpy.ssp couple Jacobi (inputs one step late), the master Gauss-Seidel; "
        "libcosimpy steps the pythonfmu FMUs on worker threads"
    )
    return out


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(
        argv,
        __doc__.splitlines()[0],
        lambda p: p.add_argument(
            "--ssp",
            type=Path,
            default=SSP_PATH,
            help="SSP archive to compare with (default build/FuzzyDSCPlatform.ssp)",
        ),
    )
    reps = repetitions(args, full=5, quick=2)
    stop_time = STOP_TIME
    fmu_dir = ensure_fmus()
    lines: list[str] = []
    out, stats = master_vs_inprocess(fmu_dir, reps, stop_time)
    for text in out:
        emit(lines, text)
    for text in breakdown(stats, stop_time):
        emit(lines, text)
    for text in ssp_comparison(args.ssp.resolve(), fmu_dir, 2 if args.quick else 5, stop_time):
        emit(lines, text)
    for text in profile_master(fmu_dir, stop_time if not args.quick else 2.0):
        emit(lines, text)
    return finish(lines, args)


if __name__ == "__main__":
    main()
