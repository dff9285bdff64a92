"""Per-call cost of fmi2GetReal / fmi2SetReal (1 and 16 values) and fmi2DoStep on each of the three FMUs.

Each call is timed through fmpy's high-level FMU2Slave methods (which build ctypes arrays on every call and
check the status) and through the raw ctypes functions with preallocated arrays
(``slave._functions["fmi2GetReal"]`` etc.), which is what cosim/master.py uses. Baselines in the same run:
a Python no-op call and a ctypes call of a trivial C function. Then the FMI calls the master makes per
communication step are counted on a real run, and compared with a per-connection master.

Run: ``.venv/bin/python bench/fmi_call_cost.py [--quick]``.
"""

from __future__ import annotations

import ctypes
import time
from collections import Counter
from collections.abc import Sequence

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
    repetitions,
    time_per_call,
)


def paired(fn_a, fn_b, number: int, reps: int) -> tuple[float, float]:
    """Median per-call time of fn_a and fn_b [s], their blocks alternating so that both see the same noise."""
    a_blocks, b_blocks = [], []
    for _ in range(reps):
        for fn, blocks in ((fn_a, a_blocks), (fn_b, b_blocks)):
            started = time.perf_counter()
            for _ in range(number):
                fn()
            blocks.append((time.perf_counter() - started) / number)
    return median(a_blocks), median(b_blocks)


FMUS = (("reference", "MotionReference"), ("controller", "FuzzyDSCController"), ("plant", "Platform4DOF"))
OFF_HOVER = 5.0  # [N] on F1 so that the plant's state moves (at the exact hover its term cache answers all)


def _arrays(vrs: list[int], values: list[float] | None = None):
    n = len(vrs)
    vr_array = (ctypes.c_uint * n)(*vrs)
    value_array = (ctypes.c_double * n)(*(values or [0.0] * n))
    return vr_array, value_array


def baselines(number: int, reps: int) -> list[str]:
    libc = ctypes.CDLL(None)
    labs = libc.labs
    labs.argtypes = [ctypes.c_long]
    labs.restype = ctypes.c_long

    def noop() -> None:
        pass

    t_py = time_per_call(noop, number, reps)
    t_c = time_per_call(lambda: labs(-3), number, reps)
    return [
        line("baseline.python_noop_call", t_py * 1e6, "us"),
        line("baseline.ctypes_call_trivial_C (libc labs)", t_c * 1e6, "us"),
    ]


def settable_inputs(fmu: LoadedFmu, slave) -> tuple[list[int], list[float], str]:
    """Sixteen (vr, value) pairs of Real inputs at their current values; cycled when there are fewer."""
    inputs = fmu.reals("input")
    if not inputs:
        return [], [], "no inputs"
    current = slave.getReal(inputs)
    vrs = [inputs[i % len(inputs)] for i in range(16)]
    values = [current[i % len(inputs)] for i in range(16)]
    note = "" if len(inputs) >= 16 else f"its {len(inputs)} inputs repeated"
    return vrs, values, note


def measure_fmu(
    instance: str, fmu: LoadedFmu, number: int, reps: int, step_count: int
) -> tuple[list[str], dict]:
    out = []
    costs: dict[str, float] = {}
    hover = hover_forces()
    plant_inputs = {"F1": hover[0] + OFF_HOVER, "F2": hover[1], "F3": hover[2], "tau_gamma": hover[3]}
    slave = fmu.start()
    if instance == "plant":
        slave.setReal([fmu.vr[n] for n in plant_inputs], list(plant_inputs.values()))
    fn = slave._functions
    component = slave.component
    get_raw, set_raw, do_step_raw = fn["fmi2GetReal"], fn["fmi2SetReal"], fn["fmi2DoStep"]
    outputs = fmu.reals("output")
    reals = outputs + [v for v in fmu.reals() if v not in outputs]
    get16 = reals[:16]
    get1 = reals[:1]
    g1_vr, g1_val = _arrays(get1)
    g16_vr, g16_val = _arrays(get16)
    results = {
        "getReal(1)": (
            time_per_call(lambda: slave.getReal(get1), number, reps),
            time_per_call(lambda: get_raw(component, g1_vr, 1, g1_val), number, reps),
        ),
        "getReal(16)": (
            time_per_call(lambda: slave.getReal(get16), number, reps),
            time_per_call(lambda: get_raw(component, g16_vr, 16, g16_val), number, reps),
        ),
    }
    set_vrs, set_values, note = settable_inputs(fmu, slave)
    if set_vrs:
        s1_vr, s1_val = _arrays(set_vrs[:1], set_values[:1])
        s16_vr, s16_val = _arrays(set_vrs, set_values)
        results["setReal(1)"] = (
            time_per_call(lambda: slave.setReal(set_vrs[:1], set_values[:1]), number, reps),
            time_per_call(lambda: set_raw(component, s1_vr, 1, s1_val), number, reps),
        )
        results["setReal(16)"] = (
            time_per_call(lambda: slave.setReal(set_vrs, set_values), number, reps),
            time_per_call(lambda: set_raw(component, s16_vr, 16, s16_val), number, reps),
        )
        if instance == "controller":
            # what the master does per step: all 16 inputs, then all 16 outputs (one controller evaluation)
            def set_get() -> None:
                set_raw(component, s16_vr, 16, s16_val)
                get_raw(component, g16_vr, 16, g16_val)

            costs["set16+get16"] = time_per_call(set_get, number // 4, reps)
    fmu.stop()
    # doStep: a fresh instance per repetition (the plant's state drifts under the held off-hover forces);
    # fmpy and raw alternate within each repetition so that both see the same noise
    blocks: dict[str, list[float]] = {"fmpy": [], "raw": []}
    for _ in range(reps):
        for api in ("fmpy", "raw"):
            slave = fmu.start()
            if instance == "plant":
                slave.setReal([fmu.vr[n] for n in plant_inputs], list(plant_inputs.values()))
            component = slave.component
            do_step_raw = slave._functions["fmi2DoStep"]
            started = time.perf_counter()
            if api == "fmpy":
                for k in range(step_count):
                    slave.doStep(k * STEP, STEP)
            else:
                for k in range(step_count):
                    do_step_raw(component, k * STEP, STEP, 1)
            blocks[api].append((time.perf_counter() - started) / step_count)
            fmu.stop()
    for api, values in blocks.items():
        costs[f"doStep_{api}"] = median(values)
    results["doStep(1 ms)"] = (costs["doStep_fmpy"], costs["doStep_raw"])
    for call, (t_fmpy, t_raw) in results.items():
        extra = f", {note}" if call.startswith("setReal(16)") and note else ""
        if call.startswith("doStep") and instance == "controller":
            extra = ", includes one output evaluation: doStep marks the outputs stale"
        if call.startswith("doStep") and instance == "plant":
            extra = f", F1 hover + {OFF_HOVER:g} N"
        out.append(
            line(
                f"{instance}.{call} fmpy / raw ctypes{extra}",
                f"{fmt(t_fmpy * 1e6)} / {fmt(t_raw * 1e6)}",
                "us",
            )
        )
        costs[f"{call}_raw"] = t_raw
        costs[f"{call}_fmpy"] = t_fmpy
    if "setReal(1)" not in results:
        out.append(line(f"{instance}.setReal", "n/a (the FMU has no inputs)"))
    if "set16+get16" in costs:
        evaluation = costs["set16+get16"] - costs["setReal(16)_raw"] - costs["getReal(16)_raw"]
        out.append(
            line(
                f"{instance}.setReal(16)+getReal(16) raw (one controller evaluation inside: "
                f"~{fmt(evaluation * 1e6)} us)",
                costs["set16+get16"] * 1e6,
                "us",
            )
        )
    return out, costs


def layer_costs(instance: str, model: str, fmu: LoadedFmu, number: int, reps: int) -> list[str]:
    """Raw C call against the slave's own Python method (the FMUs run in this interpreter): the cost of
    pythonfmu's C++-to-Python layer plus ctypes, separated from the slave's Python code."""
    before = {id(o) for o in fmu_cores(model)}
    slave = fmu.start()
    found = [o for o in fmu_cores(model) if id(o) not in before]
    if not found:
        fmu.stop()
        return [line(f"{instance}.layer costs", "n/a (slave object not found)")]
    obj = found[0]
    if instance == "plant":
        hover = hover_forces()
        # the exact hover: the state stays at rest, so every step does the same work (no model evaluation)
        slave.setReal([fmu.vr[n] for n in ("F1", "F2", "F3", "tau_gamma")], list(hover))
    fn, component = slave._functions, slave.component
    outputs = fmu.reals("output")[:16]
    o_vr, o_val = _arrays(outputs)
    get_raw = fn["fmi2GetReal"]
    t_get_c, t_get_py = paired(
        lambda: get_raw(component, o_vr, len(outputs), o_val), lambda: obj.get_real(outputs), number, reps
    )
    parts = [
        f"getReal({len(outputs)}) {fmt(t_get_c * 1e6)} = {fmt(t_get_py * 1e6)} Python + "
        f"{fmt((t_get_c - t_get_py) * 1e6)} layer"
    ]
    inputs = fmu.reals("input")
    if inputs:
        vrs = [inputs[i % len(inputs)] for i in range(16)]
        values = slave.getReal(vrs)
        i_vr, i_val = _arrays(vrs, values)
        set_raw = fn["fmi2SetReal"]
        t_set_c, t_set_py = paired(
            lambda: set_raw(component, i_vr, 16, i_val), lambda: obj.set_real(vrs, values), number, reps
        )
        parts.append(
            f"setReal(16) {fmt(t_set_c * 1e6)} = {fmt(t_set_py * 1e6)} Python (checks every value) + "
            f"{fmt((t_set_c - t_set_py) * 1e6)} layer"
        )
    do_step = fn["fmi2DoStep"]
    steps = max(50, number // 10)
    t_step_c, t_step_py = paired(
        lambda: do_step(component, obj.time, STEP, 1), lambda: obj.do_step(obj.time, STEP), steps, reps
    )
    parts.append(
        f"doStep {fmt(t_step_c * 1e6)} = {fmt(t_step_py * 1e6)} Python + "
        f"{fmt((t_step_c - t_step_py) * 1e6)} layer"
    )
    if instance == "plant":
        t_core, _ = paired(
            lambda: obj.core.step(STEP), lambda: do_step(component, obj.time, STEP, 1), steps, reps
        )
        t_publish = time_per_call(obj._publish, number, reps)
        parts.append(
            f"of which core step {fmt(t_core * 1e6)} (exact hover, no model evaluation), output "
            f"publishing {fmt(t_publish * 1e6)}"
        )
    if instance == "reference":
        from controller_fmu.reference import reference_pose

        t_pose = time_per_call(lambda: reference_pose(obj.settings, 1.0), number, reps)
        t_publish = time_per_call(lambda: obj._publish(obj.time), number, reps)
        parts.append(
            f"of which publishing {fmt(t_publish * 1e6)} (reference_pose {fmt(t_pose * 1e6)} + stroke check "
            "and output writes)"
        )
    fmu.stop()
    return [
        line(
            f"{instance}.split raw C call = slave's Python method + C++/ctypes layer", "; ".join(parts), "us"
        )
    ]


def controller_core_cost(number: int, reps: int, nominal_model: int = 0) -> float:
    """In-process controller evaluation (reference_to_joint_space + evaluate) at rest, for comparison [s]."""
    from controller_fmu.dsc import DSCController, DSCGains, reference_to_joint_space
    from controller_fmu.fuzzy import default_channels
    from plant_fmu.parameters import PlatformParameters

    plant = PlatformParameters()
    controller = DSCController(
        plant.without_person(),
        DSCGains(),
        default_channels(),
        use_fuzzy=True,
        nominal_model=nominal_model,
        F_max=plant.F_max,
        tau_max=plant.tau_max,
    )
    pose, rates = (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)
    q, dq = (plant.l0, plant.l0, plant.l0, 0.0), (0.0, 0.0, 0.0, 0.0)

    def evaluate() -> None:
        q_ref, dq_ref = reference_to_joint_space(controller.params, pose, rates)
        controller.evaluate(q_ref, dq_ref, q, dq)

    return time_per_call(evaluate, number, reps)


def master_calls(fmu_dir) -> tuple[dict, int]:
    """FMI calls per communication step of cosim.master on the paper system (difference of two runs)."""
    from cosim.master import CoSimulation, RunOptions
    from fdsc_apps.scenario import paper_system

    def counted(stop_time: float) -> Counter:
        sim = CoSimulation(
            paper_system(fmu_dir, use_fuzzy=True), RunOptions(stop_time=stop_time, step=STEP, progress=False)
        )
        counts: Counter = Counter()

        def wrap(fn, key):
            def call(component, *rest):
                counts[(key, 0 if key.endswith("DoStep") else rest[1])] += 1
                return fn(component, *rest)

            return call

        for name, inst in sim.instances.items():
            for ports in (sim.wiring.inputs[name], sim.wiring.outputs[name]):
                for port in ports.values():
                    port.function = wrap(port.function, f"{name}.{port.call}")
            inst.do_step_function = wrap(inst.do_step_function, f"{name}.fmi2DoStep")
        sim.run()
        return counts

    short, long = counted(0.1), counted(0.2)
    steps = int(round(0.1 / STEP))
    per_step = {key: (long[key] - short.get(key, 0)) / steps for key in long}
    from fdsc_apps.scenario import CONNECTIONS

    return {k: v for k, v in per_step.items() if v}, len(CONNECTIONS)


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(argv, __doc__.splitlines()[0])
    reps = repetitions(args)
    number = 400 if args.quick else 2000
    step_count = 200 if args.quick else 500
    fmu_dir = ensure_fmus()
    lines: list[str] = []
    for text in baselines(number * 5, reps):
        emit(lines, text)
    costs = {}
    for instance, name in FMUS:
        fmu = LoadedFmu(fmu_dir / f"{name}.fmu", instance)
        try:
            out, costs[instance] = measure_fmu(instance, fmu, number, reps, step_count)
            out += layer_costs(instance, name, fmu, number, reps)
        finally:
            fmu.close()
        for text in out:
            emit(lines, text)
    core = controller_core_cost(number, reps)
    emit(
        lines,
        line(
            "controller.core_evaluation in process (reference_to_joint_space + evaluate, no FMI)",
            core * 1e6,
            "us",
        ),
    )
    exact = controller_core_cost(number, reps, nominal_model=1)
    emit(
        lines,
        line(
            "controller.core_evaluation with nominal_model = 1 (the exact robot model, one model evaluation)",
            exact * 1e6,
            "us",
        ),
    )
    per_step, n_connections = master_calls(fmu_dir)
    total = sum(per_step.values())
    by_kind = Counter()
    for (key, _), count in per_step.items():
        by_kind[key.split(".")[1]] += count
    emit(
        lines,
        line(
            "master.fmi_calls_per_step (paper system, Gauss-Seidel)",
            total,
            "calls",
            "one call per FMU, function and type per step",
            met=all(count == 1 for count in per_step.values()),
        ),
    )
    detail = ", ".join(
        f"{key}[{n}]" + (f" x{count:g}" if count != 1 else "") for (key, n), count in sorted(per_step.items())
    )
    emit(lines, f"  per step: {detail}  (name[number of values])")
    # the get/set cost per step at the measured raw per-call costs (linear in the number of values)
    estimate = 0.0
    for (key, n), count in per_step.items():
        instance, call = key.split(".")
        if call == "fmi2DoStep":
            continue
        kind = "getReal" if "Get" in call else "setReal"
        c = costs[instance]
        one, sixteen = c.get(f"{kind}(1)_raw"), c.get(f"{kind}(16)_raw")
        if one is None:
            continue
        estimate += count * (one + (sixteen - one) * (max(1, n) - 1) / 15.0)
    naive = 2 * n_connections + 3
    fmpy_one = median([costs[i]["getReal(1)_fmpy"] for i in costs])
    emit(
        lines,
        line(
            "master.get_set_cost_per_step (estimate from the raw per-call costs, without the "
            "controller evaluation that its getReal triggers)",
            estimate * 1e6,
            "us",
        ),
    )
    emit(
        lines,
        line(
            f"naive_master.fmi_calls_per_step (one fmpy getReal + setReal per connection, "
            f"{n_connections} connections, + 3 doStep; ~{fmt(2 * n_connections * fmpy_one * 1e6)} us "
            "of get/set per step)",
            naive,
            "calls",
        ),
    )
    for text in (
        "how the master minimizes FMI calls: every FMU gets one preallocated ctypes array of value references "
        "and values per variable type for its connected or recorded outputs and one for its connected inputs;",
        "  per communication point it makes one batched fmi2Get<Type> per FMU and type and one batched "
        "fmi2SetReal per FMU with connected inputs, calling the raw ctypes functions (no array building, no "
        "exception wrapper), in the Gauss-Seidel order of the feedthrough dependencies, so every input is set "
        "once and the direct-feedthrough controller is evaluated once per step.",
    ):
        emit(lines, text)
    return finish(lines, args)


if __name__ == "__main__":
    main()
