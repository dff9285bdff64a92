"""The native VehicleManoeuvre and MotionCueing FMUs against their Python flavour (tests/test_native_fmus.py's
checks for the driving-simulator FMUs).

Interface (modelDescription equal to the Python flavour's, fmpy's validator, exported symbols, no mutable
globals, start values), every output bit-identical to the Python FMU at every step of each manoeuvre and each
cueing algorithm, FMU state save/restore and serialization into another instance (the table of manoeuvre 3
reloaded), misuse and invalid parameters answered with fmi2Error and the Python flavour's message, refused
steps (fmi2Discard, state kept); the sanitizer fuzzing of every native FMU is tests/test_native_fmus_fuzz.py.
"""

from __future__ import annotations

import math
import os
import zipfile

import pytest
import test_native_fmus as generic
from native_fmu_helpers import (
    DISCARD,
    ERROR,
    OK,
    Library,
    NativeSlave,
    description_root,
    libraries,
)

from fmu_export.recipes import RECIPES
from vehicle_fmu import manoeuvres as mv
from vehicle_fmu.core import IntegrationSettings, VehicleManoeuvreCore
from vehicle_fmu.parameters import DriverSettings, ManoeuvreSettings, VehicleParameters
from vehicle_fmu.variables import REAL_OUTPUTS, VEHICLE_MANOEUVRE

VEHICLE_START = {v.name: v.start for v in VEHICLE_MANOEUVRE.variables}

DRIVING = ("VehicleManoeuvre", "MotionCueing")
HEAD = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
PREVIEW = tuple(f"{name}_preview_{k}" for name in ("f_x", "f_y", "omega_x", "omega_y") for k in range(1, 11))
TABLE = "time,f_x,f_y,f_z,omega_x,omega_y,omega_z\n0,0,0,9.81,0,0,0\n1.5,-2,1,9.81,0.05,0.1,0\n3,0.5,-3,10,0,-0.1,0.2\n"


@pytest.fixture(scope="module")
def libs(native_dir):
    yield from libraries(Library, native_dir, DRIVING)


@pytest.fixture(scope="module")
def py_libs(fmu_dir):
    yield from libraries(Library, fmu_dir, DRIVING)


def _vrs(lib: Library, kind: str) -> list[int]:
    return [v.valueReference for v in lib.md.modelVariables if v.causality == "output" and v.type == kind]


def _outputs(s: NativeSlave) -> tuple:
    """Every output: (Real values, Integer values, Boolean values)."""
    return tuple(s.get_vr(kind, _vrs(s.lib, kind))[1] for kind in ("Real", "Integer", "Boolean"))


# ---------------------------------------------------------------------------------------------- interface
@pytest.mark.parametrize("fmu", DRIVING)
def test_interface_equals_the_python_flavour(native_dir, fmu_dir, libs, py_libs, fmu) -> None:
    """modelDescription, validator, exported symbols and libraries, read-only data, start values."""
    assert [r.name for r in RECIPES][-2:] == list(DRIVING)
    native, members = description_root(native_dir / f"{fmu}.fmu")
    python, _ = description_root(fmu_dir / f"{fmu}.fmu")
    skip = {"guid", "generationTool", "generationDateAndTime"}
    assert {k: v for k, v in native.attrib.items() if k not in skip} == {
        k: v for k, v in python.attrib.items() if k not in skip
    }
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment", "ModelStructure"):
        assert generic.ET.tostring(native.find(tag)) == generic.ET.tostring(python.find(tag)), tag

    def variables(root):
        return [
            (v.attrib, [(c.tag, c.attrib) for c in v])
            for v in root.find("ModelVariables").iter("ScalarVariable")
        ]

    assert variables(native) == variables(python)
    cs_native, cs_python = native.find("CoSimulation").attrib, python.find("CoSimulation").attrib
    assert cs_python.pop("needsExecutionTool") == "true" and cs_native == cs_python
    files = [f.get("name") for f in native.find("CoSimulation/SourceFiles")]
    assert sorted(files) == sorted(m[len("sources/") :] for m in members if m.endswith(".c"))
    generic.test_validates_without_problems(native_dir, fmu)
    generic.test_binary_exports_only_fmi2_and_needs_only_libc_and_libm(libs, fmu)
    generic.test_binary_has_no_writable_global_data(libs, fmu)
    generic.test_start_values_equal_the_python_flavour_bit_for_bit(libs, py_libs, fmu)


# ---------------------------------------------------------------------------------------------- outputs
def _vehicle_run(libs, py_libs, start: dict, seconds: float, dt: float = 1e-3) -> int:
    """Both flavours of VehicleManoeuvre side by side; every output compared after every step."""
    with (
        NativeSlave(libs["VehicleManoeuvre"], start=start) as n,
        NativeSlave(py_libs["VehicleManoeuvre"], start=start) as p,
    ):
        assert n.statuses == [OK] * len(n.statuses), n.errors()
        assert _outputs(n) == _outputs(p)
        steps = int(round(seconds / dt))
        for _ in range(steps):
            assert n.step(dt) == OK and p.step(dt) == OK
            assert _outputs(n) == _outputs(p), n.t
        return steps


def _core_outputs(core: VehicleManoeuvreCore, names: list[str]) -> tuple:
    """What the Python slave publishes from its core (vehicle_manoeuvre_fmu._publish), as (Real outputs in
    the order ``names``, Integer outputs, no Booleans)."""
    sample = core.signals()
    reals = dict(zip((v.name for v in REAL_OUTPUTS), (*sample[:-2], *core.preview())))
    return [reals[n] for n in names], [int(sample[-2]), int(sample[-1])], []


@pytest.mark.slow
@pytest.mark.parametrize("manoeuvre", [0, 1, 2])
def test_vehicle_outputs_bit_identical_over_each_manoeuvre(libs, py_libs, manoeuvre) -> None:
    """Every output (head signals, diagnostics, preview, phase, cone hits) at every 1 ms step, to 2 s after
    the manoeuvre: the native FMU against the Python core the pythonfmu slave publishes (its adapter keeps no
    state of its own), and against the pythonfmu FMU itself over the first 0.3 s (the adapter's mapping;
    test_vehicle_table_manoeuvre_and_other_settings_bit_identical runs it over 940 steps of other settings).
    Stepping the pythonfmu FMU over the whole manoeuvre took 45-125 s per manoeuvre; the core, 0.3-0.5 s."""
    settings = ManoeuvreSettings(manoeuvre=manoeuvre)
    end = mv.manoeuvre_end_time(settings) + 2.0
    assert _vehicle_run(libs, py_libs, {"manoeuvre": manoeuvre}, 0.3) == 300
    lib = libs["VehicleManoeuvre"]
    names = [v.name for v in lib.md.modelVariables if v.causality == "output" and v.type == "Real"]
    integers = [v.name for v in lib.md.modelVariables if v.causality == "output" and v.type == "Integer"]
    assert integers == ["manoeuvre_phase", "cone_hits"]
    core = VehicleManoeuvreCore(
        VehicleParameters(),
        DriverSettings(),
        settings,
        IntegrationSettings(VEHICLE_START["internal_step"]),
        None,
    )
    phases = set()
    with NativeSlave(lib, start={"manoeuvre": manoeuvre}) as n:
        assert n.statuses == [OK] * len(n.statuses), n.errors()
        assert _outputs(n) == _core_outputs(core, names)
        steps = int(round(end / 1e-3))
        for _ in range(steps):
            t = n.t
            assert n.step(1e-3) == OK
            core.advance(t + 1e-3)  # the slave's step_model(t, dt): advance(t + dt)
            outputs = _outputs(n)
            assert outputs == _core_outputs(core, names), n.t
            phases.add(outputs[1][0])
    assert steps > 7000 and len(phases) >= 3  # the manoeuvre ran through its phases


@pytest.mark.slow
def test_vehicle_table_manoeuvre_and_other_settings_bit_identical(libs, py_libs, tmp_path) -> None:
    table = tmp_path / "drive.csv"
    table.write_text(TABLE)
    _vehicle_run(libs, py_libs, {"manoeuvre": 3, "table_file": str(table)}, 5.0, 0.01)
    start = {
        "manoeuvre": 0,
        "speed": 15.0,
        "start_time": 0.5,
        "mu": 0.8,
        "head_z": 0.7,
        "internal_step": 5e-4,
    }
    _vehicle_run(libs, py_libs, start, 4.0, 0.0125)
    _vehicle_run(libs, py_libs, {"manoeuvre": 1, "internal_step": 0.01, "brake_deceleration": 8.0}, 6.0, 0.05)


def _vehicle_signals(
    libs, manoeuvre: int, seconds: float, dt: float
) -> list[tuple[list[float], list[float]]]:
    """Head signals and preview of the native VehicleManoeuvre (bit-identical to the Python one) per step."""
    rows = []
    with NativeSlave(libs["VehicleManoeuvre"], start={"manoeuvre": manoeuvre}) as v:
        for _ in range(int(round(seconds / dt))):
            rows.append((v.get(*HEAD), v.get(*PREVIEW)))
            assert v.step(dt) == OK
    return rows


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", [0, 1, 2])
@pytest.mark.parametrize("manoeuvre", [0, 1, 2])
def test_cueing_outputs_bit_identical_for_each_algorithm_and_manoeuvre(
    libs, py_libs, manoeuvre, algorithm
) -> None:
    """The vehicle's signals and preview into both flavours of MotionCueing: every reference, tilt and flag
    at every step (2 ms steps, to 2 s after the manoeuvre)."""
    dt = 2e-3
    end = mv.manoeuvre_end_time(ManoeuvreSettings(manoeuvre=manoeuvre)) + 2.0
    rows = _vehicle_signals(libs, manoeuvre, end, dt)
    with (
        NativeSlave(libs["MotionCueing"], start={"algorithm": algorithm}) as n,
        NativeSlave(py_libs["MotionCueing"], start={"algorithm": algorithm}) as p,
    ):
        assert n.statuses == [OK] * 4 and _outputs(n) == _outputs(p)
        moved = 0.0
        for head, preview in rows:
            for s in (n, p):
                s.set(**dict(zip(HEAD, head)), **dict(zip(PREVIEW, preview)))
                assert s.step(dt) == OK
            outputs = _outputs(n)
            assert outputs == _outputs(p), n.t
            moved = max(moved, abs(outputs[0][1]), abs(outputs[0][2]))
        assert (moved > 0.01) == (algorithm != 2)


# ---------------------------------------------------------------------------------------------- state
@pytest.mark.parametrize("fmu", DRIVING)
def test_state_save_restore_and_serialization_are_bit_exact(libs, fmu, tmp_path) -> None:
    table = tmp_path / "drive.csv"
    table.write_text(TABLE)
    starts = (
        [{"manoeuvre": 2}, {"manoeuvre": 3, "table_file": str(table)}]
        if fmu == "VehicleManoeuvre"
        else [{"algorithm": 0}, {"algorithm": 1}]
    )
    signals = _vehicle_signals(libs, 0, 4.0, 2e-3)

    def drive(s: NativeSlave, first: int, steps: int) -> list:
        rows = []
        for k in range(first, first + steps):
            if fmu == "MotionCueing":
                head, preview = signals[k]
                s.set(**dict(zip(HEAD, head)), **dict(zip(PREVIEW, preview)))
            assert s.step(2e-3) == OK
            rows.append(_outputs(s))
        return rows

    for start in starts:
        with NativeSlave(libs[fmu], start=start) as s:
            drive(s, 0, 900)
            state = s.get_state()
            blob = s.serialize(state)
            t = s.t
            first = drive(s, 900, 600)
            assert s.set_state(state) == OK
            s.t = t
            assert drive(s, 900, 600) == first
            assert s.free_state(state) == OK
        with NativeSlave(libs[fmu], name="other", initialize=False) as s:
            status, restored = s.deserialize(blob)
            assert status == OK and s.set_state(restored) == OK
            s.t = t
            assert drive(s, 900, 600) == first
            assert s.serialize(restored) == blob
            s.free_state(restored)


# ---------------------------------------------------------------------------------------------- misuse
@pytest.mark.parametrize("fmu", DRIVING)
def test_call_sequence_misuse_gives_errors_with_the_python_wording(libs, py_libs, fmu) -> None:
    with NativeSlave(libs[fmu], initialize=False) as n, NativeSlave(py_libs[fmu], initialize=False) as p:
        native, python = generic._sequence(n), generic._sequence(p)
        assert [m for _, m in n.messages] == [m for _, m in p.messages]
        assert [s for s, _ in n.messages] == [ERROR] * len(n.messages)
    expected = [
        ERROR,
        OK,
        OK,
        ERROR,
        ERROR,
        ERROR,
        OK,
        ERROR,
        *[ERROR] * 5,
        OK,
        ERROR,
        ERROR,
        ERROR,
        ERROR,
        ERROR,
    ]
    if fmu == "MotionCueing":  # a Real input set to inf is refused, the next step discarded
        expected += [ERROR, DISCARD, OK]
    expected += [OK, OK, ERROR, ERROR]
    assert native == expected
    assert len(python) == len(native) and set(python) <= {OK, DISCARD}


def _invalid_parameters(fmu: str) -> list[tuple[str, object]]:
    """Every parameter with a value the Python flavour refuses, plus the cross checks."""
    table = next(r for r in RECIPES if r.name == fmu).load_table()
    cases: list[tuple[str, object]] = []
    for v in table.variables:
        if v.causality != "parameter":
            continue
        if v.type == "Real":
            cases += [(v.name, -1e9), (v.name, math.inf)]
        elif v.type == "Integer":
            cases.append((v.name, -5))
    if fmu == "VehicleManoeuvre":
        cases += [("manoeuvre", 3), ("speed", 70.5), ("internal_step", 1e-4), ("internal_step", 0.02)]
        cases += [("sine_periods", 1001), ("head_x", 5.5), ("lane_margin", 1.5), ("brake_ramp_time", 4.0)]
        cases += [("manoeuvre", 3), ("table_file", "/nonexistent/x.csv"), ("sine_amplitude", 0.6)]
    else:
        cases += [("algorithm", 3), ("mpc_iterations", 1001), ("stroke_reserve", 0.5), ("tilt_max", 1.6)]
        cases += [("l_min", 0.8), ("l0", 0.75), ("l_max", 0.5)]
    return cases


@pytest.mark.parametrize("fmu", DRIVING)
def test_invalid_parameters_fail_initialization_with_the_python_message(libs, py_libs, fmu, tmp_path) -> None:
    checked = 0
    for name, value in _invalid_parameters(fmu):
        start = {name: value}
        if name == "table_file":
            start = {"manoeuvre": 3, "table_file": value}
        if name == "brake_ramp_time":
            start = {"manoeuvre": 1, "brake_ramp_time": value}
        with NativeSlave(libs[fmu], start=start) as n, NativeSlave(py_libs[fmu], start=start) as p:
            assert n.statuses[-1] == ERROR and ERROR in n.statuses, (name, value)
            assert n.step() == ERROR and "fmi2DoStep is not allowed in failed" in n.last()[1]
            p.step()
            assert [m for _, m in n.messages] == [m for _, m in p.messages], (name, value)
            checked += 1
    assert checked > 30


def test_bad_vehicle_tables_are_refused_naming_file_and_line(libs, py_libs, tmp_path) -> None:
    header = "time,f_x,f_y,f_z,omega_x,omega_y,omega_z\n"
    cases = [
        header + "0,0,0,9.81,0,0,0\n1,-2,1,9.81,0,inf,0\n",
        header + "0,0,0,9.81,0,0,0\n1,0,x,9.81,0,0,0\n",
        header + "0,0,0,9.81,0,0,0\n0,0,0,9.81,0,0,0\n",
        "time,f_x\n",
        "",
    ]
    for k, text in enumerate(cases):
        path = tmp_path / f"bad{k}.csv"
        path.write_text(text)
        start = {"manoeuvre": 3, "table_file": str(path)}
        with (
            NativeSlave(libs["VehicleManoeuvre"], start=start) as n,
            NativeSlave(py_libs["VehicleManoeuvre"], start=start) as p,
        ):
            assert n.statuses == [OK, OK, OK, ERROR]
            assert f"vehicle table {str(path)!r}" in n.errors() and n.errors() == p.errors()
    os.mkfifo(tmp_path / "pipe.csv")
    start = {"manoeuvre": 3, "table_file": str(tmp_path / "pipe.csv")}
    with NativeSlave(libs["VehicleManoeuvre"], start=start) as n:
        assert "is not a regular file" in n.errors()


def test_a_bare_table_file_name_is_found_in_the_fmu_resources(native_dir, py_libs, tmp_path) -> None:
    folder = tmp_path / "with space"
    with zipfile.ZipFile(native_dir / "VehicleManoeuvre.fmu") as archive:
        archive.extractall(folder)
    (folder / "resources").mkdir()
    (folder / "resources" / "drive.csv").write_text(TABLE)
    (tmp_path / "drive.csv").write_text(TABLE)
    lib = Library(folder)
    with (
        NativeSlave(lib, start={"manoeuvre": 3, "table_file": "drive.csv"}) as n,
        NativeSlave(
            py_libs["VehicleManoeuvre"], start={"manoeuvre": 3, "table_file": str(tmp_path / "drive.csv")}
        ) as p,
    ):
        assert n.statuses == [OK] * 4, n.errors()
        for _ in range(400):
            assert n.step(0.01) == OK and p.step(0.01) == OK
            assert _outputs(n) == _outputs(p)


def test_refused_steps_are_discarded_with_the_python_message_and_keep_the_state(libs, py_libs) -> None:
    """The vehicle: a roll mode so stiff that the state overflows once the sine steer starts (reached by the
    preview); the cueing: a step longer than the 10 s every FMU accepts, and non-finite inputs."""
    start = {"manoeuvre": 2, "start_time": 3.0, "roll_frequency": 1e150}
    with (
        NativeSlave(libs["VehicleManoeuvre"], start=start) as n,
        NativeSlave(py_libs["VehicleManoeuvre"], start=start) as p,
        NativeSlave(libs["VehicleManoeuvre"], start=start) as twin,
    ):
        for s in (n, p, twin):
            assert s.step(0.5) == OK and s.step(0.5) == OK
        before = _outputs(n)
        assert n.step(0.5) == DISCARD and p.step(0.5) == DISCARD
        assert n.last() == p.last() and n.last()[1] == (
            "step from t = 1.0 s by 0.5 s failed: the vehicle state became -inf at t = 3 s"
        )
        assert _outputs(n) == before
        assert n.step(0.0) == ERROR  # and the step size check comes first
        assert n.step(1e-3) == DISCARD
        assert twin.step(1e-3) == DISCARD and twin.last() == n.last()
    with (
        NativeSlave(libs["MotionCueing"], start={"algorithm": 1}) as n,
        NativeSlave(py_libs["MotionCueing"], start={"algorithm": 1}) as p,
    ):
        for s in (n, p):
            s.set(f_x=-3.0, f_y=2.0, omega_z=0.1)
            assert s.step(0.01) == OK
        before = _outputs(n)
        # a step so long that the discretization would overflow (2.0 ** 1024 in the scaling) is refused before
        # the core sees it: every FMU bounds its communication step (10 s), in both flavours alike
        assert n.step(5e306) == DISCARD and p.step(5e306) == DISCARD
        assert n.last() == p.last() and "communication step size must be at most 10.0 s" in n.last()[1]
        assert _outputs(n) == before
        for s in (n, p):
            assert s.set(f_y=math.nan) == (ERROR if s is n else OK)
            assert s.step(0.01) == DISCARD
            s.set(f_y=2.0)
            assert s.step(0.01) == OK
        assert [m for _, m in n.messages] == [m for _, m in p.messages]
        assert "f_y = nan m/s2 refused: the value must be finite" in n.errors()
        assert _outputs(n) == _outputs(p)


# ---------------------------------------------------------------------------------------------- chain
@pytest.mark.slow
@pytest.mark.parametrize("algorithm", [0, 1])
def test_the_driving_chain_on_native_fmus_equals_the_python_chain(fmu_dir, native_dir, algorithm) -> None:
    """fdsc_apps.drive's chain (ssp/driving: vehicle -> cueing -> controller -> plant) through the lane change's first
    gates, every recorded column bit for bit."""
    from cosim.master import simulate
    from fdsc_apps.drive import driving_system

    parameters = {"cueing.algorithm": algorithm}
    python = simulate(driving_system(fmu_dir, parameters), stop_time=3.5)
    native = simulate(driving_system(native_dir, parameters), stop_time=3.5)
    assert native.columns == python.columns and len(native.columns) > 100
    assert generic.np.array_equal(native.rows, python.rows)
    assert generic.np.ptp(native["cueing.phi_tilt"]) > 1e-3 and generic.np.ptp(native["plant.l2"]) > 1e-4
