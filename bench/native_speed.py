"""Speed of the native flavour and of the compiled stepping loop (issue 11, item 7).

(a) plant doStep, native / Python: the 1 ms fmi2DoStep of build/fmus-native/Platform4DOF.fmu against
    build/fmus/Platform4DOF.fmu (raw ctypes calls, a few newtons off hover so the state moves), medians of
    alternating blocks; and the instructions executed inside fmi2DoStep per step (valgrind --tool=callgrind,
    independent of the machine's load) when valgrind is installed;
(b) the paper loop's real-time factor in ``fdsc run`` (10 s at 1 ms, Gauss-Seidel, the default parameter
    set), build/FuzzyDSCPlatformNative.ssp against build/FuzzyDSCPlatform.ssp, alternating; the native SSP
    also with --no-compiled (the Python master stepping native FMUs), and the master's own cost per step;
    the cost per step of the compiled loop on the FMI 3.0 SSP (build/FuzzyDSCPlatformFMI3.ssp) against the
    FMI 2.0 native SSP, runs in alternating pairs (``--only fmi3-loop`` runs just this measurement);
(c) ``fdsc run`` on the native SSP, the whole process timed from spawn to exit (interpreter start, imports,
    loading, 30 s at 1 ms, the CSV of every output), against OSP libcosim (libcosimpy in a fresh
    interpreter: import, load the same SSP, simulate_until, no observer), alternating;
(d) the same at 300 s against Ecos (ecospy in a fresh interpreter: import, load, init, step_until,
    terminate);
(e) a sweep of 1000 runs of 10 s on the native SSP with 2 Dask workers (run_sweep, cluster start included),
    and where one run's time goes: set-up (fmi2Reset, parameters, initialization) against stepping.

The machine is shared: every figure is a median of alternating repetitions, the load average and the cores
other processes kept busy are printed, and (a) adds an instruction count that the load does not change.

Run: ``.venv/bin/python bench/native_speed.py [--quick] [--only fmi3-loop]`` (--quick: fewer repetitions,
200 sweep runs; --only: one measurement).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from _common import (
    ROOT,
    SSP_PATH,
    STEP,
    LoadedFmu,
    emit,
    ensure_fmus,
    finish,
    fmt,
    hover_forces,
    line,
    median,
    parse_args,
    repetitions,
)
from cosim_speed import LIBCOSIM_CHILD, run_child
from sweep_scaling import busy_cores, wait_for_idle

NATIVE_DIR = ROOT / "build" / "fmus-native"
NATIVE_SSP = ROOT / "build" / "FuzzyDSCPlatformNative.ssp"
FMI3_SSP = ROOT / "build" / "FuzzyDSCPlatformFMI3.ssp"
ONLY = ("fmi3-loop",)
"""The measurements ``--only`` runs alone."""
FDSC = Path(sys.executable).with_name("fdsc")
OFF_HOVER = 5.0
"""Newtons added to leg 1's hover force so that the plant's state moves (3 model evaluations per step)."""

ECOS_CHILD = r"""
import json, sys, time
started = time.perf_counter()
from ecospy import EcosSimulation
sim = EcosSimulation(step_size=1e-3, ssp_path=sys.argv[1])
if len(sys.argv) > 3:  # its CSV writer on these outputs (it writes 6 decimals)
    sim.add_csv_writer(sys.argv[4], identifiers=sys.argv[3].split(","))
loaded = time.perf_counter()
sim.init()
sim.step_until(float(sys.argv[2]))
done = time.perf_counter()
t = sim.get_time()
sim.terminate()
sim.free()
print("RESULT " + json.dumps({"load_s": loaded - started, "run_s": done - loaded, "time": t, "ok": True}), flush=True)
"""

CALLGRIND_CHILD = r"""
import sys
sys.path.insert(0, sys.argv[3])
from _common import LoadedFmu
fmu = LoadedFmu(sys.argv[1], "plant")
slave = fmu.start()
forces = [float(v) for v in sys.argv[4].split(",")]
slave.setReal([fmu.vr[n] for n in ("F1", "F2", "F3", "tau_gamma")], forces)
do_step, component = slave._functions["fmi2DoStep"], slave.component
for k in range(int(sys.argv[2])):
    assert do_step(component, k * 1e-3, 1e-3, 1) == 0
fmu.close()
"""


def load_text() -> str:
    return " / ".join(f"{v:.2f}" for v in os.getloadavg())


def _ensure_native() -> None:
    """The native FMUs, the native SSP and the loop library (``fdsc build`` when one is missing)."""
    ensure_fmus()
    stems = ("Platform4DOF", "FuzzyDSCController", "MotionReference")
    if not (NATIVE_SSP.exists() and FMI3_SSP.exists()) or not all(
        (NATIVE_DIR / f"{n}.fmu").exists() for n in stems
    ):
        subprocess.run([str(FDSC), "build"], check=True, cwd=ROOT, capture_output=True)
    from cosim.native_loop import build_library

    build_library(ROOT / "build")


# ---------------------------------------------------------------------------------------------- (a)
def do_step_times(reps: int, steps: int) -> list[str]:
    """Median time of one raw fmi2DoStep of each plant flavour, blocks alternating."""
    forces = list(hover_forces())
    forces[0] += OFF_HOVER
    fmus = {
        "native": LoadedFmu(NATIVE_DIR / "Platform4DOF.fmu", "plant"),
        "python": LoadedFmu(ROOT / "build" / "fmus" / "Platform4DOF.fmu", "plant"),
    }
    blocks: dict[str, list[float]] = {name: [] for name in fmus}
    try:
        for _ in range(reps):
            for name, fmu in fmus.items():
                slave = fmu.start()
                slave.setReal([fmu.vr[n] for n in ("F1", "F2", "F3", "tau_gamma")], forces)
                do_step, component = slave._functions["fmi2DoStep"], slave.component
                count = steps if name == "python" else steps * 20
                started = time.perf_counter()
                for k in range(count):
                    do_step(component, k * STEP, STEP, 1)
                blocks[name].append((time.perf_counter() - started) / count)
                fmu.stop()
    finally:
        for fmu in fmus.values():
            fmu.close()
    native, python = median(blocks["native"]), median(blocks["python"])
    ratios = [n / p for n, p in zip(blocks["native"], blocks["python"])]
    return [
        line(
            f"native.plant_doStep_1ms native / Python (raw ctypes fmi2DoStep, off hover; median of {reps} "
            "alternating blocks)",
            median(ratios),
            "x",
            "<= 0.05",
        ),
        line("  native.plant_doStep_1ms native (including the ctypes call)", native * 1e6, "us"),
        line("  native.plant_doStep_1ms Python flavour", python * 1e6, "us"),
    ]


def _callgrind(fmu: Path, steps: int, forces: list[float], folder: Path) -> int:
    """Instructions inside the foreign calls (libffi's ffi_call: every fmi2 call ctypes makes, and what
    the FMU runs in it) of a child process that loads the FMU and takes ``steps`` doSteps."""
    out = folder / f"callgrind.{fmu.parent.name}.{steps}.out"
    subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            "--collect-atstart=no",
            "--toggle-collect=ffi_call",
            f"--callgrind-out-file={out}",
            sys.executable,
            "-c",
            CALLGRIND_CHILD,
            str(fmu),
            str(steps),
            str(Path(__file__).parent),
            ",".join(repr(f) for f in forces),
        ],
        check=True,
        capture_output=True,
        cwd=ROOT,
        timeout=1800,
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )
    totals = re.search(r"^(?:totals|summary):\s+(\d+)", out.read_text(), re.MULTILINE)
    if totals is None:
        raise RuntimeError(f"no instruction total in {out}")
    return int(totals.group(1))


def do_step_instructions(steps: int) -> list[str]:
    """Instructions per 1 ms doStep, each flavour under callgrind: the instructions inside the foreign
    calls of two runs that differ only in the number of steps, their difference divided by that number
    (what loading and instantiating cost cancels; the interpreter's own work is not counted)."""
    if shutil.which("valgrind") is None:
        return [line("native.plant_doStep instructions native / Python", "skipped (no valgrind)", "")]
    forces = list(hover_forces())
    forces[0] += OFF_HOVER
    per_step = {}
    with tempfile.TemporaryDirectory(prefix="fdsc_callgrind_") as tmp:
        for name, fmu, count in (
            ("native", NATIVE_DIR / "Platform4DOF.fmu", steps * 10),
            ("python", ROOT / "build" / "fmus" / "Platform4DOF.fmu", steps),
        ):
            few = _callgrind(fmu, count // 10, forces, Path(tmp))
            many = _callgrind(fmu, count + count // 10, forces, Path(tmp))
            per_step[name] = (many - few) / count
    return [
        line(
            "native.plant_doStep instructions native / Python (callgrind, inside the fmi2DoStep call, off hover)",
            per_step["native"] / per_step["python"],
            "x",
            "<= 0.05",
        ),
        line(
            "  native.plant_doStep instructions per step native / Python",
            f"{per_step['native']:.0f} / {per_step['python']:.0f}",
            "",
        ),
    ]


# ---------------------------------------------------------------------------------------------- (b)
def fdsc_run(ssp: Path, folder: Path, *extra: str) -> tuple[float, dict]:
    """``fdsc run ssp`` in a fresh process: (whole-process wall time [s], the sidecar's statistics)."""
    output = folder / "run.csv"
    started = time.perf_counter()
    subprocess.run(
        [str(FDSC), "run", str(ssp), "--output", str(output), "--quiet", *extra],
        check=True,
        capture_output=True,
        cwd=ROOT,
    )
    wall = time.perf_counter() - started
    return wall, json.loads(output.with_name(output.name + ".json").read_text())["statistics"]


def real_time_factors(reps: int, folder: Path) -> list[str]:
    runs: dict[str, list[dict]] = {"native": [], "python": [], "native --no-compiled": []}
    for _ in range(reps):
        runs["native"].append(fdsc_run(NATIVE_SSP, folder)[1])
        runs["python"].append(fdsc_run(SSP_PATH, folder)[1])
        runs["native --no-compiled"].append(fdsc_run(NATIVE_SSP, folder, "--no-compiled")[1])
    factor = {name: [s["real_time_factor"] for s in stats] for name, stats in runs.items()}
    ratios = [n / p for n, p in zip(factor["native"], factor["python"])]
    out = [
        line(
            f"native.paper_loop real-time factor in fdsc run, native / Python (10 s at 1 ms; median of {reps})",
            median(ratios),
            "x",
            ">= 8",
        )
    ]
    for name, values in factor.items():
        out.append(line(f"  native.paper_loop real-time factor, {name} SSP", median(values), ""))
    assert all(s["compiled"] for s in runs["native"]) and not any(s["compiled"] for s in runs["python"])
    return out


def loop_cost(reps: int, stop: float = 30.0) -> list[str]:
    """The stepping loop's own cost per step with native FMUs, compiled against Python: the time in the
    coupling's advance minus the time in the FMUs' calls, in this process, runs alternating."""
    per_step: dict[bool, list[tuple[float, float]]] = {True: [], False: []}
    for _ in range(reps):
        for compiled in (True, False):
            spent, fmus, _ = _timed_run(NATIVE_SSP, stop, compiled)
            per_step[compiled].append((spent, fmus))
    out = []
    for compiled, label in ((True, "compiled loop"), (False, "Python loop")):
        whole = median([w for w, _ in per_step[compiled]])
        fmus = median([f for _, f in per_step[compiled]])
        out.append(
            line(
                f"  native.master per step, {label} ({stop:g} s, native FMUs; advance / in the FMUs' calls / "
                "the loop's own)",
                f"{fmt(whole)} / {fmt(fmus)} / {fmt(whole - fmus)}",
                "us",
            )
        )
    return out


def _timed_run(ssp: Path, stop: float, compiled: bool) -> tuple[float, float, dict]:
    """One run of ``ssp`` in this process: (time in the coupling's advance per step [us], in the FMUs' calls
    per step [us], the statistics)."""
    from cosim.master import CoSimulation, RunOptions
    from cosim.ssp import load_ssp

    sim = CoSimulation(load_ssp(ssp), RunOptions(stop_time=stop, compiled=compiled, progress=False))
    advance, spent = sim.coupling.advance, [0.0]

    def timed(k: int, count: int, recorder, advance=advance, spent=spent) -> None:
        begun = time.perf_counter()
        advance(k, count, recorder)
        spent[0] += time.perf_counter() - begun

    sim.coupling.advance = timed  # type: ignore[method-assign]
    result = sim.run()
    steps = result.statistics["steps"]
    fmus = sum(v["do_step_s"] + v["get_set_s"] for v in result.statistics["per_fmu"].values())
    return spent[0] / steps * 1e6, fmus / steps * 1e6, result.statistics


def fmi3_loop_cost(reps: int, stop: float = 10.0) -> list[str]:
    """The compiled loop's cost per step (the time in the coupling's advance, FMU calls included) on the FMI
    3.0 SSP against the FMI 2.0 native SSP: runs in alternating pairs (which one goes first alternates too),
    the median of the pairs' ratios."""
    per_step: dict[str, list[tuple[float, float]]] = {"fmi2": [], "fmi3": []}
    ratios = []
    ssps = {"fmi2": NATIVE_SSP, "fmi3": FMI3_SSP}
    _timed_run(FMI3_SSP, 0.1, True)  # warm: the library loaded, the FMUs' files in the page cache
    for rep in range(reps):
        pair = {}
        for flavour in ("fmi2", "fmi3") if rep % 2 == 0 else ("fmi3", "fmi2"):
            whole, fmus, statistics = _timed_run(ssps[flavour], stop, True)
            if not statistics["compiled"]:
                raise RuntimeError(f"the {flavour} SSP did not step in the compiled loop")
            per_step[flavour].append((whole, fmus))
            pair[flavour] = whole
        ratios.append(pair["fmi3"] / pair["fmi2"])
    out = [
        line(
            f"native.compiled loop per step, FMI 3.0 / FMI 2.0 SSP ({stop:g} s at 1 ms; median of {reps} "
            "alternating pairs)",
            median(ratios),
            "x",
            "<= 1.2",
        )
    ]
    for flavour, label in (("fmi2", "FMI 2.0"), ("fmi3", "FMI 3.0")):
        whole = median([w for w, _ in per_step[flavour]])
        fmus = median([f for _, f in per_step[flavour]])
        out.append(
            line(
                f"  native.compiled loop per step, {label} SSP (advance / in the FMUs' calls / the loop's own)",
                f"{fmt(whole)} / {fmt(fmus)} / {fmt(whole - fmus)}",
                "us",
            )
        )
    return out


# ---------------------------------------------------------------------------------------------- (c), (d)
def whole_process(
    reps: int, folder: Path, stop: float, tool: str, child: str, target: str, extra: Sequence[str] = ()
) -> list[str]:
    """``fdsc run`` on the native SSP against another tool's fresh interpreter, both timed spawn to exit."""
    fdsc: list[float] = []
    lean: list[float] = []
    other: list[float] = []
    inside: list[float] = []
    errors: list[str] = []
    for _ in range(reps):
        fdsc.append(fdsc_run(NATIVE_SSP, folder, "--stop-time", repr(stop))[0])
        started = time.perf_counter()
        data = run_child(child, str(NATIVE_SSP), repr(stop), *extra, timeout=1800)
        wall = time.perf_counter() - started
        if data.get("ok"):
            other.append(wall)
            inside.append(data.get("run_s", float("nan")))
        else:
            errors.append(data.get("error", "failed"))
        lean.append(fdsc_run(NATIVE_SSP, folder, "--stop-time", repr(stop), "--record", "plant.l1")[0])
    if not other:
        return [
            line(f"native.fdsc_run / {tool} ({stop:g} s)", f"failed ({errors[0]})", "", target, met=False)
        ]
    out = [
        line(
            f"native.fdsc_run / {tool} whole process ({stop:g} s at 1 ms, every output recorded to CSV; "
            f"median of {reps} alternating)",
            median(fdsc) / median(other),
            "x",
            target,
        ),
        line(f"  native.fdsc_run whole process, {stop:g} s", median(fdsc), "s"),
        line(
            f"  native.{tool} whole process, {stop:g} s (stepping inside: {fmt(median(inside))} s)",
            median(other),
            "s",
        ),
        line(
            f"  native.fdsc_run / {tool}, recording one column (--record plant.l1)",
            median(lean) / median(other),
            "x",
        ),
    ]
    out += [f"  note: {tool}: {text}" for text in sorted(set(errors))]
    return out


# ---------------------------------------------------------------------------------------------- (e)
def run_set_up(runs: int) -> list[str]:
    """Where a sweep run's time goes, in this process with a kept CoSimulation (what a worker does)."""
    from cosim.master import CoSimulation, RunOptions
    from cosim.ssp import load_ssp
    from fdsc_apps.paper import SWEEP_METRICS

    options = RunOptions(stop_time=10.0, step=STEP, record=tuple(SWEEP_METRICS.record), progress=False)
    started = time.perf_counter()
    sim = CoSimulation(load_ssp(NATIVE_SSP), options, reuse=True)
    construction = time.perf_counter() - started
    times: dict[str, list[float]] = {"initialize": [], "advance": []}

    def timed(name: str, function):
        def wrapper(*args, **kwargs):
            begun = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                times[name].append(time.perf_counter() - begun)

        return wrapper

    sim.initialize = timed("initialize", sim.initialize)  # type: ignore[method-assign]
    sim.coupling.advance = timed("advance", sim.coupling.advance)  # type: ignore[method-assign]
    totals, metrics = [], []
    try:
        for i in range(runs):
            begun = time.perf_counter()
            result = sim.run({"plant.m_h": 60.0 + i % 40})
            ran = time.perf_counter()
            SWEEP_METRICS.compute(result, 2.0, 10.0)
            metrics.append(time.perf_counter() - ran)
            totals.append(time.perf_counter() - begun)
    finally:
        sim.close()
    total, set_up, stepping = median(totals), median(times["initialize"]), median(times["advance"])
    return [
        line(
            "  native.sweep_run one 10 s run: whole / set-up (fmi2Reset, parameters, initialization) / "
            "stepping / metrics",
            f"{fmt(total * 1e3)} / {fmt(set_up * 1e3)} / {fmt(stepping * 1e3)} / {fmt(median(metrics) * 1e3)}",
            "ms",
        ),
        line(
            "  native.sweep_run loading the system once per worker (extract, load, wire)", construction, "s"
        ),
    ]


def sweep(n_runs: int, folder: Path, idle_wait: float = 300.0) -> list[str]:
    """The sweep of (e) and where its time goes: the runs on the workers, the rest (cluster start, the
    system's files sent to the workers, scheduling, results back), and the journal's appends timed alone."""
    from cosim import sweep as sw
    from cosim.sweep.journal import append_row
    from fdsc_apps.paper import run_paper_sweep

    masses = [i * (1500.0 / 9.8) / (n_runs // 2 - 1) for i in range(n_runs // 2)]
    runs = sw.Sweep.grid({"plant.m_h": masses, "controller.use_fuzzy": [False, True]})
    busy, waited = wait_for_idle(idle_wait)  # the machine is shared: the figure is for 2 free cores
    started = time.perf_counter()
    rows = run_paper_sweep(
        runs,
        ssp=NATIVE_SSP,
        stop_time=10.0,
        step=STEP,
        output=folder / "sweep.csv",
        workers=2,
        progress=False,
    )
    wall = time.perf_counter() - started
    failed = [r for r in rows if r["status"] != "ok"]
    cpu = sum(r["cpu_time_s"] or 0.0 for r in rows)
    on_workers = sum(r["wall_time_s"] for r in rows)
    columns = list(rows[0])
    journal = folder / "journal_alone.csv"
    appended = time.perf_counter()
    for row in rows:
        append_row(journal, columns, row)
    journal_time = time.perf_counter() - appended
    target = 20.0 * n_runs / 1000
    out = [
        line(
            f"native.sweep {len(rows)} runs of 10 s on the native SSP, 2 workers (cluster start included)",
            wall,
            "s",
            f"<= {target:g}",
        ),
        line(
            "  native.sweep per run on the workers (mean)",
            on_workers / len(rows),
            "s",
        ),
        line("  native.sweep the runs' time on the workers / 2 (the floor on 2 cores)", on_workers / 2, "s"),
        line(
            "  native.sweep the rest: cluster start, files to the workers, scheduling, results back",
            wall - on_workers / 2,
            "s",
        ),
        line(f"  native.sweep the journal's {len(rows)} appends (fsynced) alone", journal_time, "s"),
        line("  native.sweep CPU share of the runs (CPU time / wall time)", cpu / wall, "cores"),
        line(f"  native.sweep cores busy with other processes before it (waited {waited:.0f} s)", busy, ""),
    ]
    if failed:
        out.append(f"  note: {len(failed)} runs failed, first: {failed[0]['error']}")
    return out


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(
        argv,
        __doc__.splitlines()[0],
        lambda parser: parser.add_argument("--only", choices=ONLY, help="run this measurement alone"),
    )
    reps = repetitions(args, full=7, quick=3)
    _ensure_native()
    lines: list[str] = []
    emit(lines, line("native.load average at start (1 / 5 / 15 min)", load_text(), ""))
    emit(lines, line("native.cores busy with other processes at start", busy_cores(), ""))
    if args.only == "fmi3-loop":
        for text in fmi3_loop_cost(2 * reps + 1):
            emit(lines, text)
        emit(lines, line("native.load average at end (1 / 5 / 15 min)", load_text(), ""))
        return finish(lines, args)
    with tempfile.TemporaryDirectory(prefix="fdsc_native_speed_") as tmp:
        folder = Path(tmp)
        print("native_speed: (a) plant doStep ...", flush=True)
        for text in do_step_times(reps, 300 if args.quick else 1000):
            emit(lines, text)
        for text in do_step_instructions(50 if args.quick else 200):
            emit(lines, text)
        print("native_speed: (b) real-time factors ...", flush=True)
        for text in real_time_factors(reps, folder):
            emit(lines, text)
        for text in loop_cost(reps):
            emit(lines, text)
        for text in fmi3_loop_cost(2 * reps + 1):
            emit(lines, text)
        print("native_speed: (c) against libcosim ...", flush=True)
        for text in whole_process(reps, folder, 30.0, "libcosim", LIBCOSIM_CHILD, "<= 0.3"):
            emit(lines, text)
        print("native_speed: (d) against Ecos ...", flush=True)
        for text in whole_process(3 if args.quick else 5, folder, 300.0, "Ecos", ECOS_CHILD, "<= 1.5"):
            emit(lines, text)
        print("native_speed: (e) sweep ...", flush=True)
        for text in sweep(200 if args.quick else 1000, folder):
            emit(lines, text)
        for text in run_set_up(20 if args.quick else 100):
            emit(lines, text)
    emit(lines, line("native.load average at end (1 / 5 / 15 min)", load_text(), ""))
    return finish(lines, args)


if __name__ == "__main__":
    main()
