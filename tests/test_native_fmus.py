"""The native (C) FMUs: interface equal to the Python flavour's, FMI behaviour (statuses and messages), state.

Each misuse is driven on both flavours with the same calls: the native flavour answers with an error status
where pythonfmu can only log, and logs the same words.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
import threading
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from native_fmu_helpers import (
    DISCARD,
    ERROR,
    FMUS,
    OK,
    WARNING,
    Library,
    NativeSlave,
    description_root,
    libraries,
)
from test_reliability import CONTROLLER_INVALID, PLANT_INVALID, REFERENCE_INVALID

from fmu_export.native_build import build_native_fmu, config_header, native_guid
from fmu_export.recipes import RECIPES
from fmu_support.variables import DEFAULT_EXPERIMENT

MEASURED = ("l1", "l2", "l3", "gamma", "dl1", "dl2", "dl3", "dgamma")
HOLD = (10.0 + 30.0 / 3.0) * 9.8 + 900.0 / 3.0  # robot gravity plus a third of the person per leg [N]


@pytest.fixture(scope="module")
def libs(native_dir):
    yield from libraries(Library, native_dir, FMUS)


@pytest.fixture(scope="module")
def py_libs(fmu_dir):
    yield from libraries(Library, fmu_dir, FMUS)


# ---------------------------------------------------------------------------------------------- interface
@pytest.mark.parametrize("fmu", FMUS)
def test_model_description_matches_the_python_flavour(native_dir, fmu_dir, fmu) -> None:
    native, members = description_root(native_dir / f"{fmu}.fmu")
    python, _ = description_root(fmu_dir / f"{fmu}.fmu")
    skip = {"guid", "generationTool", "generationDateAndTime"}
    assert {k: v for k, v in native.attrib.items() if k not in skip} == {
        k: v for k, v in python.attrib.items() if k not in skip
    }
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment", "ModelStructure"):
        assert ET.tostring(native.find(tag)) == ET.tostring(python.find(tag)), tag
    assert native.find("DefaultExperiment").attrib == {
        "startTime": str(DEFAULT_EXPERIMENT["start_time"]),
        "stopTime": "10.0",
        "stepSize": "0.001",
    }

    def variables(root):
        return [
            (v.attrib, [(c.tag, c.attrib) for c in v])
            for v in root.find("ModelVariables").iter("ScalarVariable")
        ]

    assert variables(native) == variables(python)
    recipe = next(r for r in RECIPES if r.name == fmu)
    assert len(variables(native)) == len(recipe.load_table().variables)
    cs_native, cs_python = native.find("CoSimulation").attrib, python.find("CoSimulation").attrib
    assert cs_python.pop("needsExecutionTool") == "true" and "needsExecutionTool" not in cs_native
    assert cs_native == cs_python
    assert cs_native["canGetAndSetFMUstate"] == cs_native["canSerializeFMUstate"] == "true"
    assert cs_native["canHandleVariableCommunicationStepSize"] == "true"
    files = [f.get("name") for f in native.find("CoSimulation/SourceFiles")]
    assert "fmi2Functions.c" in files and all(f"sources/{f}" in members for f in files)
    assert sorted(files) == sorted(m[len("sources/") :] for m in members if m.endswith(".c"))
    assert f"binaries/linux64/{fmu}.so" in members


@pytest.mark.parametrize("fmu", FMUS)
def test_validates_without_problems(native_dir, fmu) -> None:
    assert validate_fmu(str(native_dir / f"{fmu}.fmu")) == []


@pytest.mark.parametrize("fmu", FMUS)
def test_binary_exports_only_fmi2_and_needs_only_libc_and_libm(libs, fmu) -> None:
    for tool in ("nm", "readelf"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} (binutils) is not on PATH")
    path = str(libs[fmu].path)
    symbols = subprocess.run(["nm", "-D", "--defined-only", path], capture_output=True, text=True, check=True)
    names = [line.split()[-1] for line in symbols.stdout.splitlines() if line.strip()]
    assert len(names) >= 30 and "fmi2DoStep" in names and "fmi2Instantiate" in names
    assert [n for n in names if not n.startswith("fmi2")] == []
    dynamic = subprocess.run(["readelf", "-d", path], capture_output=True, text=True, check=True).stdout
    needed = sorted(line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "(NEEDED)" in line)
    assert needed == ["libc.so.6", "libm.so.6"]
    assert libs[fmu].functions["fmi2GetVersion"]() == b"2.0"
    assert libs[fmu].functions["fmi2GetTypesPlatform"]() == b"default"


@pytest.mark.parametrize("fmu", FMUS)
def test_binary_has_no_writable_global_data(libs, fmu) -> None:
    """No mutable globals: every data object of the library is read-only (.rodata, RELRO) except crt's."""
    if shutil.which("objdump") is None:
        pytest.skip("objdump (binutils) is not on PATH")
    table = subprocess.run(["objdump", "-t", str(libs[fmu].path)], capture_output=True, text=True, check=True)
    writable = set()
    for line in table.stdout.splitlines():
        fields = line.split()
        if len(fields) >= 6 and "O" in fields[1:3] and any(f in (".data", ".bss") for f in fields):
            writable.add(fields[-1])
    assert writable <= {"completed.0", "__dso_handle", "__TMC_END__"}
    assert "fdsc_variables" in table.stdout


@pytest.mark.outside_tool
def test_sources_compile_without_warnings(tmp_path) -> None:
    """The shipped sources/ alone, with -Werror and stricter warnings than the build's."""
    from fmu_export.native_build import compile_binary, stage_sources

    for recipe in RECIPES:
        _, _, c_files = stage_sources(recipe, tmp_path / recipe.name)
        flags = ("-Werror", "-Wshadow", "-Wconversion", "-Wstrict-prototypes", "-Wmissing-prototypes")
        compile_binary(tmp_path / recipe.name, c_files, tmp_path / f"{recipe.name}.so", flags)


def test_build_is_deterministic_and_the_guid_follows_table_and_sources(native_dir, tmp_path) -> None:
    again = build_native_fmu(RECIPES[0], tmp_path)
    assert again.read_bytes() == (native_dir / "Platform4DOF.fmu").read_bytes()
    guids = {r.name: native_guid(r.load_table(), r.source_paths()) for r in RECIPES}
    assert len(set(guids.values())) == len(RECIPES)
    table = RECIPES[0].load_table()
    assert native_guid(table, RECIPES[0].source_paths()[:-1]) != guids["Platform4DOF"]
    header = config_header(table, guids["Platform4DOF"])
    assert (
        "vr_F1 = 0," in header
        and f"vr_integrator = {table.index['integrator']}," in header
        and f"#define FDSC_N_VARIABLES {len(table.variables)}" in header
    )


@pytest.mark.parametrize("fmu", FMUS)
def test_start_values_equal_the_python_flavour_bit_for_bit(libs, py_libs, fmu) -> None:
    """Every variable read after instantiation (and, for outputs, after initialization) as the Python FMU."""
    for initialize in (False, True):
        with (
            NativeSlave(libs[fmu], initialize=initialize) as n,
            NativeSlave(py_libs[fmu], initialize=initialize) as p,
        ):
            assert n.statuses == [OK] * (3 if initialize else 0)
            for v in libs[fmu].md.modelVariables:
                status, native = n.get_vr(v.type, [v.valueReference])
                assert status == OK
                assert native == p.get_vr(v.type, [v.valueReference])[1], v.name
                if v.type == "Real" and not initialize:
                    assert native[0] == float(v.start) or f"{native[0]:.16g}" == v.start, v.name


# ---------------------------------------------------------------------------------------------- misuse
def _sequence(s: NativeSlave) -> list[int]:
    """Misuse of the call sequence (test_reliability's), every status in order."""
    output = next(v for v in s.lib.md.modelVariables if v.causality == "output" and v.type == "Real")
    fixed = next(v for v in s.lib.md.modelVariables if v.causality == "parameter" and v.type == "Real")
    real_input = next((v for v in s.lib.md.modelVariables if v.causality == "input"), None)
    statuses = [s.step(), s.setup(), s.enter(), s.step(), s.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)]
    statuses += [s.enter(), s.exit(), s.exit(), s.step(-1e-3), s.step(float("nan")), s.step(0.0)]
    statuses += [s.step(at=1.0), s.step(at=float("inf")), s.step()]
    statuses += [
        s.set_vr("Real", [output.valueReference], [1.0]),
        s.set_vr("Real", [fixed.valueReference], [1.0]),
    ]
    statuses += [s.set_vr("Real", [9999], [1.0]), s.set_vr("Integer", [output.valueReference], [1])]
    statuses.append(s.get_vr("Integer", [output.valueReference])[0])
    if real_input is not None:
        statuses += [s.set_vr("Real", [real_input.valueReference], [math.inf]), s.step()]
        statuses += [
            s.set_vr("Real", [real_input.valueReference], [real_input.start and float(real_input.start)])
        ]
    statuses += [s.step(), s.call("fmi2Terminate"), s.step(), s.set_vr("Real", [fixed.valueReference], [2.0])]
    return statuses


@pytest.mark.parametrize("fmu", FMUS)
def test_call_sequence_misuse_gives_errors_with_the_python_wording(libs, py_libs, fmu) -> None:
    with NativeSlave(libs[fmu], initialize=False) as n, NativeSlave(py_libs[fmu], initialize=False) as p:
        native, python = _sequence(n), _sequence(p)
        assert [m for _, m in n.messages] == [m for _, m in p.messages]
        assert [s for s, _ in n.messages] == [ERROR] * len(n.messages)
    errors = [ERROR] * 5
    expected = [ERROR, OK, OK, ERROR, ERROR, ERROR, OK, ERROR, *errors, OK, ERROR, ERROR, ERROR, ERROR, ERROR]
    if fmu != "MotionReference":
        expected += [ERROR, DISCARD, OK]
    expected += [OK, OK, ERROR, ERROR]
    assert native == expected
    assert len(python) == len(native) and set(python) <= {OK, DISCARD}  # pythonfmu cannot return an error
    text = " | ".join(m for _, m in n.messages)
    for words in (
        "fmi2DoStep is not allowed in instantiated",
        "fmi2DoStep is not allowed in initialization mode",
        "fmi2SetupExperiment is only allowed after instantiation, not in initialization mode",
        "fmi2EnterInitializationMode is not allowed in initialization mode",
        "fmi2ExitInitializationMode is not allowed in step mode",
        "communication step size must be > 0 s and finite, got -0.001",
        "communication step size must be > 0 s and finite, got nan",
        "communication step size must be > 0 s and finite, got 0.0",
        "doStep at t = 1.0 s does not continue the FMU's time 0.0 s",
        "doStep at t = inf s does not continue the FMU's time 0.0 s",
        "is an output and cannot be set",
        "is a fixed parameter and cannot be set in step mode",
        f"value reference 9999 is not a Real variable of {fmu}",
        "is not a Integer variable of",
        "fmi2DoStep is not allowed in terminated",
        "after fmi2Terminate",
    ):
        assert words in text, words
    if fmu != "MotionReference":
        assert "= inf " in text and "refused: the value must be finite" in text


@pytest.mark.parametrize(
    "fmu,name,value,message",
    [("Platform4DOF", *c) for c in PLANT_INVALID]
    + [("FuzzyDSCController", *c) for c in CONTROLLER_INVALID]
    + [("MotionReference", *c) for c in REFERENCE_INVALID],
)
def test_invalid_parameters_fail_initialization_with_name_and_value(libs, py_libs, fmu, name, value, message):
    with (
        NativeSlave(libs[fmu], start={name: value}) as n,
        NativeSlave(py_libs[fmu], start={name: value}) as p,
    ):
        assert n.statuses == [OK, OK, OK, ERROR]
        assert message in n.errors()
        assert (
            n.step() == ERROR
            and "fmi2DoStep is not allowed in failed: initialization of instance failed" in n.last()[1]
        )
        p.step()
        assert [m for _, m in n.messages] == [m for _, m in p.messages]


@pytest.mark.parametrize("fmu", ["Platform4DOF", "FuzzyDSCController"])
def test_non_finite_inputs_are_refused_and_the_step_discarded(libs, py_libs, fmu) -> None:
    name = "F2" if fmu == "Platform4DOF" else "l2"
    with NativeSlave(libs[fmu]) as n, NativeSlave(py_libs[fmu]) as p:
        for s in (n, p):
            s.statuses = [
                s.step(),
                s.set(**{name: math.nan}),
                s.step(),
                s.set(
                    **{name: -math.inf, "dl1": 1e300}
                    if fmu != "Platform4DOF"
                    else {name: -math.inf, "F1": 1e300}
                ),
            ]
            s.statuses += [s.step(), s.set(**{name: 0.5}), s.step()]
        assert n.statuses == [OK, ERROR, DISCARD, ERROR, DISCARD, OK, OK]
        assert [m for _, m in n.messages] == [m for _, m in p.messages]
        unit = "N" if fmu == "Platform4DOF" else "m"
        assert n.messages[0] == (ERROR, f"{name} = nan {unit} refused: the value must be finite")
        assert n.messages[1] == (ERROR, f"{name} = nan {unit} refused: the value must be finite")
        assert n.messages[3] == (ERROR, f"{name} = -inf {unit} refused: the value must be finite")
        assert n.t == pytest.approx(2e-3)
        outputs = [
            v.valueReference
            for v in libs[fmu].md.modelVariables
            if v.causality == "output" and v.type == "Real"
        ]
        assert n.reals(outputs) == p.reals(outputs)


def test_several_refusals_are_joined_in_the_order_they_were_made(libs, py_libs) -> None:
    with NativeSlave(libs["Platform4DOF"]) as n, NativeSlave(py_libs["Platform4DOF"]) as p:
        for s in (n, p):
            s.set(F3=math.nan)
            s.set(F1=math.inf)
            s.set(F3=-math.inf)
            s.step()
        assert n.last() == (
            ERROR,
            "F3 = -inf N refused: the value must be finite; F1 = inf N refused: the value must be finite",
        )
        assert n.last()[1] == p.last()[1]


def test_a_failed_step_is_discarded_and_keeps_the_state(libs) -> None:
    """A refused DSC step (dt too long for the filter) and a plant step the integrator cannot finish."""

    def drive(s: NativeSlave, steps: int) -> list[list[float]]:
        rows = []
        for _ in range(steps):
            s.set(l1=0.5 + 0.01 * math.sin(7 * s.t), dl1=0.07 * math.cos(7 * s.t))
            rows.append(s.get("F1", "F2", "tau_gamma", "e_l1"))
            assert s.step() == OK
        return rows

    with NativeSlave(libs["FuzzyDSCController"]) as a, NativeSlave(libs["FuzzyDSCController"]) as b:
        drive(a, 50)
        drive(b, 50)
        assert a.step(0.2) == DISCARD
        assert "dt = 0.2 s is too long for the DSC filter" in a.last()[1] and a.last()[1].startswith(
            "step from t = 0.05"
        )
        assert drive(a, 100) == drive(b, 100)
    start = {"m_h": 0.0, "rtol": 1e-12, "atol": 1e-15}
    with (
        NativeSlave(libs["Platform4DOF"], start=start) as a,
        NativeSlave(libs["Platform4DOF"], start=start) as b,
    ):
        for s in (a, b):
            s.set(F1=200.0, F2=190.0, F3=210.0, tau_gamma=3.0)
            assert s.step(0.05) == OK
        before = a.get(*MEASURED, "end_stop_hits")
        assert a.step(100.0) == DISCARD
        assert "step from t = 0.05 s by 100.0 s failed: " in a.last()[1]
        assert a.get(*MEASURED, "end_stop_hits") == before
        for s in (a, b):
            assert s.step(0.05) == OK
        assert a.get(*MEASURED, "end_stop_hits") == b.get(*MEASURED, "end_stop_hits")


def test_bad_reference_table_is_refused_at_initialization_naming_file_and_line(
    libs, py_libs, tmp_path
) -> None:
    table = tmp_path / "bad.csv"
    table.write_text("time,pz,alpha,beta,gamma\n0,0,0,0,0\n1,0.01,x,0,0\n")
    start = {"profile": 2, "table_file": str(table)}
    with (
        NativeSlave(libs["MotionReference"], start=start) as n,
        NativeSlave(py_libs["MotionReference"], start=start) as p,
    ):
        assert n.statuses == [OK, OK, OK, ERROR]
        assert str(table) in n.errors() and "line 3" in n.errors()
        assert n.errors() == p.errors()
        assert n.step() == ERROR
    good = tmp_path / "good.csv"
    good.write_text("time,pz,alpha,beta,gamma\n0,0,0,0,0\n1,0.01,0.02,0,0\n2,0,0,0,0.1\n")
    start = {"profile": 2, "table_file": str(good)}
    with (
        NativeSlave(libs["MotionReference"], start=start) as n,
        NativeSlave(py_libs["MotionReference"], start=start) as p,
    ):
        names = ("pz_ref", "alpha_ref", "dbeta_ref", "gamma_ref", "dgamma_ref")
        for _ in range(2500):
            assert n.step() == OK and p.step() == OK
            assert n.get(*names) == p.get(*names)
        assert n.get("pz_ref", "alpha_ref") == [pytest.approx(0.0), pytest.approx(0.0)]


def test_workspace_warnings_and_counter_equal_the_python_flavour(libs, py_libs) -> None:
    start = {"pz_amplitude": 0.4, "ramp_time": 0.0}
    with (
        NativeSlave(libs["MotionReference"], start=start) as n,
        NativeSlave(py_libs["MotionReference"], start=start) as p,
    ):
        for _ in range(3000):
            assert n.step() == OK
            p.step()
        assert (
            n.get("workspace_violations") == p.get("workspace_violations")
            and n.get("workspace_violations")[0] > 100
        )
        warnings = [m for s, m in n.messages if s == WARNING]
        assert warnings == [m for s, m in p.messages if s == WARNING] and len(warnings) >= 2
        assert "outside [0.25, 0.75] m" in warnings[0]


def test_outputs_in_initialization_mode_come_from_a_provisional_model(libs, py_libs) -> None:
    for s in (
        NativeSlave(libs["FuzzyDSCController"], initialize=False),
        NativeSlave(py_libs["FuzzyDSCController"], initialize=False),
    ):
        s.setup()
        s.enter()
        s.set(l1=0.49, use_fuzzy=False)
        s.values = s.get("F1", "e_l1")
        s.set(k1=8.0, m_p=-1.0)
        s.status = s.get_vr("Real", [s.vr("F1")])[0]
        s.set(m_p=30.0)
        s.values2 = s.get("F1")
        s.exit()
        s.values3 = s.get("F1", "F_ff1")
        s.close()
        if s.lib is libs["FuzzyDSCController"]:
            native = s
        else:
            python = s
    assert native.values == python.values and native.values[1] == pytest.approx(-0.01)
    assert (
        native.status == ERROR
        and "computing the initial outputs of instance failed: m_p must be > 0 kg" in native.errors()
    )
    assert (
        native.values2 == python.values2
        and native.values3 == python.values3
        and native.values2 != native.values[:1]
    )


# ---------------------------------------------------------------------------------------------- instances
def test_wrong_guid_or_interface_type_gives_null(libs) -> None:
    lib = libs["Platform4DOF"]
    s = NativeSlave(lib, guid="{00000000-0000-0000-0000-000000000000}", initialize=False)
    assert not s.c
    assert s.messages and "GUID {00000000-0000-0000-0000-000000000000} does not match" in s.messages[0][1]
    assert s.messages[0][0] == ERROR
    callbacks = s.callbacks
    model_exchange = lib.functions["fmi2Instantiate"](
        b"me", 0, lib.md.guid.encode(), None, ctypes.cast(ctypes.pointer(callbacks), ctypes.c_void_p), 0, 1
    )
    assert not model_exchange and "co-simulation FMU" in s.messages[-1][1]
    assert lib.functions["fmi2Instantiate"](b"x", 1, None, None, None, 0, 0) is None


def test_unsupported_functions_answer_error(libs) -> None:
    with NativeSlave(libs["FuzzyDSCController"]) as s:
        vr = (ctypes.c_uint * 1)(s.vr("F1"))
        order = (ctypes.c_int * 1)(1)
        value = (ctypes.c_double * 1)()
        assert s.call("fmi2GetRealOutputDerivatives", vr, 1, order, value) == ERROR
        assert "fmi2GetRealOutputDerivatives is not supported by FuzzyDSCController" in s.last()[1]
        assert s.call("fmi2SetRealInputDerivatives", vr, 1, order, value) == ERROR
        assert s.call("fmi2GetDirectionalDerivative", vr, 1, vr, 1, None, None) == ERROR
        assert s.call("fmi2CancelStep") == ERROR
        status = ctypes.c_int()
        assert s.call("fmi2GetStatus", 0, ctypes.byref(status)) == ERROR
        assert s.step() == OK
        time = ctypes.c_double()
        assert s.call("fmi2GetRealStatus", 2, ctypes.byref(time)) == OK and time.value == 1e-3
        flag = ctypes.c_int(7)
        assert s.call("fmi2GetBooleanStatus", 3, ctypes.byref(flag)) == OK and flag.value == 0
        categories = (ctypes.c_char_p * 2)(b"logStatusError", b"nonsense")
        assert (
            s.call("fmi2SetDebugLogging", 1, 2, categories) == ERROR
            and "unknown log category nonsense" in s.last()[1]
        )
        assert s.call("fmi2SetDebugLogging", 0, 0, None) == OK


def test_reset_returns_to_the_start_values(libs) -> None:
    with (
        NativeSlave(libs["Platform4DOF"], start={"m_h": 0.0}) as s,
        NativeSlave(libs["Platform4DOF"], initialize=False) as fresh,
    ):
        s.set(F1=300.0)
        for _ in range(100):
            assert s.step() == OK
        assert s.reset() == OK
        everything = [v.valueReference for v in libs["Platform4DOF"].md.modelVariables if v.type == "Real"]
        assert s.reals(everything) == fresh.reals(everything)
        assert s.initialize() == [OK, OK, OK] and s.step() == OK
        assert s.get("m_h") == [900.0 / 9.8]


# ---------------------------------------------------------------------------------------------- state
def _drive(s: NativeSlave, steps: int) -> list[list[float]]:
    name = s.lib.md.modelName
    rows = []
    for _ in range(steps):
        if name == "Platform4DOF":
            y = s.get(*MEASURED)
            s.set(
                F1=HOLD + 20000 * (0.5 - y[0]) - 2000 * y[4],
                F2=HOLD + 300 * math.sin(s.t),
                F3=HOLD - 20000 * (y[2] - 0.5) - 2000 * y[6],
            )
            s.set(tau_gamma=10.0 * math.sin(3 * s.t), F_dist=50.0 * math.sin(s.t))
        elif name == "FuzzyDSCController":
            s.set(l1=0.5 + 0.01 * math.sin(7 * s.t), dl1=0.07 * math.cos(7 * s.t), pz_ref=0.01 * s.t)
        assert s.step() == OK
        outputs = [v for v in s.lib.md.modelVariables if v.causality == "output"]
        rows.append([s.get_vr(v.type, [v.valueReference])[1][0] for v in outputs])
    return rows


@pytest.mark.parametrize("fmu", FMUS)
def test_state_get_set_and_serialization_are_bit_exact(libs, fmu) -> None:
    start = (
        {"weight_amplitude": 45.0}
        if fmu == "Platform4DOF"
        else {"pz_amplitude": 0.3}
        if fmu == "MotionReference"
        else {}
    )
    with NativeSlave(libs[fmu], start=start) as s:
        _drive(s, 700)
        state = s.get_state()
        blob = s.serialize(state)
        t = s.t
        first = _drive(s, 500)
        assert s.set_state(state) == OK
        s.t = t
        assert _drive(s, 500) == first
        again = s.get_state()  # overwriting a state the host holds reuses it
        assert s.call("fmi2GetFMUstate", ctypes.byref(again)) == OK
        assert s.free_state(state) == OK and s.free_state(again) == OK and not again.value
    with NativeSlave(libs[fmu], name="other", initialize=False) as s:
        status, restored = s.deserialize(blob)
        assert status == OK and s.set_state(restored) == OK
        s.t = t
        assert _drive(s, 500) == first
        assert s.serialize(restored) == blob
        s.free_state(restored)


def test_state_holds_the_mode_and_the_failure(libs) -> None:
    with NativeSlave(libs["Platform4DOF"], start={"m_p": -3.0}) as failed:
        blob = failed.serialize(failed.get_state())
    with NativeSlave(libs["Platform4DOF"]) as s:
        status, state = s.deserialize(blob)
        assert status == OK and s.set_state(state) == OK
        assert s.step() == ERROR
        assert (
            s.last()[1]
            == "fmi2DoStep is not allowed in failed: initialization of instance failed: m_p must be > 0 kg, got -3.0"
        )
    with NativeSlave(libs["Platform4DOF"], initialize=False) as s:
        s.set(F2=math.nan)
        blob = s.serialize(s.get_state())
    with NativeSlave(libs["Platform4DOF"], initialize=False) as s:
        s.set_state(s.deserialize(blob)[1])
        assert s.initialize() == [OK, OK, ERROR] and "F2 = nan N refused" in s.last()[1]


def _forge(blob: bytes, mode: int | None = None) -> bytes:
    """A state blob with its size and FNV-1a checksum made to fit (fmu_support/native/fdsc_instance.c)."""
    import struct

    data = bytearray(blob)
    if mode is not None:
        guid_length = struct.unpack_from("=I", data, 32)[0]
        struct.pack_into("=i", data, 32 + 4 + guid_length + 4 + 8, mode)
    struct.pack_into("=Q", data, 16, len(data))
    value = 14695981039346656037
    for byte in bytes(data[:24]) + bytes(data[32:]):
        value = ((value ^ byte) * 1099511628211) % 2**64
    struct.pack_into("=Q", data, 24, value)
    return bytes(data)


def test_damaged_or_foreign_states_are_refused(libs) -> None:
    with NativeSlave(libs["Platform4DOF"]) as plant, NativeSlave(libs["FuzzyDSCController"]) as controller:
        blob = plant.serialize(plant.get_state())
        status, _ = controller.deserialize(blob)
        assert (
            status == ERROR
            and controller.last()[1] == "fmi2DeSerializeFMUstate: the state does not belong to this FMU"
        )
        damaged = bytearray(blob)
        damaged[len(blob) // 2] ^= 0x40
        assert plant.deserialize(bytes(damaged))[0] == ERROR
        assert plant.last()[1] == "fmi2DeSerializeFMUstate: the state is damaged (size or checksum)"
        assert plant.deserialize(blob[:-1])[0] == ERROR
        assert plant.deserialize(b"not a state")[0] == ERROR
        assert plant.set_state(ctypes.c_void_p(None)) == ERROR
        assert "fmi2SetFMUstate: the state does not belong to this FMU" in plant.last()[1]
        for forged in (_forge(blob[:200]), _forge(blob[:40]), _forge(blob, mode=9), _forge(blob + b"\0" * 8)):
            assert plant.deserialize(forged)[0] == ERROR  # a checksum that fits does not make a state
        assert "the state is damaged (layout)" in plant.errors() and "does not belong" in plant.errors()
        assert plant.deserialize(_forge(blob))[0] == OK  # the forger itself is right
        foreign = controller.get_state()
        assert plant.set_state(foreign) == ERROR and plant.step() == OK  # refused: the plant is untouched
        controller.free_state(foreign)


# ---------------------------------------------------------------------------------------------- threads
def test_four_instances_in_four_threads_equal_a_sequential_run(libs) -> None:
    lib = libs["Platform4DOF"]

    def run(index: int) -> list[list[float]]:
        with NativeSlave(lib, name=f"plant{index}", start={"weight_amplitude": 10.0 * index}) as s:
            rows = []
            for k in range(3000):
                s.set(F1=HOLD + 30 * math.sin(0.01 * k * (index + 1)), F2=HOLD, F3=HOLD - 10 * index)
                assert s.step() == OK
                rows.append(s.get(*MEASURED))
            return rows

    sequential = [run(i) for i in range(4)]
    results: dict[int, list] = {}
    threads = [threading.Thread(target=lambda i=i: results.__setitem__(i, run(i))) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert [results[i] for i in range(4)] == sequential
    assert len({tuple(r[-1]) for r in sequential}) == 4


# ---------------------------------------------------------------------------------------------- fmpy
def test_fmpy_simulates_the_reference_result(native_dir) -> None:
    """fmpy.simulate_fmu with Platform4DOF_in.csv reproduces Platform4DOF_ref.csv (the plant's reference)."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    from plant_fmu.reference_result import INPUT_FILE, OUTPUTS, REFERENCE_FILE, START_VALUES, STEP, STOP_TIME

    result = simulate_fmu(
        str(native_dir / "Platform4DOF.fmu"),
        stop_time=STOP_TIME,
        step_size=STEP,
        output_interval=STEP,
        input=read_csv(str(INPUT_FILE)),
        start_values=START_VALUES,
        output=list(OUTPUTS),
    )
    reference = read_csv(str(REFERENCE_FILE))
    assert len(result) == len(reference) == 1001
    worst = max(float(np.max(np.abs(result[n] - reference[n]))) for n in OUTPUTS)
    print(f"fmpy.simulate_fmu, native plant vs Platform4DOF_ref.csv: max |diff| = {worst:.3g}")
    assert worst <= 1e-10
    assert np.ptp(result["l1"]) > 1e-4


@pytest.mark.parametrize("flavour", ["python", "native"])
def test_fmpy_takes_stop_time_and_step_from_the_default_experiment(native_dir, fmu_dir, flavour) -> None:
    from fmpy import simulate_fmu

    folder = native_dir if flavour == "native" else fmu_dir
    result = simulate_fmu(str(folder / "Platform4DOF.fmu"), start_values={"F1": HOLD, "F2": HOLD, "F3": HOLD})
    assert result["time"][-1] == pytest.approx(DEFAULT_EXPERIMENT["stop_time"])
    # fmpy records every 2**k-th step so that at most 1000 intervals remain: 16 ms from the 1 ms stepSize
    assert result["time"][1] == pytest.approx(16 * DEFAULT_EXPERIMENT["step_size"]) and len(result) == 626


def test_a_bare_table_file_name_is_found_in_the_fmu_resources(native_dir, py_libs, tmp_path) -> None:
    """The resource location URI (percent-encoded here: a space in the folder) names the resources folder."""
    folder = tmp_path / "with space"
    with zipfile.ZipFile(native_dir / "MotionReference.fmu") as archive:
        archive.extractall(folder)
    (folder / "resources").mkdir()
    rows = "time,pz,alpha,beta,gamma\n0,0,0,0,0\n0.5,0.01,0.02,0,0\n1,0,0,0,0.1\n"
    (folder / "resources" / "motion.csv").write_text(rows)
    (tmp_path / "motion.csv").write_text(rows)
    lib = Library(folder)
    assert "%20" in (lib.dir / "resources").as_uri()
    names = ("pz_ref", "alpha_ref", "dalpha_ref", "gamma_ref", "dgamma_ref")
    with (
        NativeSlave(lib, start={"profile": 2, "table_file": "motion.csv"}) as n,
        NativeSlave(
            py_libs["MotionReference"], start={"profile": 2, "table_file": str(tmp_path / "motion.csv")}
        ) as p,
    ):
        assert n.statuses == [OK] * 4, n.errors()
        for _ in range(1200):
            assert n.step() == OK and p.step() == OK
            assert n.get(*names) == p.get(*names)
        assert n.get("gamma_ref") == [pytest.approx(0.1)]


def test_a_parameter_appended_to_the_table_is_refused_unless_at_its_start_value(tmp_path) -> None:
    """Tables grow at the end; an adapter written before a parameter existed refuses it with a clear error
    (instead of silently simulating without it) and runs unchanged while it keeps its start value."""
    from dataclasses import replace

    from fmu_support.variables import Variable, real

    table = RECIPES[0].load_table()
    grown = replace(
        table,
        variables=(
            *table.variables,
            real("extra_gain", "parameter", 0.0, "N/m", "A parameter the C core does not know"),
            Variable("extra_mode", "Integer", "parameter", 0, description="Another one"),
        ),
    )
    recipe = replace(RECIPES[0], table=grown)
    lib = Library(build_native_fmu(recipe, tmp_path))
    try:
        with NativeSlave(lib, start={"extra_gain": 2.5}) as s:
            assert s.statuses == [OK, OK, OK, ERROR]
            assert s.last()[1] == (
                "initialization of instance failed: extra_gain = 2.5 N/m is not supported by the native "
                "Platform4DOF yet: it runs with extra_gain = 0.0 only"
            )
        with NativeSlave(lib, start={"extra_mode": 1}) as s:
            assert "extra_mode = 1 is not supported" in s.errors()
        with NativeSlave(lib, start={"extra_gain": 0.0, "extra_mode": 0}) as s:
            assert s.statuses == [OK] * 4 and s.step() == OK
    finally:
        lib.close()
