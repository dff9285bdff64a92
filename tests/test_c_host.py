"""pythonfmu FMUs in a non-Python host: tests/c_host/host.c, compiled with the system C compiler.

The pythonfmu binary calls the Python C API but does not link libpython, and it starts the interpreter with
a plain Py_Initialize(). A C host therefore needs (measured with the pyenv 3.11.7 build, --enable-shared):

* LD_PRELOAD=<sysconfig LIBDIR>/<LDLIBRARY> (/root/.pyenv/versions/3.11.7/lib/libpython3.11.so here), or
  the host dlopens that library with RTLD_GLOBAL before the FMU. Without it dlopen fails with
  "undefined symbol: _Py_NoneStruct".
* the venv's bin first on PATH: Py_Initialize looks "python3" up on PATH and, through the venv's
  pyvenv.cfg, gets the 3.11.7 standard library and the venv's site-packages. PYTHONEXECUTABLE=<venv>/bin/
  python3 does the same; PYTHONHOME=<base prefix> gives the base install's site-packages. With another
  python3 first on PATH (PATH=/usr/bin:/bin finds Debian's 3.11) the FMU fails to instantiate:
  "Fatal py exception encountered: [ctor] findClass ModuleNotFoundError("No module named 'math'")".
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description

from cosim.instance import Fmi2Instance

pytestmark = pytest.mark.outside_tool  # a C host compiled with cc, libpython preloaded

HOST_SOURCE = Path(__file__).parent / "c_host" / "host.c"
HEADERS = Path(fmpy.__file__).parent / "c-code"
INPUTS = ("F1", "F2", "F3", "tau_gamma")
LEGS = ("l1", "l2", "l3", "gamma")
STEPS = 1000
DT = 1e-3


def libpython() -> Path:
    """The shared libpython of the running (venv) interpreter, or a skip naming what is missing."""
    libdir, name = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        pytest.skip(
            f"{sys.base_prefix} was built without --enable-shared: LDLIBRARY is {name}, there is no "
            "libpython shared library to LD_PRELOAD for the pythonfmu binary"
        )
    path = Path(libdir) / name
    if not path.exists():
        pytest.skip(f"libpython {path} (sysconfig LIBDIR/LDLIBRARY) does not exist")
    return path


def host_environment(preload: bool = True) -> dict[str, str]:
    """What a C host needs for a pythonfmu FMU: libpython preloaded, the venv's python3 first on PATH."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONHOME", "PYTHONPATH", "LD_PRELOAD")}
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    if preload:
        env["LD_PRELOAD"] = str(libpython())
    return env


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    compiler = shutil.which("cc")
    if compiler is None:
        pytest.skip("no system C compiler: 'cc' is not on PATH")
    if not (HEADERS / "fmi2FunctionTypes.h").exists():
        pytest.skip(f"fmpy {fmpy.__version__} ships no FMI 2.0 headers in {HEADERS}")
    binary = tmp_path_factory.mktemp("c_host") / "host"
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
def plant(fmu_dir, tmp_path_factory) -> dict:
    """Platform4DOF.fmu extracted: library, resource URI, GUID and value references."""
    fmu = fmu_dir / "Platform4DOF.fmu"
    unzipped = tmp_path_factory.mktemp("plant_fmu")
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(unzipped)
    md = read_model_description(str(fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return {
        "fmu": fmu,
        "md": md,
        "dir": unzipped,
        "vrs": vrs,
        "library": unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so",
        "resources": (unzipped / "resources").as_uri(),
    }


def sequence(kind: str) -> np.ndarray:
    """Inputs (F1, F2, F3, tau_gamma) of each step: hover forces, or hover plus different sines per leg."""
    forces = np.empty((STEPS, 4))
    for k in range(STEPS):
        t = k * DT
        if kind == "hover":
            forces[k] = (496.0, 496.0, 496.0, 0.0)
        else:
            forces[k] = [
                496.0 + 80.0 * math.sin(2.0 * math.pi * 2.0 * t + i * 2.0 * math.pi / 3.0) for i in range(3)
            ] + [20.0 * math.sin(2.0 * math.pi * t)]
    return forces


def run_host(
    host: Path, plant: dict, forces: np.ndarray | None, tmp_path: Path, env: dict[str, str]
) -> subprocess.CompletedProcess:
    args = [
        str(host),
        str(plant["library"]),
        plant["resources"],
        plant["md"].guid,
        str(STEPS),
        repr(DT),
        ",".join(str(plant["vrs"][n]) for n in INPUTS),
        ",".join(str(plant["vrs"][n]) for n in LEGS),
    ]
    if forces is not None:
        path = tmp_path / "inputs.txt"
        path.write_text("".join(",".join(repr(float(x)) for x in row) + "\n" for row in forces))
        args.append(str(path))
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=60)


def run_fmpy(plant: dict, forces: np.ndarray) -> np.ndarray:
    """The same calls as host.c, through fmpy in this process."""
    with Fmi2Instance(plant["fmu"], "plant", extracted=plant["dir"]) as instance:
        instance.instantiate()
        slave = instance.slave
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        ins = [plant["vrs"][n] for n in INPUTS]
        outs = [plant["vrs"][n] for n in LEGS]
        rows = [[0.0, *slave.getReal(outs)]]
        for k in range(STEPS):
            slave.setReal(ins, [float(x) for x in forces[k]])
            slave.doStep(k * DT, DT)
            rows.append([(k + 1) * DT, *slave.getReal(outs)])
    return np.array(rows)


def parse_csv(text: str) -> tuple[list[str], np.ndarray]:
    lines = text.strip().splitlines()
    return lines[0].split(","), np.array([[float(x) for x in line.split(",")] for line in lines[1:]])


@pytest.mark.parametrize("kind", ["hover", "sines"])
def test_c_host_steps_the_plant_like_fmpy(host, plant, tmp_path, kind) -> None:
    forces = sequence(kind)
    done = run_host(host, plant, None if kind == "hover" else forces, tmp_path, host_environment())
    assert done.returncode == 0, done.stderr
    header, rows = parse_csv(done.stdout)
    assert header == ["time", *(f"vr{plant['vrs'][n]}" for n in LEGS)]
    assert rows.shape == (STEPS + 1, 1 + len(LEGS))
    expected = run_fmpy(plant, forces)
    assert np.max(np.abs(rows - expected)) <= 1e-12
    moved = np.max(np.abs(rows[:, 1:4] - rows[0, 1:4]))
    if kind == "hover":  # 496 N per leg holds the loaded platform at its start lengths
        assert moved < 1e-9
    else:
        assert moved > 1e-3


def test_c_host_without_libpython_cannot_load_the_fmu(host, plant, tmp_path) -> None:
    done = run_host(host, plant, None, tmp_path, host_environment(preload=False))
    assert done.returncode == 2
    assert "undefined symbol: _Py" in done.stderr or "undefined symbol: Py" in done.stderr, done.stderr


def test_container_fmu_in_the_c_host(host, fmu_dir, tmp_path) -> None:
    """The whole closed loop (fmpy's container with the three pythonfmu FMUs) needs the same environment."""
    from fmpy import simulate_fmu

    from fmu_export.container import build_container

    fmu = build_container(tmp_path / "FuzzyDSCPlatformSystem.fmu", fmu_dir)
    unzipped = tmp_path / "container"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(unzipped)
    md = read_model_description(str(fmu))
    columns = ("plant.l1", "plant.l2", "plant.l3", "controller.F1")
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    env = {**host_environment(), "HOST_QUIET": "1"}
    done = subprocess.run(
        [
            str(host),
            str(unzipped / "binaries" / "linux64" / "container_fmu.so"),
            (unzipped / "resources").as_uri(),
            md.guid,
            str(STEPS),
            repr(DT),
            "-",
            ",".join(str(vrs[c]) for c in columns),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    _, rows = parse_csv(done.stdout)
    expected = simulate_fmu(str(fmu), stop_time=STEPS * DT, output_interval=DT)
    assert rows[:, 0].tolist() == expected["time"].tolist()
    for i, column in enumerate(columns, start=1):
        assert np.array_equal(rows[:, i], expected[column]), column
