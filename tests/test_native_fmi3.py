"""The native FMUs as FMI 3.0 (fmi3Functions.c over the same instance): interface, results equal to the FMI
2.0 build bit for bit, misuse refused with the FMI 2.0 flavour's messages (in FMI 3.0's words), FMU state,
a rebuild by ``fmpy compile``, a plain C host under valgrind, and what Ecos and libcosim make of them.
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
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from native_fmi3_helpers import LOGGER3, UNSUPPORTED, Library3, Slave3, as_fmi3, build_native_fmi3
from native_fmu_helpers import DISCARD, ERROR, OK, Library, NativeSlave, build_native
from native_helpers import SANITIZE
from test_reliability import CONTROLLER_INVALID, PLANT_INVALID, REFERENCE_INVALID

from cosim.native_build import RECIPES
from cosim.scenario import CONNECTIONS

ALL = tuple(r.name for r in RECIPES)
LOOP = ("MotionReference", "FuzzyDSCController", "Platform4DOF")
INSTANCES = {"reference": "MotionReference", "controller": "FuzzyDSCController", "plant": "Platform4DOF"}
HOST_SOURCE = Path(__file__).parent / "c_host" / "native_host3.c"
HEADERS = Path(fmpy.__file__).parent / "c-code"


SANITIZED = os.environ.get("FDSC_FMI3_SANITIZED") == "1"
"""Set by test_the_misuse_tests_pass_under_sanitizers: build the FMI 3.0 FMUs with ASan and UBSan."""


@pytest.fixture(scope="module")
def fmi3_dir(tmp_path_factory) -> Path:
    return build_native_fmi3(tmp_path_factory, SANITIZE if SANITIZED else ())


@pytest.fixture(scope="module")
def fmi2_dir(tmp_path_factory) -> Path:
    return build_native(tmp_path_factory)


@pytest.fixture(scope="module")
def libs(fmi3_dir):
    out = {name: Library3(fmi3_dir / f"{name}.fmu") for name in ALL}
    yield out
    for lib in out.values():
        lib.close()


@pytest.fixture(scope="module")
def libs2(fmi2_dir):
    out = {name: Library(fmi2_dir / f"{name}.fmu") for name in LOOP}
    yield out
    for lib in out.values():
        lib.close()


def _root(path: Path) -> tuple[ET.Element, list[str]]:
    with zipfile.ZipFile(path) as archive:
        return ET.fromstring(archive.read("modelDescription.xml")), archive.namelist()


# ---------------------------------------------------------------------------------------------- interface
@pytest.mark.parametrize("fmu", ALL)
def test_model_description_is_the_fmi2_one_in_fmi3_terms(fmi3_dir, fmi2_dir, fmu) -> None:
    three, members = _root(fmi3_dir / f"{fmu}.fmu")
    two, _ = _root(fmi2_dir / f"{fmu}.fmu")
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
    from cosim.native_build import CFLAGS, stage_sources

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


# ---------------------------------------------------------------------------------------------- results
def _simulate(path: Path, fmu: str) -> np.ndarray:
    options: dict = {"stop_time": 1.0, "step_size": 1e-3, "output_interval": 1e-3}
    if fmu == "Platform4DOF":
        from fmpy.util import read_csv

        from plant_fmu.reference_result import INPUT_FILE, START_VALUES

        options.update(input=read_csv(str(INPUT_FILE)), start_values=START_VALUES)
    elif fmu == "MotionReference":
        options.update(start_values={"pz_amplitude": 0.1, "pz_frequency": 2.0, "ramp_time": 0.1})
    elif fmu == "FuzzyDSCController":
        t = np.linspace(0.0, 1.0, 101)
        signal = np.array(
            list(zip(t, 0.5 + 0.01 * np.sin(7 * t), 0.07 * np.cos(7 * t))),
            dtype=[("time", float), ("l1", float), ("dl1", float)],
        )
        options.update(start_values={"use_fuzzy": False, "k1": 9.0}, input=signal)
    return simulate_fmu(str(path), **options)


@pytest.mark.parametrize("fmu", ALL)
def test_fmpy_simulates_fmi3_equal_to_fmi2_bit_for_bit(fmi3_dir, fmi2_dir, fmu) -> None:
    three = _simulate(fmi3_dir / f"{fmu}.fmu", fmu)
    two = _simulate(fmi2_dir / f"{fmu}.fmu", fmu)
    assert three.dtype.names == two.dtype.names and len(three) == len(two) == 1001
    for name in two.dtype.names:
        assert np.array_equal(three[name], two[name]), name
    moving = [n for n in two.dtype.names[1:] if two[n].dtype.kind == "f" and np.ptp(two[n]) > 0]
    assert moving or fmu == "MotionCueing", "some output moves"


def _loop(
    directory: Path, fmi_version: str, steps: int = 1500, dt: float = 1e-3, jacobi: bool = False
) -> np.ndarray:
    """The paper's loop stepped by hand with fmpy's FMU2Slave/FMU3Slave: Gauss-Seidel in the SSD's order, or
    Jacobi (every input from the values before the step). Rows: plant l1, l2, l3, gamma, dl1, controller F1,
    reference pz_ref at t = 0 and after every step."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    order = ("reference", "controller", "plant")
    slaves, vrs, unzipped = {}, {}, []
    for name in order:
        path = str(directory / f"{INSTANCES[name]}.fmu")
        md = read_model_description(path)
        folder = extract(path)
        unzipped.append(folder)
        vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
        if fmi_version == "3.0":
            s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=folder, modelIdentifier=INSTANCES[name])
            s.instantiate()
            s.enterInitializationMode(startTime=0.0)
        else:
            s = FMU2Slave(
                guid=md.guid, unzipDirectory=folder, modelIdentifier=INSTANCES[name], instanceName=name
            )
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        slaves[name] = s
    get = {n: (s.getFloat64 if fmi_version == "3.0" else s.getReal) for n, s in slaves.items()}
    put = {n: (s.setFloat64 if fmi_version == "3.0" else s.setReal) for n, s in slaves.items()}
    links = [(*a.split("."), *b.split(".")) for a, b in CONNECTIONS]

    def transfer(target: str | None) -> None:
        for a, va, b, vb in links:
            if target is None or b == target:
                put[b]([vrs[b][vb]], get[a]([vrs[a][va]]))

    transfer(None)
    for s in slaves.values():
        s.exitInitializationMode()
    record = [("plant", v) for v in ("l1", "l2", "l3", "gamma", "dl1")] + [
        ("controller", "F1"),
        ("reference", "pz_ref"),
    ]
    rows = []
    try:
        for k in range(steps + 1):
            rows.append([get[n]([vrs[n][v]])[0] for n, v in record])
            if k == steps:
                break
            if jacobi:
                transfer(None)
            for name in order:
                if not jacobi:
                    transfer(name)
                slaves[name].doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
    finally:
        for s in slaves.values():
            s.terminate()
            s.freeInstance()
        for folder in unzipped:
            shutil.rmtree(folder, ignore_errors=True)
    return np.array(rows)


def test_closed_loop_in_fmi3_equals_the_fmi2_loop_bit_for_bit(fmi3_dir, fmi2_dir) -> None:
    three, two = _loop(fmi3_dir, "3.0"), _loop(fmi2_dir, "2.0")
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


# ---------------------------------------------------------------------------------------------- fmpy compile
@pytest.mark.slow
@pytest.mark.outside_tool
def test_fmpy_compile_rebuilds_the_same_trajectories_from_the_sources(fmi3_dir, tmp_path) -> None:
    """Strip binaries/, rebuild with fmpy.build (CMake, buildDescription.xml), simulate: bit-identical.

    fmpy's CMake build ignores the build description's ``Library name="m"``: the rebuilt library does not
    link libm (a Python host has it loaded; a bare C host that does not link libm cannot load it).
    """
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not on PATH (fmpy compile needs it)")
    script = "import sys; from fmpy.build import build_platform_binary as b; [b(p) for p in sys.argv[1:]]"
    folders = []
    for fmu in ALL:
        folder = tmp_path / fmu
        with zipfile.ZipFile(fmi3_dir / f"{fmu}.fmu") as archive:
            archive.extractall(folder, [m for m in archive.namelist() if not m.startswith("binaries/")])
        folders.append(str(folder))
    done = subprocess.run(
        [sys.executable, "-c", script, *folders], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    for fmu, folder in zip(ALL, folders):
        binary = Path(folder) / "binaries" / "x86_64-linux" / f"{fmu}.so"
        assert binary.is_file()
        if shutil.which("readelf"):
            dynamic = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True).stdout
            assert "libm.so" not in dynamic  # fmpy 0.3.32 does not link the build description's libraries
        rebuilt, built = _simulate(Path(folder), fmu), _simulate(fmi3_dir / f"{fmu}.fmu", fmu)
        assert all(np.array_equal(rebuilt[n], built[n]) for n in built.dtype.names), fmu


# ---------------------------------------------------------------------------------------------- C host
@pytest.fixture(scope="module")
def host3(tmp_path_factory) -> Path:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no system C compiler: 'cc' is not on PATH")
    binary = tmp_path_factory.mktemp("native_host3") / "native_host3"
    command = [compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", f"-I{HEADERS}", str(HOST_SOURCE)]
    subprocess.run([*command, "-o", str(binary), "-ldl"], check=True, capture_output=True, text=True)
    return binary


def _plan(path: Path, libs: dict, steps: int, dt: float = 1e-3) -> tuple[Path, list[tuple[str, str]]]:
    order = ("reference", "controller", "plant")
    lines = [
        f"fmu {libs[INSTANCES[n]].path} {libs[INSTANCES[n]].dir / 'resources'}/ {libs[INSTANCES[n]].token} {n}"
        for n in order
    ]
    for source, target in CONNECTIONS:
        (a, va), (b, vb) = source.split("."), target.split(".")
        lines.append(
            f"connect {order.index(a)} {libs[INSTANCES[a]].vars[va].valueReference} "
            f"{order.index(b)} {libs[INSTANCES[b]].vars[vb].valueReference}"
        )
    record = [
        ("plant", "l1"),
        ("plant", "l2"),
        ("plant", "gamma"),
        ("controller", "F1"),
        ("reference", "pz_ref"),
    ]
    lines += [f"record {order.index(n)} {libs[INSTANCES[n]].vars[v].valueReference}" for n, v in record]
    lines.append(f"run {steps} {dt!r}")
    path.write_text("\n".join(lines) + "\n")
    return path, record


@pytest.mark.outside_tool
def test_plain_c_host_runs_the_fmi3_loop_as_fmpy_does(host3, libs, fmi3_dir, tmp_path) -> None:
    steps = 1500
    plan, record = _plan(tmp_path / "plan.txt", libs, steps)
    done = subprocess.run([str(host3), str(plan)], capture_output=True, text=True, timeout=120, env={})
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.strip().splitlines()
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    assert rows.shape == (steps + 1, 1 + len(record))
    fmpy_loop = _loop(fmi3_dir, "3.0", steps)
    assert np.array_equal(rows[:, [1, 2]], fmpy_loop[:, [0, 1]]) and np.array_equal(
        rows[:, 4], fmpy_loop[:, 5]
    )


@pytest.mark.outside_tool
def test_c_host_is_clean_under_valgrind_memcheck(host3, libs, tmp_path) -> None:
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not on PATH")
    plan, _ = _plan(tmp_path / "plan.txt", libs, 200)
    options = [
        "--error-exitcode=99",
        "--leak-check=full",
        "--errors-for-leak-kinds=definite,indirect,possible",
    ]
    done = subprocess.run(
        [valgrind, "--tool=memcheck", *options, "--track-origins=yes", str(host3), str(plan)],
        capture_output=True,
        text=True,
        timeout=600,
        env={"PATH": os.environ.get("PATH", "/usr/bin:/bin")},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in done.stderr
    assert "definitely lost: 0" in done.stderr or "All heap blocks were freed" in done.stderr


# ---------------------------------------------------------------------------------------------- Ecos, libcosim
def _ecos(directory: Path, steps: int, step: float) -> np.ndarray:
    """The paper's loop as an Ecos simulation structure (Jacobi), the plant's legs after every step."""
    from ecospy import EcosSimulation
    from ecospy.EcosSimulationStructure import EcosSimulationStructure

    from cosim.scenario import COMPONENTS

    structure = EcosSimulationStructure()
    for instance, stem in COMPONENTS:
        structure.add_model(instance, str(directory / f"{stem}.fmu"))
    for source, target in CONNECTIONS:
        structure.make_real_connection(source.replace(".", "::"), target.replace(".", "::"))
    sim = EcosSimulation(structure=structure, step_size=step)
    try:
        sim.init()
        rows = np.empty((steps, 4))
        for k in range(steps):
            sim.step(1)
            rows[k] = [sim.get_real(f"plant::{v}") for v in ("l1", "l2", "l3", "gamma")]
        sim.terminate()
    finally:
        sim.free()
    return rows


@pytest.mark.outside_tool
def test_ecos_runs_the_fmi3_loop_as_the_fmi2_one(fmi3_dir, fmi2_dir) -> None:
    """Ecos (fmi4c) loads the FMI 3.0 FMUs; its Jacobi loop equals its FMI 2.0 run bit for bit and our
    master's ``--coupling jacobi`` to 1e-12 m. (fmi4c prints 'Function "fmi3GetVersion" is not provided by
    this FMU.' while loading each FMU, from its placeholder table: the FMU exports fmi3GetVersion.)"""
    try:
        import ecospy  # noqa: F401
    except ImportError as exc:
        pytest.skip(f"ecospy is not installed ({exc}): pip install ecospy")
    except OSError as exc:  # libecosc.so needs Debian's libtbb12
        pytest.skip(f"ecospy's library cannot be loaded ({exc}): apt-get install libtbb12")
    from cosim.master import simulate
    from cosim.scenario import paper_system

    step, stop = 1e-3, 2.0
    n = int(round(stop / step))
    three, two = _ecos(fmi3_dir, n, step), _ecos(fmi2_dir, n, step)
    assert np.array_equal(three, two)
    ours = simulate(paper_system(fmi2_dir), stop_time=stop, step=step, coupling="jacobi")
    jacobi = np.column_stack([ours[f"plant.{v}"] for v in ("l1", "l2", "l3", "gamma")])[1:]
    worst = float(np.max(np.abs(three - jacobi)))
    print(
        f"Ecos on the FMI 3.0 FMUs vs fdsc jacobi (FMI 2.0 native), {stop} s: max |legs diff| = {worst:.3g}"
    )
    assert worst <= 1e-12 and np.ptp(three[:, 0]) > 1e-3


@pytest.mark.outside_tool
def test_libcosim_refuses_fmi3(fmi3_dir) -> None:
    """libcosim 0.11 (libcosimpy 0.0.6) is FMI 1/2 only: the slave is not created (a NULL slave, which
    CosimExecution.add_local_slave would dereference: the process crashes), with this last error."""
    pytest.importorskip("libcosimpy")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    path = fmi3_dir / "Platform4DOF.fmu"
    slave = CosimLocalSlave(fmu_path=str(path), instance_name="plant")
    assert not bool(slave._CosimLocalSlave__ptr)  # type: ignore[attr-defined]
    assert get_last_error_message() == f"Unsupported feature: Unsupported FMI version for FMU '{path}'"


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
