"""fdsc as a user installs it: ``pip install .`` and a built wheel, each in a fresh virtual environment with
only the runtime dependencies, then the commands in an empty folder; and the declared dependencies cover
every third-party module the packages import."""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import venv
from importlib.metadata import packages_distributions, requires
from pathlib import Path

import pytest

from fmu_export.recipes import FMU_PACKAGES, RECIPES

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = (*FMU_PACKAGES, "fmu_support", "cosim", "fmu_export", "fdsc_apps", "fdsc")
OPTIONAL = {"dask": "sweep", "yaml": None, "pyarrow": None, "libcosimpy": None, "ecospy": None}
"""Imports allowed outside the runtime dependencies: in an extra, or in nothing (the message says so;
libcosimpy and ecospy are the other tools fdsc crosscheck uses when they are installed)."""


def _requirement_name(requirement: str) -> str:
    for stop in "<>=!~[; ":
        requirement = requirement.split(stop)[0]
    return requirement.strip().lower().replace("_", "-")


def _declared() -> tuple[set[str], dict[str, set[str]]]:
    """(runtime dependencies, dependencies per extra) of the installed fdsc."""
    runtime: set[str] = set()
    extras: dict[str, set[str]] = {}
    for requirement in requires("fdsc") or []:
        name = _requirement_name(requirement)
        if "extra ==" in requirement:
            extra = requirement.split("extra ==")[1].strip().strip("'\"")
            extras.setdefault(extra, set()).add(name)
        else:
            runtime.add(name)
    return runtime, extras


def _third_party_imports() -> set[str]:
    names: set[str] = set()
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            if path.name in ("generate_dynamics.py", "reference_result.py"):
                continue  # repository tools, never run by an installed fdsc (they need sympy, fmpy)
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    names.update(alias.name.split(".")[0] for alias in node.names)
                elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                    names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n not in PACKAGES}


def test_runtime_dependencies_cover_every_import() -> None:
    declared, extras = _declared()
    distributions = packages_distributions()
    imported = _third_party_imports()
    for module in sorted(imported):
        provided = {d.lower().replace("_", "-") for d in distributions.get(module, [module])}
        if module in OPTIONAL:
            extra = OPTIONAL[module]
            assert extra is None or provided & extras[extra], f"{module} should be in the {extra} extra"
            continue
        assert provided & declared, f"{module} is imported at run time but {provided} is not a dependency"
    assert {"lxml", "fmpy", "pythonfmu", "numpy"} <= imported


def _copy_sources(dest: Path) -> Path:
    """The working tree as a clean clone has it (tracked and new files, nothing ignored)."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    ).stdout.decode()
    for name in filter(None, listed.split("\0")):
        source = ROOT / name
        if source.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, dest / name)
    return dest


def _run(argv: list[str], cwd: Path, env: dict[str, str], timeout: float = 900) -> str:
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(argv)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout


def _check_commands(bin_dir: Path, work: Path, env: dict[str, str]) -> None:
    """fdsc build, run, paper, validate, info in the empty folder ``work``."""
    fdsc = str(bin_dir / "fdsc")
    built = _run([fdsc, "build"], work, env).split()
    assert [Path(p).name for p in built][:-1] == [
        *(f"{r.name}.fmu" for r in RECIPES),
        "FuzzyDSCPlatform.ssp",
        "DrivingSimulator.ssp",
        *(f"{r.name}.fmu" for r in RECIPES),
        "FuzzyDSCPlatformNative.ssp",
        "DrivingSimulatorNative.ssp",
        *(f"{r.name}.fmu" for r in RECIPES),  # fmus-fmi3/: the native FMUs as FMI 3.0
        "FuzzyDSCPlatformFMI3.ssp",
    ]
    assert re.fullmatch(r"fdsc_loop-[0-9a-f]{16}\.so", Path(built[-1]).name)  # the compiled stepping loop
    assert all((work / p).resolve().is_relative_to(work.resolve()) for p in built)
    assert (work / "build" / "FuzzyDSCPlatform.ssp").is_file()
    _run([fdsc, "run", "--stop-time", "0.05", "-q", "-o", "run.csv"], work, env)  # native: built
    sidecar = json.loads((work / "run.csv.json").read_text())["metadata"]
    assert Path(sidecar["ssp"]).resolve() == (work / "build" / "FuzzyDSCPlatformNative.ssp").resolve()
    assert sidecar["flavour"] == "native"
    assert len((work / "run.csv").read_text().splitlines()) == 52
    _run([fdsc, "run", "--flavour", "python", "--stop-time", "0.05", "-q", "-o", "py.csv"], work, env)
    sidecar = json.loads((work / "py.csv.json").read_text())["metadata"]
    assert Path(sidecar["ssp"]).resolve() == (work / "build" / "FuzzyDSCPlatform.ssp").resolve()
    assert sidecar["flavour"] == "python"
    assert (work / "py.csv").read_text() == (work / "run.csv").read_text()  # the flavours, bit for bit
    _run(
        [fdsc, "run", "build/FuzzyDSCPlatformNative.ssp", "--stop-time", "0.05", "-q", "-o", "n.csv"],
        work,
        env,
    )
    assert json.loads((work / "n.csv.json").read_text())["statistics"]["compiled"] is True
    _run(
        [fdsc, "run", "build/FuzzyDSCPlatformFMI3.ssp", "--stop-time", "0.05", "-q", "-o", "f3.csv"],
        work,
        env,
    )
    assert (work / "f3.csv").read_text() == (work / "n.csv").read_text()  # FMI 3.0 = FMI 2.0, bit for bit
    paper = _run([fdsc, "paper", "--stop-time", "0.5", "--output-dir", "results", "-q"], work, env)
    assert "Fuzzy-DSC" in paper and (work / "results" / "tracking_errors.png").is_file()
    validated = _run([fdsc, "validate"], work, env)
    # the FMUs of the three folders, the five SSPs
    assert validated.count(": 0 problems") == len(RECIPES) + 2 * len(RECIPES) + 5
    info = _run([fdsc, "info", "build/FuzzyDSCPlatform.ssp"], work, env)
    assert "connections (20):" in info
    drive = _run(
        [fdsc, "drive", "--stop-time", "0.1", "--no-plots", "-q", "--output-dir", "drive"], work, env
    )
    assert "iso3888, classical cueing" in drive and (work / "drive" / "metrics.json").is_file()
    sidecar = json.loads((work / "drive" / "drive.csv.json").read_text())["metadata"]
    assert sidecar["flavour"] == "native"  # build/DrivingSimulatorNative.ssp
    assert Path(sidecar["ssp"]).resolve() == (work / "build" / "DrivingSimulatorNative.ssp").resolve()


def _fresh_venv(path: Path) -> tuple[Path, dict[str, str]]:
    venv.EnvBuilder(with_pip=True, clear=True).create(path)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return path / "bin", env


def _installed_files(python: Path, env: dict[str, str]) -> dict[str, str]:
    """The files the installed fdsc distribution put into site-packages (its RECORD: path -> sha256), less
    the records of the installation itself (RECORD, INSTALLER, REQUESTED, direct_url.json)."""
    script = (
        "import json; from importlib.metadata import distribution as d; "
        "print(json.dumps({str(f): f.hash.value for f in d('fdsc').files if f.hash}))"
    )
    files = json.loads(_run([str(python), "-c", script], python.parent, env))
    return {
        name: digest
        for name, digest in files.items()
        if Path(name).name not in ("RECORD", "INSTALLER", "REQUESTED", "direct_url.json")
    }


@pytest.mark.slow
def test_pip_install_and_wheel_work_in_an_empty_folder(tmp_path) -> None:
    """``pip install .`` then the commands in an empty folder; then the wheel of ``pip wheel``, installed
    over it, must put the very same files (bytes) into site-packages, so the commands behave the same
    (one command run checks it is wired up; a second round of every command cost a minute)."""
    source = _copy_sources(tmp_path / "src")
    bin_dir, env = _fresh_venv(tmp_path / "venv")
    python = bin_dir / "python"
    pip = [str(python), "-m", "pip", "install", "--quiet"]
    _run([*pip, str(source)], tmp_path, env)  # plain `pip install .`, not editable
    location = _run([str(python), "-c", "import cosim; print(cosim.__file__)"], tmp_path, env)
    assert "site-packages" in location and not Path(location.strip()).is_relative_to(source)
    (tmp_path / "work").mkdir()
    _check_commands(bin_dir, tmp_path / "work", env)
    from_source = _installed_files(python, env)

    _run(
        [
            str(python),
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "-w",
            str(tmp_path / "dist"),
            str(source),
        ],
        tmp_path,
        env,
    )
    (wheel,) = (tmp_path / "dist").glob("fdsc-*.whl")
    _run([*pip, "--force-reinstall", "--no-deps", str(wheel)], tmp_path, env)
    from_wheel = _installed_files(python, env)
    assert from_wheel == from_source and len(from_wheel) > 100
    assert any(name.endswith("fmi2Functions.c") for name in from_wheel)  # the native sources travel
    _run(
        [str(bin_dir / "fdsc"), "run", "--stop-time", "0.05", "-q", "-o", "wheel.csv"], tmp_path / "work", env
    )
    assert (tmp_path / "work" / "wheel.csv").read_text() == (tmp_path / "work" / "run.csv").read_text()
