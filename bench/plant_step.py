"""Cost of one plant step: the Platform4DOF FMU's 1 ms doStep, and the core's cost and accuracy per tolerance.

(a) Median time of one 1 ms ``doStep`` of Platform4DOF.fmu through fmpy's FMU2Slave, inputs held at the
    hover force with the person seated (and, because the exact hover keeps the state at rest so that the
    plant's model-term cache answers every stage, also a few newtons off hover so that the state moves).
(b) PlatformSimulator.step(1e-3) against rtol in 1e-4..1e-9 (atol = rtol*1e-3) for Bogacki-Shampine 3(2)
    and Dormand-Prince 5(4), on the commands of a closed-loop Fuzzy-DSC run (fdsc_apps.inprocess) replayed open
    loop: leg error against a DOP853 reference (scipy, rtol 1e-12, atol 1e-14, each 1 ms interval integrated
    separately with the same held inputs, right-hand side rebuilt from plant_fmu.dynamics.accelerations plus
    the end-stop forces; cross-checked against the same class at rtol 1e-12). The open loop is unstable (the
    person's CoM sits above the panel), so a free 10 s replay amplifies any difference about 16x per second;
    the error is therefore taken per 1 ms step from each state of the closed-loop run (the reference interval
    started from the same state: identical inputs and states for all settings), plus a free replay over 1 s
    and the closed loop over the whole run. Wall time and model evaluations per step, Pareto front, which
    default to keep, and an end-stop entry per setting.
(c) One model evaluation (dynamics_generated.model_terms) against one 4x4 solve (dynamics.solve_spd4).

Run: ``.venv/bin/python bench/plant_step.py [--quick]``.
"""

from __future__ import annotations

import cProfile
import math
import time
from collections.abc import Sequence

import numpy as np
from _common import (
    STEP,
    LoadedFmu,
    emit,
    ensure_fmus,
    finish,
    fmt,
    fmu_cores,
    hover_forces,
    line,
    median,
    parse_args,
    profile_top,
    repetitions,
    time_per_call,
)

from fdsc_apps.inprocess import MEASURED

RTOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
INTEGRATORS = {0: "BS32", 1: "DP54"}
DEFAULT = (0, 1e-6, 1e-9)
TARGET_EVALS = 4.0
TARGET_ERROR = 1e-7
OFF_HOVER = 5.0  # [N] added to F1 for the "moving" doStep measurement


# ---------------------------------------------------------------------------------------------- (a)
def fmu_do_step(fmu_dir, reps: int, steps: int) -> list[str]:
    """Median 1 ms doStep of Platform4DOF.fmu through fmpy's FMU2Slave (high level and raw ctypes)."""
    from plant_fmu.parameters import PlatformParameters
    from plant_fmu.platform import PlatformSimulator

    hover = hover_forces()
    fmu = LoadedFmu(fmu_dir / "Platform4DOF.fmu", "plant")
    names = ("F1", "F2", "F3", "tau_gamma")
    vrs = [fmu.vr[n] for n in names]
    out = []
    cases = (("hover", hover), ("off_hover", (hover[0] + OFF_HOVER, *hover[1:])))
    per_step: dict[tuple[str, str], list[float]] = {
        (c, a): [] for c, _ in cases for a in ("fmpy", "raw", "core")
    }
    evaluations: dict[tuple[str, str], list[float]] = {key: [] for key in per_step}

    def run_fmu(api: str, forces) -> None:
        before = {id(o) for o in fmu_cores("PlatformSimulator")}
        slave = fmu.start()
        core = [o for o in fmu_cores("PlatformSimulator") if id(o) not in before]
        slave.setReal(vrs, list(forces))
        do_step = slave._functions["fmi2DoStep"]
        component = slave.component
        evals0 = core[0].model_evaluations if core else 0
        times = per_step[(label, api)]
        for k in range(steps):
            t = k * STEP
            started = time.perf_counter()
            if api == "fmpy":
                slave.doStep(t, STEP)
            else:
                do_step(component, t, STEP, 1)
            times.append(time.perf_counter() - started)
        if core:
            evaluations[(label, api)].append((core[0].model_evaluations - evals0) / steps)
        fmu.stop()

    def run_core(forces) -> None:  # the same inputs on the core alone (no FMI)
        sim = PlatformSimulator(PlatformParameters())
        sim.set_inputs(forces)
        times = per_step[(label, "core")]
        for _ in range(steps):
            started = time.perf_counter()
            sim.step(STEP)
            times.append(time.perf_counter() - started)

    try:
        # fmpy, raw and core alternate within every repetition, so that they share the machine's noise
        for _ in range(reps):
            for label, forces in cases:
                run_fmu("fmpy", forces)
                run_fmu("raw", forces)
                run_core(forces)
    finally:
        fmu.close()
    results = {
        key: (median(v), median(evaluations[key]) if evaluations[key] else math.nan)
        for key, v in per_step.items()
    }
    core_times = {label: results[(label, "core")][0] for label, _ in cases}
    t_hover, e_hover = results[("hover", "fmpy")]
    t_moving, e_moving = results[("off_hover", "fmpy")]
    out.append(
        line(
            "plant.fmu_doStep_1ms_hover (fmpy FMU2Slave.doStep, person on, held hover force "
            f"{hover[0]:.0f} N/leg; model evaluations/step {fmt(e_hover)})",
            t_hover * 1e6,
            "us",
        )
    )
    out.append(
        line(
            f"plant.fmu_doStep_1ms_off_hover (F1 + {OFF_HOVER:g} N, state moving; model evaluations/step "
            f"{fmt(e_moving)})",
            t_moving * 1e6,
            "us",
        )
    )
    out.append(
        line(
            "plant.fmu_doStep_1ms_raw_ctypes (hover / off hover)",
            f"{fmt(results[('hover', 'raw')][0] * 1e6)} / {fmt(results[('off_hover', 'raw')][0] * 1e6)}",
            "us",
        )
    )
    out.append(
        line(
            "plant.core_step_1ms (PlatformSimulator.step, no FMI; hover / off hover)",
            f"{fmt(core_times['hover'] * 1e6)} / {fmt(core_times['off_hover'] * 1e6)}",
            "us",
        )
    )
    out.append(
        line(
            "plant.fmi_overhead_per_doStep (fmpy doStep - core step, off hover)",
            (t_moving - core_times["off_hover"]) * 1e6,
            "us",
        )
    )
    return out


# ---------------------------------------------------------------------------------------------- (b)
STATE_COLUMNS = MEASURED


def closed_loop_inputs(stop_time: float) -> tuple[list[tuple[float, float, float, float]], np.ndarray]:
    """Commands (F1, F2, F3, tau_gamma) of a closed-loop Fuzzy-DSC run, one per 1 ms interval, and the plant
    state at every communication point."""
    from fdsc_apps.inprocess import run_in_process

    result = run_in_process(use_fuzzy=True, stop_time=stop_time, step=STEP)
    columns = ("controller.F1", "controller.F2", "controller.F3", "controller.tau_gamma")
    forces = np.column_stack([result[c] for c in columns])[:-1]
    states = np.column_stack([result[c] for c in STATE_COLUMNS])
    return [tuple(row) for row in forces.tolist()], states


def _reference_rhs():
    """Right-hand side for scipy: dynamics.accelerations plus the plant's own end-stop forces and weight."""
    from plant_fmu.dynamics import accelerations, pack_parameters
    from plant_fmu.parameters import PlatformParameters
    from plant_fmu.platform import PlatformSimulator

    p = PlatformParameters()
    P = pack_parameters(p)
    a, l0 = p.a, p.l0
    plant = PlatformSimulator(
        p
    )  # only for its end_stop_forces and person_weight (kept in sync with the model)

    def rhs(t, y, f):
        y = y.tolist()
        stops = plant.end_stop_forces(y)
        F = (f[0] + stops[0], f[1] + stops[1], f[2] + stops[2], f[3])
        return [y[4], y[5], y[6], y[7], *accelerations(P, a, l0, y[:4], y[4:], F, plant.person_weight(t))]

    def held(f):
        return (
            max(-p.F_max, min(p.F_max, f[0])),
            max(-p.F_max, min(p.F_max, f[1])),
            max(-p.F_max, min(p.F_max, f[2])),
            max(-p.tau_max, min(p.tau_max, f[3])),
        )

    return rhs, held, (l0, l0, l0, 0.0, 0.0, 0.0, 0.0, 0.0)


def scipy_interval(rhs, y0, k: int, f) -> np.ndarray:
    """DOP853 (rtol 1e-12, atol 1e-14) over the k-th 1 ms interval from y0 with the held inputs f."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(rhs, (k * STEP, (k + 1) * STEP), y0, method="DOP853", rtol=1e-12, atol=1e-14, args=(f,))
    if not sol.success:
        raise RuntimeError(f"reference integration failed in interval {k}: {sol.message}")
    return sol.y[:, -1]


def scipy_from_states(states: np.ndarray, forces: Sequence[tuple]) -> np.ndarray:
    """Reference end state of every interval k started from states[k] (the closed-loop trajectory)."""
    rhs, held, _ = _reference_rhs()
    return np.array([scipy_interval(rhs, states[k], k, held(f)) for k, f in enumerate(forces)])


def scipy_free(forces: Sequence[tuple]) -> np.ndarray:
    """Free open-loop reference: the 8 states at every communication point, interval after interval."""
    rhs, held, y0 = _reference_rhs()
    y = np.array(y0)
    states = np.empty((len(forces) + 1, 8))
    states[0] = y
    for k, f in enumerate(forces):
        y = scipy_interval(rhs, y, k, held(f))
        states[k + 1] = y
    return states


def new_simulator(settings, y: Sequence[float] | None = None, t: float = 0.0):
    from plant_fmu.parameters import PlatformParameters
    from plant_fmu.platform import PlatformSimulator

    sim = PlatformSimulator(PlatformParameters(), settings)
    if y is not None:
        sim.y = [float(v) for v in y]
        sim.t = t
        sim.in_contact = [sim._contact(i, sim.y[i]) for i in range(3)]
    return sim


def local_error(settings, forces: Sequence[tuple], starts: np.ndarray, ends: np.ndarray) -> float:
    """Max leg error of one 1 ms step from starts[k] against the reference end state ends[k] [m]."""
    sim = new_simulator(settings)
    worst = 0.0
    for k, f in enumerate(forces):
        sim.y = starts[k].tolist()
        sim.t = k * STEP
        sim.set_inputs(f)
        sim.step(STEP)
        r = ends[k]
        worst = max(worst, abs(sim.y[0] - r[0]), abs(sim.y[1] - r[1]), abs(sim.y[2] - r[2]))
    return worst


def open_loop_legs(settings, forces: Sequence[tuple]) -> np.ndarray:
    """Free open-loop replay: leg lengths at every communication point (may raise IntegrationError)."""
    sim = new_simulator(settings)
    legs = np.empty((len(forces) + 1, 3))
    legs[0] = sim.y[:3]
    for k, f in enumerate(forces):
        sim.set_inputs(f)
        sim.step(STEP)
        legs[k + 1] = sim.y[:3]
    return legs


def closed_loop(settings, stop_time: float):
    """In-process closed loop (same controller and reference) with this plant setting: legs, evals/step."""
    from fdsc_apps.inprocess import run_in_process

    result = run_in_process(use_fuzzy=True, stop_time=stop_time, step=STEP, integrator=settings)
    legs = np.column_stack([result[c] for c in ("plant.l1", "plant.l2", "plant.l3")])
    steps = int(round(stop_time / STEP))
    return legs, result.statistics["model_evaluations"] / steps


def window_times(
    settings_list, forces: Sequence[tuple], start_state: Sequence[float], start: int, length: int, reps: int
) -> list[float]:
    """Median wall time of one core step per setting: ``reps`` replays of forces[start:start+length] from the
    reference state at ``start``, the settings taken in turn within each repetition (noise hits all alike)."""
    chunk = forces[start : start + length]
    times: list[list[float]] = [[] for _ in settings_list]
    for _ in range(reps):
        for i, settings in enumerate(settings_list):
            sim = new_simulator(settings, start_state, start * STEP)
            started = time.perf_counter()
            for f in chunk:
                sim.set_inputs(f)
                sim.step(STEP)
            times[i].append((time.perf_counter() - started) / len(chunk))
    return [median(t) for t in times]


def pareto(points: list[tuple[float, float]]) -> list[bool]:
    """True for the points no other point beats in both coordinates (lower is better in both)."""
    flags = []
    for i, (c, e) in enumerate(points):
        dominated = any(
            (c2 <= c and e2 <= e) and (c2 < c or e2 < e) for j, (c2, e2) in enumerate(points) if j != i
        )
        flags.append(not dominated)
    return flags


def end_stop_entry(settings_list) -> list[str]:
    """Leg 1 runs into its lower end stop at 0.4 m/s under the hover forces: 20 ms per setting (the sweep's
    settings plus two tighter ones)."""
    from plant_fmu.platform import IntegratorSettings

    extra = [
        IntegratorSettings(rtol=1e-10, atol=1e-13, integrator=0),
        IntegratorSettings(rtol=1e-12, atol=1e-15, integrator=1),
    ]
    parts, failed_in_sweep, failed_extra = [], [], []
    for settings in [*settings_list, *extra]:
        sim = new_simulator(settings, (0.2502, 0.5, 0.5, 0.0, -0.4, 0.0, 0.0, 0.0))
        sim.set_inputs(hover_forces())
        name = f"{INTEGRATORS[settings.integrator]} {settings.rtol:.0e}"
        try:
            for _ in range(20):
                sim.step(STEP)
            parts.append(f"{name}: {sim.model_evaluations}")
        except Exception as exc:  # noqa: BLE001 - the failure is the finding
            parts.append(f"{name}: FAILS")
            (failed_extra if settings in extra else failed_in_sweep).append(
                f"{name} ({str(exc).split(': ', 1)[-1][:70]})"
            )
    out = [
        line(
            "plant.end_stop_entry (l1 enters l_min at 0.4 m/s under the hover forces, 20 steps of 1 ms, 60 "
            "evaluations without contact): settings of the sweep that fail",
            len(failed_in_sweep),
            "",
            "<= 0",
        )
    ]
    out.append("  model evaluations over the 20 steps: " + "; ".join(parts))
    failed = failed_in_sweep + failed_extra
    default_evals = next((p.split(": ")[1] for p in parts if p.startswith("BS32 1e-06")), "?")
    out.append(
        f"  entering the stop at the default setting costs {default_evals} evaluations instead of 60 (stiff "
        "contact, k_stop = 1e6 N/m, under an explicit integrator with error control)"
    )
    if failed:
        out.append(
            "  the end-stop force max(0, k (l_min - l) - c dl) jumps from 0 to c |dl| = 4000 N at contact (a "
            "discontinuous right-hand side, no event location): every setting pays many rejected steps, and "
            "tight ones fail (step below 1e-12 t): " + "; ".join(failed)
        )
    return out


def tolerance_sweep(quick: bool, reps: int) -> tuple[list[str], dict]:
    from plant_fmu.platform import IntegratorSettings

    out = []
    stop_time = 2.0 if quick else 10.0
    window_start, window_length = int(round(1.0 / STEP)), int(round((0.5 if quick else 1.0) / STEP))
    forces, states = closed_loop_inputs(stop_time)
    started = time.perf_counter()
    ends = scipy_from_states(states, forces)
    reference_wall = time.perf_counter() - started
    free = scipy_free(forces[:window_start])
    tight = IntegratorSettings(rtol=1e-12, atol=1e-15, integrator=1)
    cross = local_error(tight, forces, states, ends)
    out.append(
        line(
            f"plant.reference_cross_check (DOP853 scipy vs PlatformSimulator DP54 rtol 1e-12, one 1 ms "
            f"step from each closed-loop state, {stop_time:g} s; the reference took {reference_wall:.1f} s)",
            cross,
            "m",
            "<= 1e-9",
        )
    )
    # the open loop is unstable (seated person's CoM 0.4 m above the panel): differences grow exponentially,
    # so a long free replay measures the instability, not the integrator; show how fast (default vs DP54 1e-12)
    try:
        legs = open_loop_legs(IntegratorSettings(), forces)
        tight_legs = open_loop_legs(tight, forces)
        growth = np.abs(legs - tight_legs).max(axis=1)
        marks = [t for t in (0.5, 1.0, 2.0, 5.0, 8.0, 10.0) if t <= stop_time]
        text = ", ".join(f"{fmt(growth[int(round(t / STEP))], 2)} m at {t:g} s" for t in marks)
        rate = math.log(growth[int(round(2.0 / STEP))] / growth[int(round(1.0 / STEP))])
    except Exception as exc:  # noqa: BLE001
        text, rate = f"failed: {exc}", math.nan
    out.append(
        line(
            "plant.open_loop_error_growth (free replay of the recorded commands, default vs DP54 1e-12: "
            f"{text})",
            math.exp(rate),
            "x per s",
        )
    )
    cl_reference, _ = closed_loop(tight, stop_time)
    rows = []
    settings_list = []
    for integrator in INTEGRATORS:
        for rtol in RTOLS:
            settings = IntegratorSettings(rtol=rtol, atol=rtol * 1e-3, integrator=integrator)
            row = {"integrator": integrator, "rtol": rtol, "atol": rtol * 1e-3, "settings": settings}
            row["local"] = local_error(settings, forces, states, ends)
            try:
                legs = open_loop_legs(settings, forces[:window_start])
                row["open1s"] = float(np.max(np.abs(legs - free[:, :3])))
            except Exception:  # noqa: BLE001
                row["open1s"] = math.nan
            try:
                legs, row["evals"] = closed_loop(settings, stop_time)
                row["closed"] = float(np.max(np.abs(legs - cl_reference)))
            except Exception:  # noqa: BLE001
                row["closed"], row["evals"] = math.nan, math.inf
            rows.append(row)
            settings_list.append(settings)
    walls = window_times(settings_list, forces, states[window_start], window_start, window_length, reps)
    for r, wall in zip(rows, walls):
        r["error"] = max(r["local"], r["closed"])
        r["wall"] = wall
    front = pareto([(r["evals"], r["error"]) for r in rows])
    out.append(
        f"tolerance sweep, inputs = the commands of a {stop_time:g} s closed-loop Fuzzy-DSC run. Errors [m]: "
        "'1 step' = max leg error of one 1 ms step from each state of the closed-loop run against DOP853 "
        "from the same state (identical inputs and states for all settings); 'open 1 s' = free open-loop "
        "replay over the first second against a free DOP853 replay; 'closed "
        f"{stop_time:g} s' = closed loop with this setting vs the same loop with DP54 rtol 1e-12. evals/step "
        f"from the closed loop; wall/step: median of {reps} replays of {window_length} steps from t = 1 s; "
        "P = Pareto front in (evals/step, max of the 1-step and closed-loop errors)"
    )
    out.append(
        f"  {'integrator':<10} {'rtol':>7} {'atol':>7} {'1 step':>10} {'open 1 s':>10} "
        f"{'closed':>10} {'evals/step':>10} {'wall/step us':>12}"
    )
    for r, on_front in zip(rows, front):
        is_default = (
            r["integrator"] == DEFAULT[0]
            and math.isclose(r["rtol"], DEFAULT[1])
            and math.isclose(r["atol"], DEFAULT[2])
        )
        mark = ("P" if on_front else " ") + (" <- current default" if is_default else "")
        out.append(
            f"  {INTEGRATORS[r['integrator']]:<10} {r['rtol']:>7.0e} {r['atol']:>7.0e} {r['local']:>10.2e} "
            f"{r['open1s']:>10.2e} {r['closed']:>10.2e} {r['evals']:>10.3f} {r['wall'] * 1e6:>12.1f} {mark}"
        )
    default_row = next(
        r for r in rows if r["integrator"] == DEFAULT[0] and math.isclose(r["rtol"], DEFAULT[1])
    )
    good = [r for r in rows if r["error"] <= TARGET_ERROR and r["evals"] <= TARGET_EVALS]
    out.append(
        line(
            "plant.default_BS32_1e-6 model evaluations per 1 ms step (closed loop)",
            default_row["evals"],
            "",
            f"<= {TARGET_EVALS:g}",
        )
    )
    out.append(
        line(
            "plant.default_BS32_1e-6 max leg error, one 1 ms step from each closed-loop state",
            default_row["local"],
            "m",
            f"<= {TARGET_ERROR:g}",
        )
    )
    out.append(
        line(
            f"plant.default_BS32_1e-6 max leg error, closed loop {stop_time:g} s",
            default_row["closed"],
            "m",
            f"<= {TARGET_ERROR:g}",
        )
    )
    out.append(line("plant.default_BS32_1e-6 wall per core step", default_row["wall"] * 1e6, "us"))
    if good:
        best = min(good, key=lambda r: (round(r["evals"], 2), r["error"]))
        name = f"{INTEGRATORS[best['integrator']]} rtol={best['rtol']:.0e} atol={best['atol']:.0e}"
        keep = default_row in good and round(default_row["evals"], 2) <= round(best["evals"], 2)
        text = (
            "keep the current default BS32 rtol=1e-6 atol=1e-9"
            if keep
            else f"consider {name}: cheaper than the current default within the targets"
        )
        out.append(
            line(
                f"plant.default_choice ({len(good)} of {len(rows)} settings meet both targets; "
                f"cheapest {name}: {best['evals']:.3f} evals/step, error {best['error']:.2e} m)",
                text,
                "",
                f"<= {TARGET_EVALS:g} evals/step and <= {TARGET_ERROR:g} m",
                met=True,
            )
        )
    else:
        out.append(
            line(
                "plant.default_choice",
                "no setting meets both targets",
                "",
                f"<= {TARGET_EVALS:g} evals/step and <= {TARGET_ERROR:g} m",
                met=False,
            )
        )
    out.append(
        f"  default chosen: BS32 rtol=1e-6 atol=1e-9 (on the Pareto front: "
        f"{'yes' if front[rows.index(default_row)] else 'no'}). Rows repeat because the step is capped at "
        "the 1 ms interval and is never rejected there: above rtol ~1e-8 the tolerance does not act."
    )
    out.extend(end_stop_entry(settings_list))
    # where the time of one default step goes
    profile = cProfile.Profile()
    sim = new_simulator(IntegratorSettings())
    profile.enable()
    for f in forces[:2000]:
        sim.set_inputs(f)
        sim.step(STEP)
    profile.disable()
    out.append(
        "cProfile top-8 (own time) of 2000 default core steps (profiler inflates the small functions):"
    )
    out.extend(profile_top(profile, 8))
    return out, default_row


# ---------------------------------------------------------------------------------------------- (c)
def evaluation_cost(reps: int, step_wall: float, step_evals: float) -> list[str]:
    from fmu_support.kinematics import forward_kinematics
    from plant_fmu.dynamics import pack_parameters, solve_spd4
    from plant_fmu.dynamics_generated import model_terms
    from plant_fmu.parameters import PlatformParameters
    from plant_fmu.platform import PlatformSimulator

    p = PlatformParameters()
    P = pack_parameters(p)
    alpha, beta = 0.021, -0.013
    rates = (0.05, -0.02, 0.03, 0.1)
    terms = model_terms(P, alpha, beta, *rates)
    rhs = (500.0, 480.0, 510.0, 3.0)
    number = 3000 if reps < 5 else 5000
    t_terms = time_per_call(lambda: model_terms(P, alpha, beta, *rates), number, reps)
    t_solve = time_per_call(lambda: solve_spd4(terms[:10], rhs), number, reps)
    t_fk = time_per_call(lambda: forward_kinematics(p.a, p.l0, 0.51, 0.49, 0.50), number, reps)
    sim = PlatformSimulator(p)
    sim.set_inputs(rhs)
    states = ([0.51, 0.49, 0.50, 0.01, *rates], [0.511, 0.489, 0.501, 0.011, *rates])
    counter = [0]

    def derivative() -> None:  # alternate two states so that the term cache always misses
        counter[0] ^= 1
        sim.derivative(0.0, states[counter[0]])

    t_derivative = time_per_call(derivative, number, reps)
    out = [
        line("plant.model_terms (one model evaluation, dynamics_generated)", t_terms * 1e6, "us"),
        line("plant.solve_spd4 (one 4x4 LDL^T solve)", t_solve * 1e6, "us"),
        line("plant.model_terms / solve_spd4", t_terms / t_solve, "x"),
        line("plant.forward_kinematics", t_fk * 1e6, "us"),
        line(
            "plant.derivative (terms + kinematics + end stops + solve, cache missing)",
            t_derivative * 1e6,
            "us",
        ),
    ]
    # a BS32 step calls derivative() 4 times (k0 from the cache of the last stage, 3 stages)
    share = step_evals * t_derivative / step_wall
    out.append(
        line(
            f"plant.default step share in derivative evaluations ({step_evals:.2f} evals x "
            f"{t_derivative * 1e6:.1f} us of {step_wall * 1e6:.1f} us per step; the rest is the generic "
            "Runge-Kutta stage/error loops and bookkeeping)",
            100 * share,
            "%",
        )
    )
    return out


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(argv, __doc__.splitlines()[0])
    reps = repetitions(args)
    fmu_dir = ensure_fmus()
    lines: list[str] = []
    print("plant_step: (a) FMU doStep ...", flush=True)
    for text in fmu_do_step(fmu_dir, reps, 300 if args.quick else 1000):
        emit(lines, text)
    print("plant_step: (b) tolerance sweep ...", flush=True)
    sweep, default_row = tolerance_sweep(args.quick, reps)
    for text in sweep:
        emit(lines, text)
    print("plant_step: (c) model evaluation vs solve ...", flush=True)
    for text in evaluation_cost(reps, default_row["wall"], default_row["evals"]):
        emit(lines, text)
    return finish(lines, args)


if __name__ == "__main__":
    main()
