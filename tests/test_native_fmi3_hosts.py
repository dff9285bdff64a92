"""The FMI 3.0 native FMUs in other hosts: a rebuild from sources/ by ``fmpy compile``, a plain C host (and
under valgrind), Ecos, and libcosim's refusal (see test_native_fmi3.py for the FMUs themselves).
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
from native_fmi3_helpers import INSTANCES, Library3, build_native_fmi3, fmpy_loop, simulate_for_comparison
from native_fmu_helpers import build_native, ecos_leg_rows, ecos_simulation, libraries

from fdsc_apps.scenario import CONNECTIONS
from fmu_export.recipes import RECIPES

ALL = tuple(r.name for r in RECIPES)
HOST_SOURCE = Path(__file__).parent / "c_host" / "native_host3.c"
HEADERS = Path(fmpy.__file__).parent / "c-code"


@pytest.fixture(scope="module")
def fmi3_dir(tmp_path_factory) -> Path:
    return build_native_fmi3()


@pytest.fixture(scope="module")
def fmi2_dir(tmp_path_factory) -> Path:
    return build_native()


@pytest.fixture(scope="module")
def libs(fmi3_dir):
    yield from libraries(Library3, fmi3_dir, INSTANCES.values())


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
        rebuilt, built = (
            simulate_for_comparison(Path(folder), fmu),
            simulate_for_comparison(fmi3_dir / f"{fmu}.fmu", fmu),
        )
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
    expected = fmpy_loop(fmi3_dir, "3.0", steps)
    assert np.array_equal(rows[:, [1, 2]], expected[:, [0, 1]]) and np.array_equal(rows[:, 4], expected[:, 5])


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

    from fdsc_apps.scenario import COMPONENTS

    structure = EcosSimulationStructure()
    for instance, stem in COMPONENTS:
        structure.add_model(instance, str(directory / f"{stem}.fmu"))
    for source, target in CONNECTIONS:
        structure.make_real_connection(source.replace(".", "::"), target.replace(".", "::"))
    sim = EcosSimulation(structure=structure, step_size=step)
    return ecos_leg_rows(sim, steps)


@pytest.mark.outside_tool
def test_ecos_runs_the_fmi3_loop_as_the_fmi2_one(fmi3_dir, fmi2_dir) -> None:
    """Ecos (fmi4c) loads the FMI 3.0 FMUs; its Jacobi loop equals its FMI 2.0 run bit for bit and our
    master's ``--coupling jacobi`` to 1e-12 m. (fmi4c prints 'Function "fmi3GetVersion" is not provided by
    this FMU.' while loading each FMU, from its placeholder table: the FMU exports fmi3GetVersion.)"""
    ecos_simulation()
    from cosim.master import simulate
    from fdsc_apps.scenario import paper_system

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
