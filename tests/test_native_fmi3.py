"""The native FMUs as FMI 3.0 (fmi3Functions.c over the same instance): interface, results equal to the FMI
2.0 build bit for bit, misuse refused with the FMI 2.0 flavour's messages (in FMI 3.0's words), FMU state,
and the same tests under sanitizers. Other hosts (fmpy compile, a C host, valgrind, Ecos, libcosim):
test_native_fmi3_hosts.py.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from native_fmi3_helpers import (
    LOGGER3,
    UNSUPPORTED,
    Library3,
    Slave3,
    as_fmi3,
    build_native_fmi3,
    fmpy_loop,
    simulate_for_comparison,
)
from native_fmu_helpers import (
    DISCARD,
    ERROR,
    OK,
    Library,
    NativeSlave,
    build_native,
    description_root,
    libraries,
)
from native_helpers import SANITIZE
from test_reliability import CONTROLLER_INVALID, PLANT_INVALID, REFERENCE_INVALID

from fmu_export.recipes import RECIPES

ALL = tuple(r.name for r in RECIPES)
LOOP = ("MotionReference", "FuzzyDSCController", "Platform4DOF")
HEADERS = Path(fmpy.__file__).parent / "c-code"


SANITIZED = os.environ.get("FDSC_FMI3_SANITIZED") == "1"
"""Set by test_the_misuse_tests_pass_under_sanitizers: build the FMI 3.0 FMUs with ASan and UBSan."""


@pytest.fixture(scope="module")
def fmi3_dir(tmp_path_factory) -> Path:
    return build_native_fmi3(SANITIZE if SANITIZED else ())


@pytest.fixture(scope="module")
def fmi2_dir(tmp_path_factory) -> Path:
    return build_native()


@pytest.fixture(scope="module")
def libs(fmi3_dir):
    yield from libraries(Library3, fmi3_dir, ALL)


@pytest.fixture(scope="module")
def libs2(fmi2_dir):
    yield from libraries(Library, fmi2_dir, LOOP)


# ---------------------------------------------------------------------------------------------- interface
@pytest.mark.parametrize("fmu", ALL)
def test_model_description_is_the_fmi2_one_in_fmi3_terms(fmi3_dir, fmi2_dir, fmu) -> None:
    three, members = description_root(fmi3_dir / f"{fmu}.fmu")
    two, _ = description_root(fmi2_dir / f"{fmu}.fmu")
    skip = {"guid", "instantiationToken", "fmiVersion"}
    assert {k: v for k, v in three.attrib.items() if k not in skip} == {
        k: v for k, v in two.attrib.items() if k not in skip
    }
    assert three.get("fmiVersion") == "3.0" and three.get("instantiationToken") != two.get("guid")
    assert ET.tostring(three.find("DefaultExperiment")) == ET.tostring(two.find("DefaultExperiment"))
    units3 = {u.get("name"): [b.attrib for b in u] for u in three.find("UnitDefinitions")}
    units2 = {u.get("name"): [b.attrib for b in u] for u in two.find("UnitDefinitions")}
    assert {k: v for k, v in units3.items() if k in units2} == units2 and set(units3) - set(units2) <= {"s"}
    names = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    variables2 = []
    for v in two.find("ModelVariables"):
        typed = v[0]
        attributes = {**v.attrib, **{k: val for k, val in typed.attrib.items()}}
        if typed.tag == "String":
            attributes.pop("start")
        variables2.append((names[typed.tag], attributes))
    time, *variables3 = list(three.find("ModelVariables"))
    assert time.tag == "Float64" and time.get("causality") == "independent" and time.get("name") == "time"
    assert int(time.get("valueReference")) == len(variables3)  # after the table's: no collision
    assert [(v.tag, v.attrib) for v in variables3] == variables2
    strings = [(v.find("Start").get("value"), v.get("name")) for v in variables3 if v.tag == "String"]
    assert strings == [
        (v[0].get("start"), v.get("name")) for v in two.find("ModelVariables") if v[0].tag == "String"
    ]
    index2 = {str(k + 1): v.get("valueReference") for k, v in enumerate(two.find("ModelVariables"))}
    outputs2 = [
        (index2[u.get("index")], " ".join(index2[d] for d in u.get("dependencies").split()))
        for u in two.find("ModelStructure/Outputs")
    ]
    outputs3 = [(u.get("valueReference"), u.get("dependencies")) for u in three.find("ModelStructure")]
    assert outputs3 == outputs2 and all(u.tag == "Output" for u in three.find("ModelStructure"))
    cs = three.find("CoSimulation").attrib
    assert cs["modelIdentifier"] == fmu and cs["canGetAndSetFMUState"] == cs["canSerializeFMUState"] == "true"
    assert cs["canHandleVariableCommunicationStepSize"] == "true" and cs["hasEventMode"] == "false"
    categories = [c.get("name") for c in three.find("LogCategories")]
    assert categories == [c.get("name") for c in two.find("LogCategories")]
    assert f"binaries/x86_64-linux/{fmu}.so" in members and "sources/buildDescription.xml" in members
    build = read_model_description(str(fmi3_dir / f"{fmu}.fmu")).buildConfigurations[0]
    files = build.sourceFileSets[0].sourceFiles
    assert "fmi3Functions.c" in files and "fmi2Functions.c" not in files
    assert sorted(files) == sorted(m[len("sources/") :] for m in members if m.endswith(".c"))
    assert {"sources/fmi3Functions.h", "sources/fmi3FunctionTypes.h", "sources/fmi3PlatformTypes.h"} <= set(
        members
    )


@pytest.mark.parametrize("fmu", ALL)
def test_validates_without_problems(fmi3_dir, fmu, capsys) -> None:
    assert validate_fmu(str(fmi3_dir / f"{fmu}.fmu")) == []
    fmpy.dump(str(fmi3_dir / f"{fmu}.fmu"))
    assert "FMI Version        3.0" in capsys.readouterr().out


@pytest.mark.parametrize("fmu", LOOP)
def test_binary_exports_only_fmi3_and_needs_only_libc_and_libm(libs, fmu) -> None:
    for tool in ("nm", "readelf", "objdump"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} (binutils) is not on PATH")
    path = str(libs[fmu].path)
    symbols = subprocess.run(["nm", "-D", "--defined-only", path], capture_output=True, text=True, check=True)
    names = [line.split()[-1] for line in symbols.stdout.splitlines() if line.strip()]
    declared = [
        line.split()[-1].rstrip(";")
        for line in (HEADERS / "fmi3Functions.h").read_text().splitlines()
        if line.startswith("FMI3_Export")
    ]
    assert len(declared) == 75 and sorted(names) == sorted(declared)  # every function, nothing else
    dynamic = subprocess.run(["readelf", "-d", path], capture_output=True, text=True, check=True).stdout
    needed = sorted(line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "(NEEDED)" in line)
    assert needed == ["libc.so.6", "libm.so.6"]
    assert libs[fmu].functions["fmi3GetVersion"]() == b"3.0"
    table = subprocess.run(["objdump", "-t", path], capture_output=True, text=True, check=True).stdout
    writable = {
        line.split()[-1]
        for line in table.splitlines()
        if len(line.split()) >= 6
        and "O" in line.split()[1:3]
        and any(f in (".data", ".bss") for f in line.split())
    }
    assert writable <= {"completed.0", "__dso_handle", "__TMC_END__"}


def test_the_fmi3_layer_compiles_without_warnings(tmp_path) -> None:
    """fmi3Functions.c and the layer as configured for FMI 3.0 (the models are compiled by the FMI 2.0 test)."""
    from fmu_export.native_build import CFLAGS, stage_sources

    stage_sources(RECIPES[2], tmp_path, "3.0")
    flags = ("-Werror", "-Wshadow", "-Wconversion", "-Wstrict-prototypes", "-Wmissing-prototypes")
    for source in ("fmi3Functions.c", "fdsc_instance.c"):
        command = [
            "gcc",
            *CFLAGS,
            *flags,
            f"-I{tmp_path}",
            "-c",
            str(tmp_path / source),
            "-o",
            str(tmp_path / "x.o"),
        ]
        done = subprocess.run(command, capture_output=True, text=True)
        assert done.returncode == 0 and not done.stderr, done.stderr


@pytest.mark.parametrize("fmu", ALL)
def test_fmpy_simulates_fmi3_equal_to_fmi2_bit_for_bit(fmi3_dir, fmi2_dir, fmu) -> None:
    three = simulate_for_comparison(fmi3_dir / f"{fmu}.fmu", fmu)
    two = simulate_for_comparison(fmi2_dir / f"{fmu}.fmu", fmu)
    assert three.dtype.names == two.dtype.names and len(three) == len(two) == 1001
    for name in two.dtype.names:
        assert np.array_equal(three[name], two[name]), name
    moving = [n for n in two.dtype.names[1:] if two[n].dtype.kind == "f" and np.ptp(two[n]) > 0]
    assert moving or fmu == "MotionCueing", "some output moves"


def test_closed_loop_in_fmi3_equals_the_fmi2_loop_bit_for_bit(fmi3_dir, fmi2_dir) -> None:
    three, two = fmpy_loop(fmi3_dir, "3.0"), fmpy_loop(fmi2_dir, "2.0")
    assert three.shape == two.shape == (1501, 7)
    assert np.array_equal(three, two)
    assert np.ptp(three[:, 0]) > 1e-3 and np.max(np.abs(three[:, 0] - 0.5)) < 0.1


# ---------------------------------------------------------------------------------------------- misuse
def _sequence(s, fmi2: bool) -> list[int]:
    """test_native_fmus' misuse of the call sequence, without FMI 2.0's fmi2SetupExperiment calls."""
    real = {v.type for v in s.lib.md.modelVariables} & {"Real", "Float64"}
    output = next(v for v in s.lib.md.modelVariables if v.causality == "output" and v.type in real)
    fixed = next(v for v in s.lib.md.modelVariables if v.causality == "parameter" and v.type in real)
    real_input = next((v for v in s.lib.md.modelVariables if v.causality == "input"), None)
    statuses = [s.step()]
    if fmi2:
        statuses.append(s.setup())
    statuses += [s.enter(), s.step(), s.enter(), s.exit(), s.exit(), s.step(-1e-3), s.step(math.nan)]
    statuses += [s.step(0.0), s.step(at=1.0), s.step(at=math.inf), s.step()]
    statuses += [
        s.set_vr("Real", [output.valueReference], [1.0]),
        s.set_vr("Real", [fixed.valueReference], [1.0]),
    ]
    statuses += [s.set_vr("Real", [9999], [1.0]), s.set_vr("Integer", [output.valueReference], [1])]
    statuses.append(s.get_vr("Integer", [output.valueReference])[0])
    if real_input is not None:
        statuses += [s.set_vr("Real", [real_input.valueReference], [math.inf]), s.step()]
        statuses += [s.set_vr("Real", [real_input.valueReference], [float(real_input.start or 0.0)])]
    terminate = "fmi2Terminate" if fmi2 else "fmi3Terminate"
    statuses += [s.step(), s.call(terminate), s.step(), s.set_vr("Real", [fixed.valueReference], [2.0])]
    return statuses


@pytest.mark.parametrize("fmu", LOOP)
def test_call_sequence_misuse_gives_the_fmi2_errors_and_messages(libs, libs2, fmu) -> None:
    with Slave3(libs[fmu], initialize=False) as three, NativeSlave(libs2[fmu], initialize=False) as two:
        statuses3, statuses2 = _sequence(three, False), _sequence(two, True)
        assert statuses3 == [statuses2[0], *statuses2[2:]]
        assert [(s, m) for s, m in three.messages] == [(s, as_fmi3(m)) for s, m in two.messages]
    assert ERROR in statuses3 and statuses3.count(ERROR) >= 15
    text = " | ".join(m for _, m in three.messages)
    for words in (
        "fmi3DoStep is not allowed in instantiated",
        "fmi3EnterInitializationMode is not allowed in initialization mode",
        "fmi3ExitInitializationMode is not allowed in step mode",
        "is a fixed parameter and cannot be set in step mode",
        f"value reference 9999 is not a Float64 variable of {fmu}",
        "is not a Int32 variable of",
        "after fmi3Terminate",
    ):
        assert words in text, words


@pytest.mark.parametrize(
    "fmu,name,value,message",
    [("Platform4DOF", *c) for c in PLANT_INVALID[:4]]
    + [("FuzzyDSCController", *c) for c in CONTROLLER_INVALID[:4]]
    + [("MotionReference", *c) for c in REFERENCE_INVALID],
)
def test_invalid_parameters_fail_initialization_as_in_fmi2(libs, libs2, fmu, name, value, message) -> None:
    with Slave3(libs[fmu], start={name: value}) as three, NativeSlave(libs2[fmu], start={name: value}) as two:
        assert three.statuses == [OK, OK, ERROR] and two.statuses == [OK, OK, OK, ERROR]
        assert three.step() == ERROR and two.step() == ERROR
        assert message in three.errors()
        assert [(s, m) for s, m in three.messages] == [(s, as_fmi3(m)) for s, m in two.messages]


def test_non_finite_inputs_and_start_time_are_refused_as_in_fmi2(libs, libs2) -> None:
    with Slave3(libs["Platform4DOF"]) as three, NativeSlave(libs2["Platform4DOF"]) as two:
        for s in (three, two):
            s.statuses = [s.step(), s.set(F2=math.nan), s.step(), s.set(F2=-math.inf, F1=1e300), s.step()]
            s.statuses += [s.set(F2=0.5), s.step()]
        assert three.statuses == two.statuses == [OK, ERROR, DISCARD, ERROR, DISCARD, OK, OK]
        assert three.messages == [(s, as_fmi3(m)) for s, m in two.messages]
        assert three.messages[0] == (ERROR, "F2 = nan N refused: the value must be finite")
        assert three.last_successful_time == pytest.approx(2e-3)
        variables = libs["Platform4DOF"].md.modelVariables
        outputs = [v.valueReference for v in variables if v.causality == "output" and v.type == "Float64"]
        assert three.reals(outputs) == two.reals(outputs)
    with (
        Slave3(libs["Platform4DOF"], initialize=False) as three,
        NativeSlave(libs2["Platform4DOF"], initialize=False) as two,
    ):
        assert three.enter(math.nan) == ERROR and two.setup(math.nan) == ERROR
        assert three.exit() == ERROR and two.exit() == ERROR
        assert three.messages == [(s, as_fmi3(m)) for s, m in two.messages]
        assert three.messages[0][1] == "startTime must be finite, got nan"


def test_instantiation_refuses_a_wrong_token_event_mode_and_other_interfaces(libs, libs2) -> None:
    lib = libs["Platform4DOF"]
    zero = "{00000000-0000-0000-0000-000000000000}"
    three, two = (
        Slave3(lib, token=zero, initialize=False),
        NativeSlave(libs2["Platform4DOF"], guid=zero, initialize=False),
    )
    assert not three.c and not two.c
    expected = as_fmi3(two.messages[0][1]).replace(libs2["Platform4DOF"].md.guid, lib.token)
    assert three.messages == [(ERROR, expected)]
    assert expected.startswith(f"fmi3InstantiateCoSimulation: instantiationToken {zero} does not match")
    events = Slave3(lib, initialize=False, event_mode=True)
    assert not events.c and "has no event mode" in events.last()[1]
    f, logger = lib.functions, events._logger
    token, resources = lib.token.encode(), str(lib.dir / "resources").encode()
    assert not f["fmi3InstantiateModelExchange"](b"me", token, resources, False, True, None, logger)
    assert not f["fmi3InstantiateScheduledExecution"](
        b"se", token, resources, False, True, None, logger, None, None, None
    )
    assert "is a co-simulation FMU" in events.messages[-1][1] and len(events.messages) == 3
    required = (ctypes.c_uint * 1)(0)
    assert not f["fmi3InstantiateCoSimulation"](
        b"x", token, resources, False, True, False, False, required, 1, None, logger, None
    )
    assert "provides no intermediate updates" in events.last()[1]
    assert not f["fmi3InstantiateCoSimulation"](
        b"x", None, None, False, False, False, False, None, 0, None, LOGGER3(), None
    )
    quiet = f["fmi3InstantiateCoSimulation"](
        b"quiet", token, resources, False, True, False, False, None, 0, None, LOGGER3(), None
    )
    assert quiet and f["fmi3ExitInitializationMode"](quiet) == ERROR  # no logger: refused, nothing logged
    f["fmi3FreeInstance"](quiet)


def test_unsupported_functions_and_arrays_answer_error_with_a_message(libs) -> None:
    with Slave3(libs["FuzzyDSCController"]) as s:
        for name in UNSUPPORTED:
            assert s.call(name) == ERROR and f"{name} is not supported by FuzzyDSCController" in s.last()[1]
        vr = (ctypes.c_uint * 2)(s.vr("F1"), s.vr("F2"))
        values = (ctypes.c_double * 2)()
        assert s.call("fmi3GetFloat64", vr, 2, values, 1) == ERROR
        assert "nValues = 1 but nValueReferences = 2" in s.last()[1]
        for name, n in (("fmi3GetFloat32", 1), ("fmi3SetUInt64", 1), ("fmi3GetClock", 1)):
            function = getattr(s.lib.dll, name)
            function.restype = ctypes.c_int
            assert function(ctypes.c_void_p(s.c), vr, ctypes.c_size_t(n), values, ctypes.c_size_t(n)) == ERROR
            assert f"{name}: FuzzyDSCController has no" in s.last()[1]
            assert function(ctypes.c_void_p(s.c), vr, ctypes.c_size_t(0), values, ctypes.c_size_t(0)) == OK
        derivative = s.lib.dll.fmi3GetDirectionalDerivative
        derivative.restype = ctypes.c_int
        nothing = (None, ctypes.c_size_t(0)) * 4
        assert derivative(ctypes.c_void_p(s.c), *nothing) == ERROR
        assert "fmi3GetDirectionalDerivative is not supported" in s.last()[1]
        categories = (ctypes.c_char_p * 2)(b"logStatusError", b"nonsense")
        assert s.call("fmi3SetDebugLogging", True, 2, categories) == ERROR
        assert s.last()[1] == "fmi3SetDebugLogging: unknown log category nonsense"
        assert s.call("fmi3SetDebugLogging", False, 0, None) == OK
        time = len(s.lib.md.modelVariables) - 1
        assert s.step() == OK and s.step() == OK
        assert s.get_vr("Real", [s.vr("F1"), time, s.vr("F2")])[1][1] == s.t == 2e-3
        assert (
            s.set_vr("Real", [time], [1.0]) == ERROR
            and f"value reference {time} is not a Float64" in s.last()[1]
        )


def test_int32_boolean_and_string_values_round_trip_as_in_fmi2(libs, libs2) -> None:
    with Slave3(libs["FuzzyDSCController"], initialize=False) as three:
        use_fuzzy = three.vr("use_fuzzy")
        assert three.get_vr("Boolean", [use_fuzzy] * 70) == (OK, [True] * 70)  # more than one chunk of 64
        assert three.set_vr("Boolean", [use_fuzzy], [False]) == OK and three.get("use_fuzzy") == [False]
        assert three.set_vr("Boolean", [use_fuzzy] * 3, [True, False, True]) == OK and three.get(
            "use_fuzzy"
        ) == [True]
        refs = (ctypes.c_uint * 1)(use_fuzzy)
        assert three.call("fmi3GetBoolean", refs, 1, None, 1) == ERROR
        assert three.last()[1] == "fmi3GetBoolean: the value reference or value array is NULL"
        assert three.call("fmi3SetBoolean", None, 1, None, 1) == ERROR
        assert three.last()[1] == "fmi3SetBoolean: the value reference or value array is NULL"
        assert three.set_vr("Boolean", [three.vr("F1")], [True]) == ERROR
        expected = f"value reference {three.vr('F1')} is not a Boolean variable of FuzzyDSCController"
        assert three.last()[1] == expected
    with (
        Slave3(libs["MotionReference"], initialize=False) as three,
        NativeSlave(libs2["MotionReference"], initialize=False) as two,
    ):
        for s in (three, two):
            s.statuses = [
                s.set(profile=1, table_file="x.csv"),
                s.set_vr("String", [s.vr("table_file")], [None]),
            ]
            s.values = s.get("profile", "table_file")
            s.statuses += s.initialize() + [s.set(profile=2), s.set(table_file="y.csv")]
        assert (
            three.statuses == [OK, ERROR, OK, OK, ERROR, ERROR]
            and three.statuses == two.statuses[:2] + two.statuses[3:]
        )
        assert three.values == two.values == [1, "x.csv"]
        assert three.messages == [(s, as_fmi3(m)) for s, m in two.messages]


def test_a_bare_table_file_name_is_found_in_the_resource_path(fmi3_dir, tmp_path) -> None:
    """FMI 3.0's resourcePath is a plain path (a space and a literal %20 stay as they are)."""
    folder = tmp_path / "with space %20"
    with zipfile.ZipFile(fmi3_dir / "MotionReference.fmu") as archive:
        archive.extractall(folder)
    (folder / "resources").mkdir()
    rows = "time,pz,alpha,beta,gamma\n0,0,0,0,0\n0.5,0.01,0.02,0,0\n1,0,0,0,0.1\n"
    (folder / "resources" / "motion.csv").write_text(rows)
    lib = Library3(folder)
    names = ("pz_ref", "alpha_ref", "gamma_ref", "dgamma_ref")
    try:
        with (
            Slave3(lib, start={"profile": 2, "table_file": "motion.csv"}) as bare,
            Slave3(lib, start={"profile": 2, "table_file": str(folder / "resources" / "motion.csv")}) as full,
        ):
            assert bare.statuses == full.statuses == [OK, OK, OK], bare.errors()
            for _ in range(1200):
                assert bare.step() == OK and full.step() == OK
                assert bare.get(*names) == full.get(*names)
            assert bare.get("gamma_ref") == [pytest.approx(0.1)]
    finally:
        lib.close()


# ---------------------------------------------------------------------------------------------- state
def _drive(s, steps: int) -> list[list[float]]:
    rows = []
    outputs = [
        v.valueReference
        for v in s.lib.md.modelVariables
        if v.causality == "output" and v.type in ("Real", "Float64")
    ]
    for _ in range(steps):
        if s.lib.md.modelName == "Platform4DOF":
            s.set(F1=880.0 + 300 * math.sin(5 * s.t), F2=880.0, F3=870.0, tau_gamma=2.0 * math.sin(3 * s.t))
        elif s.lib.md.modelName == "FuzzyDSCController":
            s.set(l1=0.5 + 0.01 * math.sin(7 * s.t), dl1=0.07 * math.cos(7 * s.t), pz_ref=0.01 * s.t)
        assert s.step() == OK
        rows.append(s.reals(outputs))
    return rows


@pytest.mark.parametrize("fmu", LOOP)
def test_state_get_set_and_serialization_continue_bit_for_bit(libs, libs2, fmu) -> None:
    start = (
        {"pz_amplitude": 0.3}
        if fmu == "MotionReference"
        else {"weight_amplitude": 45.0}
        if fmu == "Platform4DOF"
        else {}
    )
    with Slave3(libs[fmu], start=start) as s, NativeSlave(libs2[fmu], start=start) as twin:
        assert _drive(s, 400) == _drive(twin, 400)
        state = s.get_state()
        blob, t = s.serialize(state), s.t
        first = _drive(s, 300)
        assert first == _drive(twin, 300)  # the FMI 2.0 build continues the same way
        assert s.set_state(state) == OK
        s.t = t
        assert _drive(s, 300) == first
        assert s.free_state(state) == OK
    with Slave3(libs[fmu], name="other", initialize=False) as s:
        status, restored = s.deserialize(blob)
        assert status == OK and s.set_state(restored) == OK
        s.t = t
        assert _drive(s, 300) == first
        assert s.serialize(restored) == blob and s.free_state(restored) == OK


def test_damaged_or_foreign_states_are_refused_as_in_fmi2(libs, libs2) -> None:
    with (
        Slave3(libs["Platform4DOF"]) as plant,
        Slave3(libs["FuzzyDSCController"]) as controller,
        NativeSlave(libs2["Platform4DOF"]) as plant2,
        NativeSlave(libs2["FuzzyDSCController"]) as controller2,
    ):
        for p, c in ((plant, controller), (plant2, controller2)):
            blob = p.serialize(p.get_state())
            damaged = bytearray(blob)
            damaged[len(blob) // 2] ^= 0x40
            p.statuses = [
                c.deserialize(blob)[0],
                p.deserialize(bytes(damaged))[0],
                p.deserialize(blob[:-1])[0],
            ]
            p.statuses += [p.deserialize(b"not a state")[0], p.set_state(ctypes.c_void_p(None))]
            foreign = c.get_state()
            p.statuses += [p.set_state(foreign), p.step()]
            c.free_state(foreign)
        assert plant.statuses == plant2.statuses == [ERROR] * 6 + [OK]
        assert plant.messages == [(s, as_fmi3(m)) for s, m in plant2.messages]
        assert controller.messages == [(s, as_fmi3(m)) for s, m in controller2.messages]
        assert controller.last()[1] == "fmi3DeserializeFMUState: the state does not belong to this FMU"
        two_blob = plant2.serialize(plant2.get_state())  # an FMI 2.0 build's state is another FMU's
        assert plant.deserialize(two_blob)[0] == ERROR and "does not belong to this FMU" in plant.last()[1]


@pytest.mark.slow
@pytest.mark.outside_tool
def test_the_misuse_and_state_tests_pass_under_sanitizers() -> None:
    """This file's misuse, value and state tests again on FMI 3.0 FMUs built with AddressSanitizer and
    UndefinedBehaviorSanitizer (libasan preloaded into a child pytest; any report aborts it)."""
    if SANITIZED:
        pytest.skip("already the sanitized run")
    runtime = subprocess.run(
        ["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True
    ).stdout.strip()
    if not os.path.isabs(runtime) or not os.path.exists(runtime):
        pytest.skip(f"gcc has no AddressSanitizer runtime ({runtime!r})")
    env = {
        **os.environ,
        "FDSC_FMI3_SANITIZED": "1",
        "LD_PRELOAD": runtime,
        "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1",
        "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1",
    }
    selection = "misuse or invalid or non_finite or instantiation or unsupported or round_trip or state"
    selection += " or sanitizers_are_compiled_in"
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", __file__, "-k", selection]
    done = subprocess.run(
        [*command, "-m", "not slow and not outside_tool"],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    report = done.stdout[-4000:] + done.stderr[-4000:]
    assert done.returncode == 0, report
    assert "AddressSanitizer" not in report and "runtime error:" not in report, report
    passed = re.search(r"(\d+) passed", done.stdout)
    assert passed and int(passed.group(1)) >= 20 and " failed" not in done.stdout, report
    print(f"sanitized FMI 3.0 FMUs: {passed.group(0)}")


def test_the_sanitizers_are_compiled_in(libs) -> None:
    """Only in the sanitized run (the child of the test above): its FMUs carry ASan and UBSan."""
    if not SANITIZED:
        pytest.skip("only in the sanitized run")
    binary = libs["Platform4DOF"].path.read_bytes()
    assert b"__asan_report" in binary and b"__ubsan_handle" in binary
