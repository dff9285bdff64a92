"""The compiled stepping loop (cosim.native_loop): the Python master's results bit for bit (every coupling,
multi-rate, linear transformations, record_every, chunked runs), the same failures with the same rows kept,
the logged-error rule, and when it is used; FMI 3.0 systems and systems mixing FMI 2.0 and FMI 3.0 FMUs
the same way (fmi3DoStep and its terminateSimulation, one-byte Booleans)."""

from __future__ import annotations

import ctypes
import logging
import subprocess

import numpy as np
import pytest
from native_fmi3_helpers import build_native_fmi3
from native_fmu_helpers import PITCH_FAILURE

from cosim import native_loop
from cosim.couplings import COUPLINGS
from cosim.errors import OptionsError
from cosim.master import CoSimulation, MasterError, RunOptions, System, simulate
from cosim.results import statistics_line
from cosim.wiring import apply_plan
from fdsc_apps.drive import driving_loop, driving_system
from fdsc_apps.scenario import COMPONENTS, CONNECTIONS, paper_system

STOP = 1.0


def _loop(folder, factors=None, multiples=None, parameters=None) -> System:
    """The paper loop of the FMUs in ``folder``; ``factors``: {target: (factor, offset)}."""
    system = System("loop")
    for instance, stem in COMPONENTS:
        system.add(instance, folder / f"{stem}.fmu", step_multiple=(multiples or {}).get(instance, 1))
    for source, target in CONNECTIONS:
        factor, offset = (factors or {}).get(target, (1.0, 0.0))
        system.connect(source, target, factor, offset)
    for key, value in (parameters or {}).items():
        system.set(key, value)
    return system


def _both(system: System, **options):
    """(Python result, compiled result) of the same run; either may be a MasterError."""
    out = []
    for compiled in (False, True):
        try:
            out.append(simulate(system, compiled=compiled, **options))
        except MasterError as exc:
            out.append(exc)
    return out


def _same_rows(python, compiled) -> None:
    assert compiled.columns == python.columns
    assert compiled.rows.shape == python.rows.shape
    assert compiled.rows.tobytes() == python.rows.tobytes()  # bit for bit, -0.0 and NaN payloads too
    assert (python.statistics["compiled"], compiled.statistics["compiled"]) == (False, True)
    assert compiled.statistics["steps"] == python.statistics["steps"]


VARIANTS = {
    "plain": ({}, {}, {}),
    "record_every": ({}, {}, {"record_every": 7, "record": ("plant.*", "controller.F*")}),
    "multi_rate": ({}, {"controller": 2, "reference": 3}, {"record_every": 2}),
    # a transformed link in the same port pair as plain ones: the whole group is scaled (x * 1.0 + 0.0)
    "transformations": ({"plant.F1": (0.5, 400.0), "controller.l2": (1.0, 1e-3)}, {}, {}),
}


def _plan(c, arrays: dict, due, rows: np.ndarray, start_time: float):
    """The compiled loop's plan over hand-made ``arrays`` (instances, ports, copies, step_ops, after_ops,
    records), ``due`` points and the ``rows`` buffer, at 1 ms steps from ``start_time``, timed."""
    plan = c._Plan()
    for name, array in arrays.items():
        setattr(plan, name, ctypes.addressof(array))
        setattr(plan, f"n_{name}", len(array))
    plan.start_time, plan.step, plan.stamp_lag = start_time, 1e-3, 0.0
    plan.due, plan.n_points = ctypes.addressof(due), len(due)
    plan.rows, plan.row_capacity, plan.n_columns = rows.ctypes.data, rows.shape[0], rows.shape[1]
    plan.timing = 1
    return plan


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("coupling", list(COUPLINGS))
def test_the_compiled_loop_equals_the_python_master_bit_for_bit(native_dir, coupling, variant) -> None:
    factors, multiples, options = VARIANTS[variant]
    system = _loop(native_dir, factors, multiples)
    python, compiled = _both(system, stop_time=STOP, coupling=coupling, **options)
    _same_rows(python, compiled)
    assert np.ptp(compiled["plant.l1"]) > 1e-4 if "plant.l1" in compiled.columns else True


def test_the_compiled_loop_is_chosen_for_native_fmus_only(native_dir, fmu_dir) -> None:
    auto = simulate(paper_system(native_dir), stop_time=0.01)
    assert auto.statistics["compiled"] is True
    assert "(compiled loop; reference: doStep" in statistics_line(auto.statistics)
    python = simulate(paper_system(fmu_dir), stop_time=0.01)
    assert python.statistics["compiled"] is False
    assert "compiled" not in statistics_line(python.statistics)
    mixed = _loop(native_dir)
    mixed.components["controller"].fmu = fmu_dir / "FuzzyDSCController.fmu"
    assert simulate(mixed, stop_time=0.01).statistics["compiled"] is False
    with pytest.raises(OptionsError, match="controller needs an execution tool"):
        simulate(mixed, stop_time=0.01, compiled=True)
    assert simulate(paper_system(native_dir), stop_time=0.01, compiled=False).statistics["compiled"] is False
    with pytest.raises(OptionsError, match="compiled must be True, False or None"):
        RunOptions(compiled="yes")  # type: ignore[arg-type]


def test_a_failed_step_stops_the_loop_as_in_python(native_dir) -> None:
    """The plant refuses a step mid-run: same message, instance, call, time; the rows before it kept."""
    parameters = PITCH_FAILURE
    python, compiled = _both(_loop(native_dir, parameters=parameters), stop_time=5.0)
    assert isinstance(python, MasterError) and isinstance(compiled, MasterError)
    assert str(compiled) == str(python)
    assert (compiled.instance, compiled.call, compiled.time) == ("plant", "fmi2DoStep", python.time)
    assert 0.0 < python.time < 5.0
    _same_rows(python.result, compiled.result)
    assert len(compiled.result.rows) == round(python.time / 1e-3) + 1
    assert compiled.result.statistics["steps"] == round(python.time / 1e-3)


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])  # fmpy-ssp ignores transformations
def test_a_refused_input_stops_the_loop_as_in_python(native_dir, coupling) -> None:
    """An infinite force (a linear transformation overflows) is refused by fmi2SetReal with fmi2Error."""
    system = _loop(native_dir, {"plant.tau_gamma": (1e308, 0.0)})
    with np.errstate(over="ignore"):
        python, compiled = _both(system, stop_time=STOP, coupling=coupling)
    assert isinstance(python, MasterError) and isinstance(compiled, MasterError)
    assert str(compiled) == str(python) and "tau_gamma = -inf" in str(python)
    assert (compiled.instance, compiled.call, compiled.time) == ("plant", "fmi2SetReal", python.time)
    _same_rows(python.result, compiled.result)


def _forced(system: System, **options) -> CoSimulation:
    """A CoSimulation whose coupling is the compiled one whatever its FMUs (the loop calls any FMI 2.0 FMU)."""
    sim = CoSimulation(system, RunOptions(compiled=False, **options))
    multiples = {name: c.step_multiple for name, c in system.components.items()}
    coupling = native_loop.compiled_coupling(COUPLINGS[sim.options.coupling])
    sim.coupling = coupling(sim.wiring, sim.order, multiples, sim.options.start_time, sim.options.step)
    return sim


def test_an_error_logged_with_status_ok_fails_the_compiled_loop(fmu_dir) -> None:
    """pythonfmu returns fmi2OK for a refused input and logs an error: the loop reads the logger's flag."""
    system = _loop(fmu_dir, {"plant.tau_gamma": (1e308, 0.0)})
    with np.errstate(over="ignore"):
        with pytest.raises(MasterError) as python:
            simulate(system, stop_time=0.2)
        with pytest.raises(MasterError) as compiled:
            _forced(system, stop_time=0.2).run()
    assert "fmi2SetReal returned ok, but it logged an error at t = 0.002 s" in str(python.value)
    assert str(compiled.value) == str(python.value)
    assert (compiled.value.instance, compiled.value.call) == ("plant", "fmi2SetReal")
    assert compiled.value.result.statistics["compiled"] is True
    assert compiled.value.result.rows.tobytes() == python.value.result.rows.tobytes()


def test_the_compiled_loop_steps_python_fmus_like_the_python_loop(fmu_dir) -> None:
    """The loop only calls fmi2 functions: forced onto pythonfmu FMUs it gives their results too."""
    system = paper_system(fmu_dir)
    python = simulate(system, stop_time=0.05)
    compiled = _forced(system, stop_time=0.05).run()
    _same_rows(python, compiled)


def test_chunked_runs_checkpoints_and_pacing_give_the_same_rows(native_dir, tmp_path) -> None:
    system = paper_system(native_dir)
    whole = simulate(system, stop_time=0.5)
    assert whole.statistics["compiled"] is True
    checkpoint = tmp_path / "run.checkpoint.npz"
    chunked = simulate(system, stop_time=0.5, checkpoint_every=0.13, checkpoint_file=checkpoint)
    _same_rows(simulate(system, stop_time=0.5, compiled=False), chunked)
    resumed = simulate(system, stop_time=0.5, resume=checkpoint, checkpoint_file=tmp_path / "again.npz")
    assert resumed.rows.tobytes() == whole.rows.tobytes()
    paced = simulate(system, stop_time=0.05, real_time=True, speed=50.0)
    assert paced.rows.tobytes() == whole.rows[:51].tobytes()


def test_long_chunks_go_to_c_in_slices(native_dir, monkeypatch) -> None:
    """The compiled advance splits a chunk into C calls of MAX_C_STEPS (Ctrl-C is seen between them)."""
    whole = simulate(paper_system(native_dir), stop_time=0.3)
    monkeypatch.setattr(native_loop.loop, "MAX_C_STEPS", 7)
    sliced = simulate(paper_system(native_dir), stop_time=0.3)
    assert sliced.statistics["compiled"] and sliced.rows.tobytes() == whole.rows.tobytes()


def test_a_kept_instance_is_bound_again_after_a_failed_run(native_dir) -> None:
    """Reuse (sweeps): a run after another, and after a failed one, equals a fresh run."""
    options = RunOptions(stop_time=0.3, record=("plant.l1", "controller.F1"))
    fresh = simulate(paper_system(native_dir), stop_time=0.3, record=options.record)
    sim = CoSimulation(paper_system(native_dir), options, reuse=True)
    try:
        first = sim.run({"plant.m_h": 80.0})
        again = sim.run()
        assert again.rows.tobytes() == fresh.rows.tobytes()
        assert first.rows.tobytes() != fresh.rows.tobytes()
    finally:
        sim.close()


def test_without_a_compiler_the_loop_says_so_and_the_run_falls_back(
    native_dir, tmp_path, monkeypatch, caplog
):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(native_loop.LoopBuildError, match="needs a C compiler: .*no-such-cc.* --no-compiled"):
        native_loop.build_library(tmp_path)
    monkeypatch.setattr(native_loop.library, "BUILD_DIR", tmp_path)
    with caplog.at_level(logging.WARNING, logger="cosim.native_loop"):
        result = simulate(paper_system(native_dir), stop_time=0.01)
    assert result.statistics["compiled"] is False
    assert "running the Python loop" in caplog.text and "no-such-cc" in caplog.text
    with pytest.raises(native_loop.LoopBuildError):
        simulate(paper_system(native_dir), stop_time=0.01, compiled=True)


def test_a_compile_error_is_reported_with_the_compiler_output(tmp_path, monkeypatch) -> None:
    broken = tmp_path / "fdsc_loop.c"
    broken.write_text("this is not C\n")
    monkeypatch.setattr(native_loop.library, "SOURCE", broken)
    with pytest.raises(native_loop.LoopBuildError, match="compiling the stepping loop fdsc_loop.c failed"):
        native_loop.build_library(tmp_path)
    assert not list((tmp_path / native_loop.library.LIBRARY_FOLDER).glob("*.partial"))


@pytest.mark.outside_tool
def test_the_library_exports_only_the_loop_and_the_formatter(tmp_path) -> None:
    library = native_loop.build_library(tmp_path)
    symbols = subprocess.run(
        ["nm", "-D", "--defined-only", str(library)], capture_output=True, text=True, check=True
    ).stdout.split()
    exported = sorted(s for s in symbols if s.startswith("fdsc") or s.startswith("fmi"))
    assert exported == ["fdsc_format_rows", "fdsc_loop_abi", "fdsc_loop_advance"]
    linked = subprocess.run(["ldd", str(library)], capture_output=True, text=True, check=True).stdout
    names = {ln.split()[0] for ln in linked.splitlines() if ln.strip()}
    assert names <= {"linux-vdso.so.1", "libm.so.6", "libc.so.6", "/lib64/ld-linux-x86-64.so.2"}, names


# ---------------------------------------------------------------------------------------------- CSV text
def _doubles(count: int, seed: int = 11) -> np.ndarray:
    """Doubles of every kind: random bit patterns, subnormals, normal values over many decades, integers,
    powers of 2 and 10 and their neighbours, the extremes, signed zeros, infinities, NaN."""
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2**64, size=count, dtype=np.uint64).view(np.float64)
    subnormal = rng.integers(1, 2**52, size=count // 8, dtype=np.uint64).view(np.float64)
    decades = rng.standard_normal(count) * 10.0 ** rng.integers(-20, 20, count)
    integers = rng.integers(-(2**53), 2**53, size=count // 8).astype(np.float64)
    powers = np.concatenate([2.0 ** np.arange(-1074, 1024), 10.0 ** np.arange(-323, 309)])
    around = np.concatenate([np.nextafter(powers, np.inf), np.nextafter(powers, -np.inf)])
    special = np.array(
        [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1.7976931348623157e308, 2.2250738585072014e-308]
        + [0.1, 0.3, 1 / 3, 1e16, 1e15, 9007199254740993.0, 1e-4, 1e-5, 123456.789e-310, 9.999999999999999e22]
    )
    return np.concatenate([bits, subnormal, decades, -decades, integers, powers, around, special])


def _reprs(values: np.ndarray) -> str:
    return "".join(repr(value) + "\r\n" for value in values.tolist())


def test_the_csv_text_is_what_repr_writes() -> None:
    values = _doubles(400_000)
    assert native_loop.format_rows(values.reshape(-1, 1)).decode("ascii") == _reprs(values)
    table = values[: 46 * 1000].reshape(1000, 46)
    expected = "".join(",".join(repr(v) for v in row) + "\r\n" for row in table.tolist())
    assert native_loop.format_rows(table).decode("ascii") == expected


def test_write_csv_writes_the_same_file_with_or_without_the_formatter(
    native_dir, tmp_path, monkeypatch
) -> None:
    result = simulate(paper_system(native_dir), stop_time=0.2, record_every=3)
    result.rows[1, 1:4] = [-0.0, np.nan, 1e-310]
    fast = result.write_csv(tmp_path / "fast.csv").read_bytes()
    monkeypatch.setattr(native_loop.text, "_FUNCTION", [None])
    slow = result.write_csv(tmp_path / "slow.csv").read_bytes()
    assert fast == slow and fast.count(b"\r\n") == len(result.rows) + 1
    assert b",-0.0,nan,1e-310," in fast


@pytest.mark.outside_tool
@pytest.mark.parametrize(
    "flags", [("-DFDSC_FORMAT_NO_INT128",), ("-fsanitize=undefined", "-fno-sanitize-recover")]
)
def test_the_csv_text_without_int128_and_under_ubsan(tmp_path, flags) -> None:
    """The portable 64x64-bit product (no unsigned __int128), and no undefined behaviour (shifts, overflows)."""
    from native_helpers import compile_shared, load

    (tmp_path / native_loop.library.TABLES_HEADER).write_text(native_loop.library.format_tables())
    library = load(
        compile_shared(
            [native_loop.library.FORMAT_SOURCE],
            "fdsc_format",
            [tmp_path, native_loop.library.HERE],
            flags,
        )
    )
    function = library.fdsc_format_rows
    function.restype = ctypes.c_longlong
    function.argtypes = [
        ctypes.c_void_p,
        ctypes.c_longlong,
        ctypes.c_longlong,
        ctypes.c_void_p,
        ctypes.c_longlong,
    ]
    values = _doubles(200_000, seed=5)
    buffer = ctypes.create_string_buffer(len(values) * 27)
    length = function(values.ctypes.data, len(values), 1, buffer, len(buffer))
    assert buffer.raw[:length].decode("ascii") == _reprs(values)


# ---------------------------------------------------------------------------------------------- the C loop alone
def _fake_plan(log: list, flags: list, fail: dict) -> tuple:
    """A plan over two fake FMUs whose fmi2 functions are Python callbacks that log their calls: FMU 0
    steps every 2nd point and gives an Integer and a Boolean; FMU 1 takes the Integer (copied) and gives a
    Real, read into the row with a linear map through a copy."""
    from cosim.native_loop import loop as c

    status = ctypes.c_int
    vrs = ctypes.POINTER(ctypes.c_uint)
    step_type = ctypes.CFUNCTYPE(status, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
    int_type = ctypes.CFUNCTYPE(status, ctypes.c_void_p, vrs, ctypes.c_size_t, ctypes.POINTER(ctypes.c_int))
    real_type = ctypes.CFUNCTYPE(
        status, ctypes.c_void_p, vrs, ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)
    )

    def answer(call: str, instance: int, t: float | None = None) -> int:
        key = (call, len([entry for entry in log if entry[0] == call]))
        if key in fail:
            code, flag = fail[key]
            if flag:
                flags[instance].value = 1
            return code
        return 0

    def do_step(component, t, h, _):
        log.append(("step", component, t, h))
        return answer("step", component - 1)

    def get_integer(component, refs, n, values):
        log.append(("get_integer", component, [refs[i] for i in range(n)]))
        for i in range(n):
            values[i] = 10 * len(log) + i
        return answer("get_integer", 0)

    def get_boolean(component, refs, n, values):
        log.append(("get_boolean", component))
        values[0] = len(log) % 2
        return answer("get_boolean", 0)

    def set_integer(component, refs, n, values):
        log.append(("set_integer", component, [values[i] for i in range(n)]))
        return answer("set_integer", 1)

    def get_real(component, refs, n, values):
        log.append(("get_real", component))
        values[0] = -0.5 * len(log)
        return answer("get_real", 1)

    callbacks = [
        step_type(do_step),
        int_type(get_integer),
        int_type(get_boolean),
        int_type(set_integer),
        real_type(get_real),
    ]
    address = [ctypes.cast(f, ctypes.c_void_p).value for f in callbacks]
    out_int, out_bool = (ctypes.c_int * 2)(), (ctypes.c_int * 1)()
    in_int, out_real, mapped = (ctypes.c_int * 2)(), (ctypes.c_double * 1)(), (ctypes.c_double * 1)()
    refs = (ctypes.c_uint * 2)(7, 8)
    instances = (c._Instance * 2)(
        *(c._Instance(i + 1, address[0], ctypes.addressof(flags[i]), 0.0, 0.0) for i in range(2))
    )
    ports = (c._Port * 4)(
        c._Port(
            0, c.CALLS["fmi2GetInteger"], address[1], ctypes.addressof(refs), 2, ctypes.addressof(out_int)
        ),
        c._Port(
            0, c.CALLS["fmi2GetBoolean"], address[2], ctypes.addressof(refs), 1, ctypes.addressof(out_bool)
        ),
        c._Port(
            1, c.CALLS["fmi2SetInteger"], address[3], ctypes.addressof(refs), 2, ctypes.addressof(in_int)
        ),
        c._Port(1, c.CALLS["fmi2GetReal"], address[4], ctypes.addressof(refs), 1, ctypes.addressof(out_real)),
    )
    swap, identity = (ctypes.c_int * 2)(1, 0), (ctypes.c_int * 2)(0, 1)
    factor, offset = (ctypes.c_double * 1)(3.0), (ctypes.c_double * 1)(0.25)
    copies = (c._Copy * 2)(
        c._Copy(
            c.INTEGER,
            ctypes.addressof(out_int),
            ctypes.addressof(swap),
            ctypes.addressof(in_int),
            ctypes.addressof(identity),
            2,
        ),
        c._Copy(
            c.REAL,
            ctypes.addressof(out_real),
            ctypes.addressof(identity),
            ctypes.addressof(mapped),
            ctypes.addressof(identity),
            1,
            ctypes.addressof(factor),
            ctypes.addressof(offset),
        ),
    )
    step_ops = (c._Op * 2)(c._Op(c.STEP, 2, 0, 1, 2e-3), c._Op(c.STEP, 1, 1, 1, 1e-3))
    after_ops = (c._Op * 4)(
        c._Op(c.TRANSFER, 2, 0, 2, 0.0),  # FMU 0's two ports, at its own points
        c._Op(c.COPY, 1, 0, 1, 0.0),
        c._Op(c.TRANSFER, 1, 2, 2, 0.0),  # FMU 1: set the Integer, get the Real
        c._Op(c.COPY, 1, 1, 1, 0.0),
    )
    columns = [(ctypes.c_int * 2)(1, 2), (ctypes.c_int * 1)(3), (ctypes.c_int * 1)(4)]
    records = (c._Record * 3)(
        c._Record(
            c.INTEGER, ctypes.addressof(out_int), ctypes.addressof(identity), ctypes.addressof(columns[0]), 2
        ),
        c._Record(
            c.INTEGER, ctypes.addressof(out_bool), ctypes.addressof(identity), ctypes.addressof(columns[1]), 1
        ),
        c._Record(
            c.REAL, ctypes.addressof(mapped), ctypes.addressof(identity), ctypes.addressof(columns[2]), 1
        ),
    )
    n_points = 7
    due = (ctypes.c_ubyte * n_points)(1, 0, 1, 1, 0, 1, 1)
    rows = np.full((5, 5), -1.0)
    plan = _plan(
        c,
        {
            "instances": instances,
            "ports": ports,
            "copies": copies,
            "step_ops": step_ops,
            "after_ops": after_ops,
            "records": records,
        },
        due,
        rows,
        start_time=1.0,
    )
    keep = (
        callbacks,
        out_int,
        out_bool,
        in_int,
        out_real,
        mapped,
        refs,
        instances,
        ports,
        swap,
        identity,
        factor,
        offset,
        copies,
        step_ops,
        after_ops,
        columns,
        records,
        due,
    )
    return plan, rows, keep, instances


def _advance(plan, k: int, count: int, rows_before: int):
    from cosim.native_loop import loop as c

    advance = c._bind(native_loop.load_library())
    outcome = c._Outcome()
    outcome.rows = rows_before
    done = advance(ctypes.byref(plan), k, count, ctypes.byref(outcome))
    return done, outcome


def test_the_c_loop_makes_the_calls_of_its_plan_in_order() -> None:
    log: list = []
    flags = [ctypes.c_int(0), ctypes.c_int(0)]
    plan, rows, keep, instances = _fake_plan(log, flags, {})
    done, outcome = _advance(plan, 1, 5, 0)  # points 1..5, from t = 1.001 s
    assert (done, outcome.position, outcome.rows) == (0, 6, 4)
    t = [1.0 + k * 1e-3 for k in range(7)]
    calls = [
        entry[:2] + tuple(round(v, 12) for v in entry[2:]) if entry[0] == "step" else entry[:2]
        for entry in log
    ]
    expected = []
    for point in range(1, 6):
        if point % 2 == 0:
            expected.append(("step", 1, round(t[point], 12), 2e-3))
        expected.append(("step", 2, round(t[point], 12), 1e-3))
        if (point + 1) % 2 == 0:
            expected += [("get_integer", 1), ("get_boolean", 1)]
        expected += [("set_integer", 2), ("get_real", 2)]
    assert calls == expected
    first_get = log.index(("get_integer", 1, [7, 8]))
    assert log[first_get + 2] == (
        "set_integer",
        2,
        [10 * (first_get + 1) + 1, 10 * (first_get + 1)],
    )  # swapped
    last_real = -0.5 * len(log)
    assert rows[3, 4] == last_real * 3.0 + 0.25 and rows[3, 0] == t[6]  # the row of point 6
    assert [row[0] for row in rows[:4]] == [t[2], t[3], t[5], t[6]] and rows[4, 0] == -1.0
    assert rows[3, 3] in (0.0, 1.0) and rows[0, 1] == 10 * (log.index(("get_integer", 1, [7, 8])) + 1) + 0
    assert instances[0].step_time > 0 and instances[1].io_time > 0


@pytest.mark.parametrize(
    "fail,expected",
    [  # {(call, its n-th occurrence): (status, log an error)}: (instance, port, status, point)
        ({("step", 2): (2, False)}, (1, -1, 2, 0)),  # FMU 1's first step: discard
        ({("set_integer", 1): (3, False)}, (1, 2, 3, 1)),  # error
        ({("get_boolean", 1): (0, True)}, (0, 1, 0, 2)),  # status OK, an error logged: the flag
        ({("get_real", 2): (1, False)}, None),  # a warning passes
    ],
)
def test_the_c_loop_stops_at_the_first_failed_call(fail, expected) -> None:
    log: list = []
    flags = [ctypes.c_int(0), ctypes.c_int(0)]
    plan, rows, keep, _ = _fake_plan(log, flags, fail)
    done, outcome = _advance(plan, 0, 6, 0)
    if expected is None:
        assert (done, outcome.position, outcome.rows) == (0, 6, 4)
        return
    assert done == 1
    assert (outcome.instance, outcome.port, outcome.status, outcome.point) == expected
    assert outcome.position == outcome.point  # a step of point p fails at p, an exchange after it at p + 1
    recorded = [k for k in range(1, outcome.point + (outcome.port < 0)) if k in (2, 3, 5, 6)]
    assert outcome.rows == len(recorded)
    assert log[-1][0] == next(iter(fail))[0]  # nothing is called after the failed call


def test_the_c_loop_refuses_a_plan_it_would_overrun() -> None:
    log: list = []
    flags = [ctypes.c_int(0), ctypes.c_int(0)]
    plan, rows, keep, _ = _fake_plan(log, flags, {})
    assert _advance(plan, 0, 7, 0)[0] == 2 and not log  # point 7 is beyond the due flags
    done, outcome = _advance(plan, 0, 6, 3)  # only 5 rows of room, 3 taken
    assert done == 2 and outcome.rows == 5


def test_fdsc_run_uses_the_loop_unless_told_not_to(native_dir, tmp_path) -> None:
    import json

    from fdsc.cli import main as fdsc
    from fmu_export.build import build_ssp

    ssp = build_ssp(tmp_path / "native.ssp", native_dir)
    outputs = {}
    for flag in ((), ("--no-compiled",)):
        output = tmp_path / f"run{len(flag)}.csv"
        assert fdsc(["run", str(ssp), "--stop-time", "0.5", "--output", str(output), "--quiet", *flag]) == 0
        statistics = json.loads(output.with_name(output.name + ".json").read_text())["statistics"]
        outputs[bool(flag)] = (statistics["compiled"], output.read_bytes())
    assert outputs[False][0] is True and outputs[True][0] is False
    assert outputs[False][1] == outputs[True][1]  # the same CSV, byte for byte


def test_the_loop_is_compiled_under_the_rules_of_the_native_fmus() -> None:
    """cosim compiles its loop without the FMU packages: its FMI 2.0 and FMI 3.0 headers and its copy of
    the floating-point rules (fdsc_fp.h) are those of the native FMUs (which take the loop's flags), so the
    library stays what it was."""
    from fmu_export import native_build
    from fmu_support.recipe import FMI_LAYER

    assert native_build.CFLAGS is native_loop.library.CFLAGS
    assert native_loop.library.fmi2_header_dir() == native_build.fmi2_header_dir()
    assert native_loop.library.fmi3_header_dir() == native_build.fmi_header_dir("3.0")
    assert set(native_loop.library.LOOP_FMI3_HEADERS) <= set(native_build.FMI3_HEADERS)
    assert native_loop.library.FP_HEADER.read_bytes() == (FMI_LAYER / "fdsc_fp.h").read_bytes()


# ---------------------------------------------------------------------------------------------- FMI 3.0
FLAVOURS = {  # the instances whose FMU is the FMI 3.0 one (the others: FMI 2.0)
    "fmi3": ("reference", "controller", "plant"),
    "mixed_plant": ("plant",),
    "mixed_controller_reference": ("controller", "reference"),
}


@pytest.fixture(scope="module")
def fmi3_dir():
    return build_native_fmi3()


def _versions(system: System, fmi3_dir, fmi3_instances) -> System:
    """``system`` with the FMI 3.0 twin of the FMU of each of ``fmi3_instances``."""
    for name in fmi3_instances:
        component = system.components[name]
        component.fmu = fmi3_dir / component.fmu.name
    return system


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("coupling", list(COUPLINGS))
@pytest.mark.parametrize("flavour", list(FLAVOURS))
def test_fmi3_and_mixed_systems_step_in_the_compiled_loop_bit_for_bit(
    native_dir, fmi3_dir, flavour, coupling, variant
) -> None:
    """Every coupling and variant: the compiled loop equals the Python loop on the same system, and both
    equal the FMI 2.0 system."""
    factors, multiples, options = VARIANTS[variant]
    system = _versions(_loop(native_dir, factors, multiples), fmi3_dir, FLAVOURS[flavour])
    python, compiled = _both(system, stop_time=STOP, coupling=coupling, **options)
    _same_rows(python, compiled)
    two = simulate(_loop(native_dir, factors, multiples), stop_time=STOP, coupling=coupling, **options)
    assert two.statistics["compiled"] is True
    assert compiled.rows.tobytes() == two.rows.tobytes() and compiled.columns == two.columns


@pytest.mark.parametrize("flavour", list(FLAVOURS))
def test_a_failed_fmi3_step_stops_the_loop_as_in_python(native_dir, fmi3_dir, flavour) -> None:
    """The plant refuses a step mid-run: same message, instance, call, time as the Python loop (and as the
    FMI 2.0 system, in the plant's FMI version's words); the rows before it kept."""
    call = "fmi3DoStep" if "plant" in FLAVOURS[flavour] else "fmi2DoStep"
    system = _versions(_loop(native_dir, parameters=PITCH_FAILURE), fmi3_dir, FLAVOURS[flavour])
    python, compiled = _both(system, stop_time=5.0)
    assert isinstance(python, MasterError) and isinstance(compiled, MasterError)
    assert str(compiled) == str(python) and "returned discard" in str(python)
    assert (compiled.instance, compiled.call, compiled.time) == ("plant", call, python.time)
    assert compiled.log_text == python.log_text
    assert 0.0 < python.time < 5.0
    _same_rows(python.result, compiled.result)
    assert len(compiled.result.rows) == round(python.time / 1e-3) + 1
    assert compiled.result.statistics["steps"] == round(python.time / 1e-3)
    with pytest.raises(MasterError) as two:
        simulate(_loop(native_dir, parameters=PITCH_FAILURE), stop_time=5.0)
    assert str(compiled) == str(two.value).replace("fmi2DoStep", call)
    assert compiled.result.rows.tobytes() == two.value.result.rows.tobytes()


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])  # fmpy-ssp ignores transformations
@pytest.mark.parametrize("flavour", ["fmi3", "mixed_plant"])
def test_a_refused_fmi3_input_stops_the_loop_as_in_python(native_dir, fmi3_dir, flavour, coupling) -> None:
    """An infinite force is refused by the FMI 3.0 plant's fmi3SetFloat64 with fmi3Error."""
    system = _versions(_loop(native_dir, {"plant.tau_gamma": (1e308, 0.0)}), fmi3_dir, FLAVOURS[flavour])
    with np.errstate(over="ignore"):
        python, compiled = _both(system, stop_time=STOP, coupling=coupling)
    assert isinstance(python, MasterError) and isinstance(compiled, MasterError)
    assert str(compiled) == str(python) and "tau_gamma = -inf" in str(python)
    assert (compiled.instance, compiled.call, compiled.time) == ("plant", "fmi3SetFloat64", python.time)
    _same_rows(python.result, compiled.result)


_FMI3_DO_STEP = ctypes.CFUNCTYPE(
    ctypes.c_int,
    ctypes.c_void_p,
    ctypes.c_double,
    ctypes.c_double,
    ctypes.c_bool,
    ctypes.POINTER(ctypes.c_bool),
    ctypes.POINTER(ctypes.c_bool),
    ctypes.POINTER(ctypes.c_bool),
    ctypes.POINTER(ctypes.c_double),
)


def _asking_to_terminate(sim: CoSimulation, name: str, at_call: int) -> list:
    """Let the FMI 3.0 instance ``name`` set terminateSimulation in its ``at_call``-th fmi3DoStep (the real
    fmi3DoStep runs first): its do_step_function, which the Python path calls and the compiled one is given."""
    instance = sim.instances[name]
    real, calls = instance.do_step_function, [0]

    def do_step(handle, t, step, no_prior, event, terminate, early, last):
        status = real(handle, t, step, no_prior, event, terminate, early, last)
        calls[0] += 1
        if calls[0] == at_call:
            terminate[0] = True
        return status

    wrapper = _FMI3_DO_STEP(do_step)
    instance.do_step_function = wrapper
    return [wrapper, calls]


@pytest.mark.parametrize("flavour", ["fmi3", "mixed_plant"])
def test_an_fmi3_request_to_terminate_stops_the_loop_as_in_python(native_dir, fmi3_dir, flavour) -> None:
    """fmi3DoStep returns OK but sets terminateSimulation: the run ends with the same error and rows."""
    system = _versions(_loop(native_dir), fmi3_dir, FLAVOURS[flavour])
    errors = {}
    for compiled in (False, True):
        sim = CoSimulation(system, RunOptions(stop_time=STOP, compiled=compiled))
        keep = _asking_to_terminate(sim, "plant", 300)
        with pytest.raises(MasterError) as info:
            sim.run()
        assert keep[1][0] == 300  # no fmi3DoStep after it
        errors[compiled] = info.value
    python, compiled_error = errors[False], errors[True]
    assert str(compiled_error) == str(python)
    assert "plant: fmi3DoStep asked to terminate the simulation at t = 0.299 s" in str(python)
    assert (compiled_error.instance, compiled_error.call, compiled_error.time) == (
        "plant",
        "fmi3DoStep",
        0.299,
    )
    _same_rows(python.result, compiled_error.result)
    assert len(python.result.rows) == 300 and python.result.statistics["steps"] == 299


def test_fmi3_runs_chunked_checkpointed_and_resumed_give_the_same_rows(
    native_dir, fmi3_dir, tmp_path
) -> None:
    system = _versions(paper_system(native_dir), fmi3_dir, FLAVOURS["mixed_plant"])
    whole = simulate(system, stop_time=0.5, compiled=False)
    checkpoint = tmp_path / "run.checkpoint.npz"
    chunked = simulate(system, stop_time=0.5, checkpoint_every=0.13, checkpoint_file=checkpoint)
    _same_rows(whole, chunked)
    resumed = simulate(system, stop_time=0.5, resume=checkpoint, checkpoint_file=tmp_path / "again.npz")
    assert resumed.statistics["compiled"] and resumed.rows.tobytes() == whole.rows.tobytes()


@pytest.mark.parametrize("fmi3_instances", [("vehicle", "cueing", "controller", "plant"), ("cueing",)])
def test_the_driving_simulator_with_fmi3_fmus_steps_in_the_compiled_loop(
    native_dir, fmi3_dir, fmi3_instances
) -> None:
    """The driving chain (FMI 3.0 Booleans and Int32 outputs recorded, Float64 links): compiled = Python."""
    system = _versions(
        driving_system(native_dir, {"vehicle.manoeuvre": 0, "cueing.algorithm": 0}), fmi3_dir, fmi3_instances
    )
    assert {name for name, _ in driving_loop()[0]} >= set(fmi3_instances)
    python, compiled = _both(system, stop_time=4.0)
    _same_rows(python, compiled)
    flags = [column for column in compiled.columns if column.endswith("_limited")]
    assert len(flags) == 5 and compiled.rows[:, [compiled.columns.index(c) for c in flags]].max() == 1.0
    assert "vehicle.manoeuvre_phase" in compiled.columns


@pytest.mark.parametrize("flavour", ["fmi3", "mixed_plant"])
def test_a_kept_fmi3_instance_is_bound_again_after_a_failed_run(native_dir, fmi3_dir, flavour) -> None:
    """Reuse (sweeps, fmi3Reset): a run after a failed one, and after another, equals a fresh run."""
    system = _versions(paper_system(native_dir), fmi3_dir, FLAVOURS[flavour])
    options = RunOptions(stop_time=2.0, record=("plant.l1", "controller.F1"))
    fresh = simulate(system, stop_time=2.0, record=options.record, compiled=False)
    sim = CoSimulation(system, options, reuse=True)
    try:
        with pytest.raises(MasterError, match="fmi3DoStep returned discard at t = 1.455 s"):
            sim.run(PITCH_FAILURE)
        again = sim.run()
        assert again.statistics["compiled"] and again.rows.tobytes() == fresh.rows.tobytes()
        assert sim.run().rows.tobytes() == fresh.rows.tobytes()
    finally:
        sim.close()


def test_fdsc_run_of_the_fmi3_ssp_uses_the_loop_unless_told_not_to(native_dir, fmi3_dir, tmp_path) -> None:
    import json

    from fdsc.cli import main as fdsc
    from fmu_export.build import build_ssp

    outputs = {}
    for flavour, folder in (("fmi2", native_dir), ("fmi3", fmi3_dir)):
        ssp = build_ssp(tmp_path / f"{flavour}.ssp", folder)
        for flag in ((), ("--no-compiled",)):
            output = tmp_path / f"{flavour}{len(flag)}.csv"
            assert (
                fdsc(["run", str(ssp), "--stop-time", "0.5", "--output", str(output), "--quiet", *flag]) == 0
            )
            statistics = json.loads(output.with_name(output.name + ".json").read_text())["statistics"]
            outputs[flavour, bool(flag)] = (statistics["compiled"], output.read_bytes())
    assert [compiled for compiled, _ in outputs.values()] == [True, False, True, False]
    assert len({text for _, text in outputs.values()}) == 1  # the same CSV, byte for byte


def test_compiled_problem_takes_fmi2_and_fmi3_instances_but_no_other() -> None:
    from cosim.instance import Fmi3Instance, FmuInstance

    class Other(FmuInstance):
        fmi_version = "9.9"

        def __init__(self) -> None:  # no FMU behind it
            pass

    problem = native_loop.compiled_problem({"x": Other()}, COUPLINGS["jacobi"])
    assert problem is not None and "x is an FMI 9.9 instance of Other" in problem
    assert issubclass(Fmi3Instance, FmuInstance)


def _fake_fmi3_plan(log: list, flags: list, fail: dict) -> tuple:
    """A plan over a fake FMI 3.0 FMU (0) and a fake FMI 2.0 FMU (1), Python callbacks that log their calls:
    FMU 0 gives three Booleans (one byte each) and three Int32, takes the Int32 back (fmi3SetInt32) and as
    Booleans (fmi3SetBoolean, int -> bool copy); FMU 1 takes FMU 0's Booleans as fmi2Booleans (bool -> int
    copy). ``fail``: {(call, its n-th occurrence): (status, set terminateSimulation)}."""
    from cosim.native_loop import loop as c

    status, size, vrs = ctypes.c_int, ctypes.c_size_t, ctypes.POINTER(ctypes.c_uint)

    def fmi3_type(value):
        return ctypes.CFUNCTYPE(status, ctypes.c_void_p, vrs, size, ctypes.POINTER(value), size)

    step2 = ctypes.CFUNCTYPE(status, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
    set2 = ctypes.CFUNCTYPE(status, ctypes.c_void_p, vrs, size, ctypes.POINTER(ctypes.c_int))

    def answer(call: str) -> tuple[int, bool]:
        return fail.get((call, len([entry for entry in log if entry[0] == call])), (0, False))

    def do_step3(component, t, h, no_prior, event, terminate, early, last):
        log.append(("step3", component, round(t, 12), h, no_prior))
        code, ask = answer("step3")
        event[0], terminate[0], early[0], last[0] = False, ask, False, t + h
        return code

    def do_step2(component, t, h, no_prior):
        log.append(("step2", component, round(t, 12), h, no_prior))
        return 0

    def get_boolean(component, refs, n, values, n_values):
        assert n == n_values == 3
        count = len(log)
        for i in range(n):
            values[i] = (count + i) % 3 == 0
        log.append(("get_boolean", component, [bool(values[i]) for i in range(n)]))
        return answer("get_boolean")[0]

    def get_int32(component, refs, n, values, n_values):
        assert n == n_values == 3
        count = len(log)
        for i, value in enumerate((0, count, -count)):
            values[i] = value
        log.append(("get_int32", component, [values[i] for i in range(n)], [refs[i] for i in range(n)]))
        return answer("get_int32")[0]

    def set_int32(component, refs, n, values, n_values):
        assert n == n_values
        log.append(("set_int32", component, [values[i] for i in range(n)]))
        return answer("set_int32")[0]

    def set_boolean3(component, refs, n, values, n_values):
        assert n == n_values
        raw = ctypes.cast(values, ctypes.POINTER(ctypes.c_ubyte))
        log.append(("set_boolean3", component, [raw[i] for i in range(n)]))
        return answer("set_boolean3")[0]

    def set_boolean2(component, refs, n, values):
        log.append(("set_boolean2", component, [values[i] for i in range(n)]))
        code = answer("set_boolean2")[0]
        if code == 3:
            flags[1].value = 1
            return 0  # an error logged with status OK
        return code

    callbacks = [
        _FMI3_DO_STEP(do_step3),
        step2(do_step2),
        fmi3_type(ctypes.c_bool)(get_boolean),
        fmi3_type(ctypes.c_int32)(get_int32),
        fmi3_type(ctypes.c_int32)(set_int32),
        fmi3_type(ctypes.c_bool)(set_boolean3),
        set2(set_boolean2),
    ]
    address = [ctypes.cast(f, ctypes.c_void_p).value for f in callbacks]
    out_bool, in_bool = (ctypes.c_bool * 3)(), (ctypes.c_bool * 3)()
    out_int, in_int3, in_int2 = (ctypes.c_int32 * 3)(), (ctypes.c_int32 * 3)(), (ctypes.c_int * 3)()
    refs = (ctypes.c_uint * 3)(4, 5, 6)
    instances = (c._Instance * 2)(
        c._Instance(1, address[0], ctypes.addressof(flags[0]), 0.0, 0.0, 1),
        c._Instance(2, address[1], ctypes.addressof(flags[1]), 0.0, 0.0, 0),
    )

    def port(owner, call, function, values):
        return c._Port(
            owner, c.CALLS[call], address[function], ctypes.addressof(refs), 3, ctypes.addressof(values)
        )

    ports = (c._Port * 5)(
        port(0, "fmi3GetBoolean", 2, out_bool),
        port(0, "fmi3GetInt32", 3, out_int),
        port(0, "fmi3SetInt32", 4, in_int3),
        port(0, "fmi3SetBoolean", 5, in_bool),
        port(1, "fmi2SetBoolean", 6, in_int2),
    )
    identity, reverse = (ctypes.c_int * 3)(0, 1, 2), (ctypes.c_int * 3)(2, 1, 0)

    def copy(kind, source, target):
        addresses = [ctypes.addressof(a) for a in (source, reverse, target, identity)]
        return c._Copy(kind, *addresses, 3)

    copies = (c._Copy * 3)(
        copy(c.INTEGER, out_int, in_int3),
        copy(c.INTEGER_TO_BOOLEAN, out_int, in_bool),
        copy(c.BOOLEAN_TO_INTEGER, out_bool, in_int2),
    )
    step_ops = (c._Op * 2)(c._Op(c.STEP, 1, 0, 1, 1e-3), c._Op(c.STEP, 1, 1, 1, 1e-3))
    after_ops = (c._Op * 4)(
        c._Op(c.TRANSFER, 1, 0, 2, 0.0),  # FMU 0: get its Booleans and Int32
        c._Op(c.COPY, 1, 0, 3, 0.0),
        c._Op(c.TRANSFER, 1, 2, 2, 0.0),  # FMU 0: set its Int32 and Booleans
        c._Op(c.TRANSFER, 1, 4, 1, 0.0),  # FMU 1: set its Booleans
    )
    columns = [(ctypes.c_int * 3)(1, 2, 3), (ctypes.c_int * 3)(4, 5, 6)]
    records = (c._Record * 2)(
        c._Record(
            c.BOOLEAN, ctypes.addressof(out_bool), ctypes.addressof(identity), ctypes.addressof(columns[0]), 3
        ),
        c._Record(
            c.INTEGER, ctypes.addressof(in_int2), ctypes.addressof(identity), ctypes.addressof(columns[1]), 3
        ),
    )
    n_points = 6
    due = (ctypes.c_ubyte * n_points)(*([1] * n_points))
    rows = np.full((n_points, 7), -1.0)
    plan = _plan(
        c,
        {
            "instances": instances,
            "ports": ports,
            "copies": copies,
            "step_ops": step_ops,
            "after_ops": after_ops,
            "records": records,
        },
        due,
        rows,
        start_time=0.0,
    )
    keep = (
        callbacks,
        out_bool,
        in_bool,
        out_int,
        in_int3,
        in_int2,
        refs,
        instances,
        ports,
        identity,
        reverse,
    )
    keep += (copies, step_ops, after_ops, columns, records, due)
    return plan, rows, keep


def test_the_c_loop_calls_fmi3_functions_and_moves_one_byte_booleans_as_numpy() -> None:
    log: list = []
    flags = [ctypes.c_int(0), ctypes.c_int(0)]
    plan, rows, keep = _fake_fmi3_plan(log, flags, {})
    done, outcome = _advance(plan, 0, 5, 0)
    assert (done, outcome.position, outcome.rows) == (0, 5, 5)
    steps = [entry for entry in log if entry[0].startswith("step")]
    assert steps[:2] == [("step3", 1, 0.0, 1e-3, True), ("step2", 2, 0.0, 1e-3, 1)]
    for row, point in zip(rows, range(1, 6)):
        at = [i for i, entry in enumerate(log) if entry[0] == "step3"][point - 1]
        booleans, integers = log[at + 2], log[at + 3]
        assert booleans[0] == "get_boolean" and integers[0] == "get_int32" and integers[3] == [4, 5, 6]
        bools, ints = np.array(booleans[2], dtype=np.bool_), np.array(integers[2], dtype=np.int32)
        into_int3, into_bool, into_int2 = np.zeros(3, np.int32), np.zeros(3, np.bool_), np.zeros(3, np.int32)
        for target, source in ((into_int3, ints), (into_bool, ints), (into_int2, bools)):
            apply_plan([(source, np.array([2, 1, 0]), target, np.arange(3), None, np.zeros(3))])
        assert log[at + 4] == ("set_int32", 1, into_int3.tolist())
        assert log[at + 5] == ("set_boolean3", 1, into_bool.astype(np.uint8).tolist())
        assert log[at + 6] == ("set_boolean2", 2, into_int2.tolist())
        expected = np.concatenate([[point * 1e-3], bools.astype(np.float64), into_int2.astype(np.float64)])
        assert row.tobytes() == expected.tobytes()
    assert rows[5, 0] == -1.0


@pytest.mark.parametrize(
    "fail,expected",
    [  # {(call, n-th occurrence): (status, terminateSimulation)}: (return code, instance, port, status, point)
        ({("step3", 2): (0, True)}, (3, 0, -1, 0, 1)),  # OK, asked to terminate
        ({("step3", 1): (1, True)}, (3, 0, -1, 1, 0)),  # a warning, asked to terminate
        ({("step3", 3): (2, True)}, (1, 0, -1, 2, 2)),  # a discard first: a failed call
        ({("set_boolean3", 1): (3, False)}, (1, 0, 3, 3, 1)),  # fmi3SetBoolean: error
        ({("set_boolean2", 2): (3, False)}, (1, 1, 4, 0, 2)),  # an error logged with status OK
    ],
)
def test_the_c_loop_stops_at_a_failed_fmi3_call_or_a_request_to_terminate(fail, expected) -> None:
    log: list = []
    flags = [ctypes.c_int(0), ctypes.c_int(0)]
    plan, rows, keep = _fake_fmi3_plan(log, flags, fail)
    done, outcome = _advance(plan, 0, 5, 0)
    assert (done, outcome.instance, outcome.port, outcome.status, outcome.point) == expected
    assert outcome.position == outcome.point
    assert outcome.rows == outcome.point - (outcome.port >= 0)  # a step of p fails at p, an exchange at p + 1
    assert log[-1][0] == next(iter(fail))[0]  # nothing is called after it
