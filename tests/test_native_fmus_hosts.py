"""The native FMUs in hosts: our master on both SSPs, both flavours in one process, OSP libcosim, Ecos, a
plain C host with an empty environment (and under valgrind), every recipe's FMU alone in a C host under
valgrind, and a rebuild from sources/ by ``fmpy compile``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from native_fmu_helpers import (
    FMUS,
    OK,
    PITCH_FAILURE,
    Library,
    NativeSlave,
    ecos_leg_rows,
    ecos_simulation,
    run_each_ssp,
)

from cosim.master import MasterError, System, simulate
from cosim.ssp import load_ssp
from fdsc_apps.scenario import COMPONENTS, CONNECTIONS, paper_system
from fmu_export.build import build_ssp
from fmu_export.recipes import FMU_NAMES

HOST_SOURCE = Path(__file__).parent / "c_host" / "native_host.c"
HEADERS = Path(fmpy.__file__).parent / "c-code"
ORDER = ("reference", "controller", "plant")
FILES = {"reference": "MotionReference", "controller": "FuzzyDSCController", "plant": "Platform4DOF"}
RECORD = (
    "plant.l1",
    "plant.l2",
    "plant.l3",
    "plant.gamma",
    "controller.F1",
    "controller.tau_gamma",
    "reference.pz_ref",
)


@pytest.fixture(scope="module")
def ssps(fmu_dir, native_dir, tmp_path_factory) -> dict[str, Path]:
    dest = tmp_path_factory.mktemp("ssps")
    return {
        "python": build_ssp(dest / "FuzzyDSCPlatform.ssp", fmu_dir),
        "native": build_ssp(dest / "FuzzyDSCPlatformNative.ssp", native_dir),
    }


# ---------------------------------------------------------------------------------------------- our master
@pytest.mark.parametrize("parameter_set,stop", [(None, "10"), ("dsc_only", "2"), ("heavy_driver_1500N", "2")])
def test_fdsc_run_gives_the_same_columns_on_both_ssps(ssps, tmp_path, parameter_set, stop) -> None:
    results = run_each_ssp(ssps, tmp_path, stop, parameter_set)
    python, native = results["python"], results["native"]
    assert native.columns == python.columns and len(native.columns) > 40
    assert native.rows.shape == python.rows.shape == (int(stop) * 1000 + 1, len(python.columns))
    assert np.array_equal(native.rows, python.rows)  # every column, bit for bit
    assert np.ptp(native["plant.l1"]) > 1e-3


def test_both_flavours_side_by_side_in_one_process(fmu_dir, native_dir) -> None:
    """Python plant and reference with the native controller (and every other mix) = the all-Python loop."""
    stop = 2.0
    python = simulate(paper_system(fmu_dir), stop_time=stop)
    for native in (("controller",), ("reference", "plant"), ("controller", "plant")):
        system = System("mixed")
        for name, _ in COMPONENTS:  # the SSD's order, as paper_system adds them
            folder = native_dir if name in native else fmu_dir
            system.add(
                name, folder / f"{FILES[name]}.fmu", {"use_fuzzy": True} if name == "controller" else None
            )
        for source, target in CONNECTIONS:
            system.connect(source, target)
        mixed = simulate(system, stop_time=stop)
        assert mixed.columns == python.columns
        assert np.array_equal(mixed.rows, python.rows), native


def test_a_failed_run_reports_the_same_error_with_native_fmus(fmu_dir, native_dir) -> None:
    """The master reads the native FMUs' messages (logged as data, "%s"): the failure reads as with Python."""
    parameters = PITCH_FAILURE
    errors = []
    for folder in (fmu_dir, native_dir):
        with pytest.raises(MasterError) as info:
            simulate(paper_system(folder, parameters=parameters), stop_time=5.0)
        errors.append(info.value)
    python, native = errors
    assert str(native) == str(python) and "describe no pitch angle" in str(native)
    assert (native.instance, native.call, native.time) == ("plant", "fmi2DoStep", python.time)


def test_fdsc_build_writes_the_native_flavour(built) -> None:
    tmp_path = built
    outputs = [p for p in built.rglob("*") if p.suffix in (".fmu", ".ssp")]
    for name in FMUS:
        assert tmp_path / "fmus-native" / f"{name}.fmu" in outputs
        assert (tmp_path / "fmus" / f"{name}.fmu").is_file()
    native_ssp = tmp_path / "FuzzyDSCPlatformNative.ssp"
    assert native_ssp in outputs and (tmp_path / "FuzzyDSCPlatform.ssp") in outputs
    with zipfile.ZipFile(native_ssp) as archive, zipfile.ZipFile(tmp_path / "FuzzyDSCPlatform.ssp") as python:
        assert archive.read("SystemStructure.ssd") == python.read("SystemStructure.ssd")
        ssv = sorted(n for n in archive.namelist() if n.endswith(".ssv"))
        assert ssv == sorted(n for n in python.namelist() if n.endswith(".ssv")) and len(ssv) >= 4
        assert all(archive.read(n) == python.read(n) for n in ssv)
        for name in FMUS:
            assert (
                archive.read(f"resources/{name}.fmu")
                == (tmp_path / "fmus-native" / f"{name}.fmu").read_bytes()
            )


# ---------------------------------------------------------------------------------------------- libcosim
@pytest.mark.outside_tool
def test_libcosim_on_the_native_ssp_equals_fdsc_run_jacobi(ssps) -> None:
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    step, stop = 1e-3, 2.0
    execution = CosimExecution.from_ssp_file(str(ssps["native"]))
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    legs = [refs[n] for n in ("l1", "l2", "l3", "gamma")]
    n = int(round(stop / step))
    rows = np.empty((n, 4))
    for k in range(n):
        assert execution.step(1)
        rows[k] = observer.last_real_values(plant, legs)
    ours = simulate(
        load_ssp(ssps["native"]),
        stop_time=stop,
        step=step,
        coupling="jacobi",
        record=tuple(f"plant.{v}" for v in ("l1", "l2", "l3", "gamma")),
    )
    jacobi = np.column_stack([ours[f"plant.{v}"] for v in ("l1", "l2", "l3", "gamma")])[1:]
    worst = float(np.max(np.abs(rows - jacobi)))
    print(f"libcosim vs fdsc run --coupling jacobi, native SSP, {stop} s: max |legs diff| = {worst:.3g}")
    assert worst <= 1e-12
    assert np.ptp(rows[:, 0]) > 1e-3


# ---------------------------------------------------------------------------------------------- Ecos
@pytest.mark.outside_tool
def test_ecos_on_the_native_ssp_equals_fdsc_run_jacobi(ssps) -> None:
    EcosSimulation = ecos_simulation()
    step, stop = 1e-3, 2.0
    n = int(round(stop / step))
    sim = EcosSimulation(step_size=step, ssp_path=str(ssps["native"]))
    rows = ecos_leg_rows(sim, n)
    ours = simulate(load_ssp(ssps["native"]), stop_time=stop, step=step, coupling="jacobi")
    jacobi = np.column_stack([ours[f"plant.{v}"] for v in ("l1", "l2", "l3", "gamma")])[1:]
    worst = float(np.max(np.abs(rows - jacobi)))
    print(f"Ecos vs fdsc run --coupling jacobi, native SSP, {stop} s: max |legs diff| = {worst:.3g}")
    assert worst <= 1e-12
    assert np.ptp(rows[:, 0]) > 1e-3


# ---------------------------------------------------------------------------------------------- C host
@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no system C compiler: 'cc' is not on PATH")
    binary = tmp_path_factory.mktemp("native_host") / "native_host"
    subprocess.run(
        [
            compiler,
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-O2",
            f"-I{HEADERS}",
            str(HOST_SOURCE),
            "-o",
            str(binary),
            "-ldl",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return binary


@pytest.fixture(scope="module")
def extracted(native_dir, tmp_path_factory) -> dict[str, Library]:
    out = {name: Library(native_dir / f"{FILES[name]}.fmu") for name in ORDER}
    yield out
    for lib in out.values():
        lib.close()


def _links(libs: dict[str, Library]) -> list[tuple[int, int, int, int]]:
    index = {name: i for i, name in enumerate(ORDER)}
    out = []
    for source, target in CONNECTIONS:
        (a, va), (b, vb) = source.split("."), target.split(".")
        out.append((index[a], libs[a].vars[va].valueReference, index[b], libs[b].vars[vb].valueReference))
    return out


def _records(libs: dict[str, Library]) -> list[tuple[int, int]]:
    return [
        (ORDER.index(r.split(".")[0]), libs[r.split(".")[0]].vars[r.split(".")[1]].valueReference)
        for r in RECORD
    ]


def write_plan(
    path: Path, libs: dict[str, Library], steps: int, dt: float, library: dict[str, Path] | None = None
) -> Path:
    lines = []
    for name in ORDER:
        so = (library or {}).get(name, libs[name].path)
        lines.append(f"fmu {so} {(libs[name].dir / 'resources').as_uri()} {libs[name].md.guid} {name}")
    lines += [f"connect {a} {va} {b} {vb}" for a, va, b, vb in _links(libs)]
    lines += [f"record {a} {va}" for a, va in _records(libs)]
    lines.append(f"run {steps} {dt!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


def run_plan_in_python(libs: dict[str, Library], steps: int, dt: float) -> np.ndarray:
    """native_host.c's algorithm, call for call, through ctypes in this process."""
    slaves = [NativeSlave(libs[name], name=name, initialize=False) for name in ORDER]
    try:
        for s in slaves:
            assert s.setup() == OK and s.enter() == OK
        links = _links(libs)
        for a, va, b, vb in links:
            assert slaves[b].set_vr("Real", [vb], slaves[a].reals([va])) == OK
        for s in slaves:
            assert s.exit() == OK
        rows, t = [], 0.0
        for k in range(steps + 1):
            rows.append([t, *(slaves[a].reals([va])[0] for a, va in _records(libs))])
            if k == steps:
                break
            for i, s in enumerate(slaves):
                for a, va, b, vb in links:
                    if b == i:
                        assert s.set_vr("Real", [vb], slaves[a].reals([va])) == OK
                assert s.step(dt, at=t) == OK
            t = (k + 1) * dt
        return np.array(rows)
    finally:
        for s in slaves:
            s.call("fmi2Terminate")
            s.close()


def parse_csv(text: str) -> tuple[list[str], np.ndarray]:
    lines = text.strip().splitlines()
    return lines[0].split(","), np.array([[float(x) for x in line.split(",")] for line in lines[1:]])


@pytest.mark.outside_tool
def test_plain_c_host_with_an_empty_environment_runs_the_closed_loop(host, extracted, tmp_path) -> None:
    steps, dt = 2000, 1e-3
    plan = write_plan(tmp_path / "plan.txt", extracted, steps, dt)
    done = subprocess.run(
        ["env", "-i", str(host), str(plan)], capture_output=True, text=True, timeout=120, env={}
    )
    assert done.returncode == 0, done.stderr
    header, rows = parse_csv(done.stdout)
    assert header[0] == "time" and len(header) == 1 + len(RECORD)
    assert rows.shape == (steps + 1, 1 + len(RECORD))
    expected = run_plan_in_python(extracted, steps, dt)
    assert np.array_equal(rows, expected)
    assert np.ptp(rows[:, 1]) > 1e-3  # the platform follows the reference
    assert np.max(np.abs(rows[:, 1] - 0.5)) < 0.1


@pytest.mark.outside_tool
def test_c_host_is_clean_under_valgrind_memcheck(host, extracted, tmp_path) -> None:
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not on PATH")
    plan = write_plan(tmp_path / "plan.txt", extracted, 300, 1e-3)
    done = subprocess.run(
        [
            valgrind,
            "--tool=memcheck",
            "--error-exitcode=99",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite,indirect,possible",
            "--show-leak-kinds=definite,indirect,possible",
            "--track-origins=yes",
            str(host),
            str(plan),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env={"PATH": os.environ.get("PATH", "/usr/bin:/bin")},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in done.stderr
    assert "definitely lost: 0" in done.stderr or "All heap blocks were freed" in done.stderr


# ---------------------------------------------------------------------------------------------- fmpy compile
@pytest.mark.outside_tool
def test_fmpy_compile_rebuilds_identical_binaries_from_the_sources(native_dir, extracted, tmp_path) -> None:
    """Strip binaries/, rebuild with fmpy.build (CMake, fmpy's own flags), then the loop is bit-identical.

    fmpy's CMakeLists.txt links no libm, so the rebuilt library leaves sin, exp, ... to the host process
    (a Python host, like most hosts, has libm loaded; a bare C host that does not link libm cannot load it).
    """
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not on PATH (fmpy compile needs it)")
    from fmpy.build import build_platform_binary

    rebuilt = {}
    for name in ORDER:
        unzipped = tmp_path / name
        with zipfile.ZipFile(native_dir / f"{FILES[name]}.fmu") as archive:
            for member in archive.namelist():
                if not member.startswith("binaries/"):
                    archive.extract(member, unzipped)
        assert not (unzipped / "binaries").exists()
        build = tmp_path / f"build_{name}"
        build.mkdir()
        done = subprocess.run(
            [
                sys.executable,
                "-c",
                "import sys; from fmpy.build import build_platform_binary as b; b(sys.argv[1], build_dir=sys.argv[2])",
                str(unzipped),
                str(build),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
        assert (unzipped / "binaries" / "linux64" / f"{FILES[name]}.so").is_file()
        rebuilt[name] = Library(unzipped)
    assert build_platform_binary  # the API the fmpy compile command runs
    steps = 1500
    try:
        assert np.array_equal(
            run_plan_in_python(rebuilt, steps, 1e-3), run_plan_in_python(extracted, steps, 1e-3)
        )
    finally:
        for lib in rebuilt.values():
            lib.close()


# ---------------------------------------------------------------------------------------------- every FMU alone
@pytest.fixture(scope="module")
def single_host(tmp_path_factory) -> Path:
    """tests/c_host/host.c (one FMU, Real inputs from a file, Real outputs as CSV), compiled with cc."""
    compiler = shutil.which("cc")
    if compiler is None:
        pytest.skip("no system C compiler: 'cc' is not on PATH")
    binary = tmp_path_factory.mktemp("single_host") / "host"
    source = Path(__file__).parent / "c_host" / "host.c"
    command = [compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", f"-I{HEADERS}", str(source)]
    subprocess.run([*command, "-o", str(binary), "-ldl"], check=True, capture_output=True, text=True)
    return binary


SINGLE_STEPS = 200
SINGLE_OUTPUTS = 32
"""host.c prints at most 64 outputs; the first 32 Real outputs of each FMU (all of most)."""


@pytest.mark.outside_tool
@pytest.mark.parametrize("fmu", FMU_NAMES)
def test_every_native_fmu_alone_in_the_c_host_under_valgrind(
    single_host, native_dir, fmu, tmp_path, request
) -> None:
    """Each recipe's native FMU alone in the plain C host under valgrind memcheck: 0 errors, no leak, and
    every printed output (%.17g) equal to the same FMU stepped through ctypes with the same inputs (each
    input at its start value, the plant's forces at hover)."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not on PATH")
    lib = Library(native_dir / f"{fmu}.fmu")
    request.addfinalizer(lib.close)
    inputs = [v for v in lib.md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v for v in lib.md.modelVariables if v.causality == "output" and v.type == "Real"]
    outputs = outputs[:SINGLE_OUTPUTS]
    assert outputs, f"{fmu} has no Real output"
    hover = {"F1": 496.0, "F2": 496.0, "F3": 496.0} if fmu == "Platform4DOF" else {}
    values = [hover.get(v.name, float(v.start or 0.0)) for v in inputs]
    plan = tmp_path / "inputs.txt"
    plan.write_text("".join(",".join(repr(x) for x in values) + "\n" for _ in range(SINGLE_STEPS)))
    argv = [
        str(lib.path),
        (lib.dir / "resources").as_uri(),
        lib.md.guid,
        str(SINGLE_STEPS),
        "0.001",
        ",".join(str(v.valueReference) for v in inputs) or "-",
        ",".join(str(v.valueReference) for v in outputs),
        *([str(plan)] if inputs else []),
    ]
    memcheck = [
        valgrind,
        "--tool=memcheck",
        "--error-exitcode=99",
        "--leak-check=full",
        "--track-origins=yes",
    ]
    memcheck += ["--errors-for-leak-kinds=definite,indirect,possible"]
    done = subprocess.run(
        [*memcheck, str(single_host), *argv],
        capture_output=True,
        text=True,
        timeout=600,
        env={"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOST_QUIET": "1"},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in done.stderr, done.stderr[-3000:]
    rows = np.array([[float(x) for x in line.split(",")] for line in done.stdout.splitlines()[1:]])
    assert rows.shape == (SINGLE_STEPS + 1, 1 + len(outputs))
    with NativeSlave(lib) as slave:
        assert slave.statuses == [OK] * len(slave.statuses), slave.errors()
        vrs = [v.valueReference for v in outputs]
        expected = [[0.0, *slave.get_vr("Real", vrs)[1]]]
        for k in range(SINGLE_STEPS):
            if inputs:
                assert slave.set_vr("Real", [v.valueReference for v in inputs], values) == OK
            assert slave.step(1e-3, at=k * 1e-3) == OK  # host.c: t = k * dt
            expected.append([(k + 1) * 1e-3, *slave.get_vr("Real", vrs)[1]])
    assert np.array_equal(rows, np.array(expected)), fmu
    assert np.all(np.isfinite(rows))
