"""How the master's wall time scales: with the simulated time (1, 10, 60 s at 1 ms; 600 s with --long) and
with the communication step (0.1, 0.5, 1, 5, 10 ms over 2 s), paper scenario, Fuzzy-DSC, Gauss-Seidel.

Each sweep is fitted with wall = a + b * n_steps, weighted by 1/wall (the sizes span two decades and the
noise is proportional), and the same for the process's CPU time, which other processes on the 2 cores
inflate less; the linearity targets (R^2 >= 0.999, max relative residual <= 10 %, about twice the run-to-run
noise here) apply to it. The slope b is the cost of one communication step. Sizes alternate within each
repetition.

Run: ``.venv/bin/python bench/scaling.py [--quick] [--long]``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence

from _common import emit, ensure_fmus, finish, fit_line, fmt, line, median, parse_args, repetitions


def sweep(
    fmu_dir, cases: list[tuple[float, float]], reps: int
) -> dict[tuple[float, float], tuple[float, float]]:
    """Median (wall, CPU) time [s] of each (stop_time, step) case; wall from result.statistics (the stepping
    loop), CPU = this process's CPU time over the same call (immune to other processes taking the cores)."""
    from cosim.master import simulate
    from fdsc_apps.scenario import paper_system

    walls: dict[tuple[float, float], list[float]] = {case: [] for case in cases}
    cpus: dict[tuple[float, float], list[float]] = {case: [] for case in cases}
    for _ in range(reps):
        for stop_time, step in cases:
            cpu = time.process_time()
            result = simulate(
                paper_system(fmu_dir, use_fuzzy=True), stop_time=stop_time, step=step, progress=False
            )
            cpus[(stop_time, step)].append(time.process_time() - cpu)
            walls[(stop_time, step)].append(result.statistics["wall_time_s"])
    return {case: (median(walls[case]), median(cpus[case])) for case in cases}


def report(
    label: str, medians: dict[tuple[float, float], tuple[float, float]], linear_target: bool
) -> list[str]:
    cases = list(medians)
    n_steps = [int(round(stop_time / step)) for stop_time, step in cases]
    walls = [medians[c][0] for c in cases]
    cpus = [medians[c][1] for c in cases]
    out = []
    for (stop_time, step), n, wall, cpu in zip(cases, n_steps, walls, cpus):
        out.append(
            line(
                f"scaling.{label} {fmt(stop_time)} s at {fmt(step * 1e3)} ms ({n} steps): wall, per step "
                "(CPU per step)",
                f"{fmt(wall)} s, {fmt(wall / n * 1e6)} us ({fmt(cpu / n * 1e6)} us)",
                "",
            )
        )
    for what, values, target in (("wall", walls, False), ("CPU", cpus, linear_target)):
        a, b, r2, residual = fit_line(n_steps, values, relative=True)
        out.append(
            line(
                f"scaling.{label} fit {what} = a + b n: slope b (intercept a = {fmt(a)} s)",
                b * 1e6,
                "us/step",
            )
        )
        out.append(line(f"scaling.{label} fit {what} R^2", r2, "", ">= 0.999" if target else None, digits=6))
        out.append(
            line(
                f"scaling.{label} fit {what} max relative residual",
                100 * residual,
                "%",
                "<= 10" if target else None,
            )
        )
    return out


def integrator_work(steps: Sequence[float], stop_time: float) -> list[str]:
    """Plant integrator steps and model evaluations per communication step (in-process, same cores)."""
    from fdsc_apps.inprocess import run_in_process

    parts = []
    for step in steps:
        s = run_in_process(use_fuzzy=True, stop_time=stop_time, step=step).statistics
        n = int(round(stop_time / step))
        parts.append(
            f"{fmt(step * 1e3)} ms: {s['integrator_steps'] / n:.2f} RK steps, "
            f"{s['model_evaluations'] / n:.2f} evaluations"
        )
    return [
        "  plant work per communication step (why the per-step cost grows with the step): " + "; ".join(parts)
    ]


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(
        argv,
        __doc__.splitlines()[0],
        lambda p: p.add_argument("--long", action="store_true", help="also 600 s of simulated time"),
    )
    reps = repetitions(args, full=5, quick=2)
    fmu_dir = ensure_fmus()
    lines: list[str] = []
    load = os.getloadavg()
    emit(
        lines,
        line(
            "scaling.machine load average at start (1 min; other processes slow wall time more than CPU "
            "time)",
            load[0],
            "",
        ),
    )
    times = [1.0, 5.0, 10.0] if args.quick else [1.0, 10.0, 60.0]
    if args.long:
        times.append(600.0)
    print(f"scaling: simulated time {times} s, {reps} repetitions ...", flush=True)
    medians = sweep(fmu_dir, [(t, 1e-3) for t in times], reps if not args.long else max(1, reps // 2))
    for text in report("time", medians, linear_target=True):
        emit(lines, text)
    steps = [1e-4, 5e-4, 1e-3, 5e-3, 1e-2]
    print(f"scaling: communication step {steps} s over 2 s ...", flush=True)
    medians = sweep(fmu_dir, [(2.0, h) for h in steps], reps)
    for text in report("step", medians, linear_target=False):
        emit(lines, text)
    for text in integrator_work(steps, 2.0):
        emit(lines, text)
    return finish(lines, args)


if __name__ == "__main__":
    main()
