"""The native FMUs' other platforms: aarch64-linux and x86_64-windows binaries beside x86_64-linux's, built by
Debian's cross compilers, rebuilt byte for byte, exporting only fmi2*/fmi3* and importing only the C runtime,
and run here by the C hosts (tests/c_host) built for each platform: under ``qemu-aarch64`` (bit for bit the
x86_64-linux run) and under wine (mingw-w64's libm: within 1e-10 relative, see docs/interop.md).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import builds
import fmpy
import numpy as np
import pytest

from fdsc_apps.scenario import CONNECTIONS
from fmu_export.native_build import (
    HOST_PLATFORM,
    PLATFORM_NAMES,
    PLATFORMS,
    available_platforms,
    build_native_fmu,
    missing_reason,
    platform,
    rebuild_from_sources,
)
from fmu_export.recipes import FMU_NAMES, RECIPES

pytestmark = pytest.mark.outside_tool

HOSTS = Path(__file__).parent / "c_host"
HEADERS = Path(fmpy.__file__).parent / "c-code"
CROSS = [p.name for p in PLATFORMS if p.name != HOST_PLATFORM]
WINDOWS_TOLERANCE = 1e-10
"""The largest relative difference of a win64 run from the x86_64-linux run (mingw-w64's libm)."""
FILES = {"reference": "MotionReference", "controller": "FuzzyDSCController", "plant": "Platform4DOF"}
ORDER = ("reference", "controller", "plant")


def _need(name: str) -> None:
    reason = missing_reason(platform(name))
    if reason is not None:
        pytest.skip(f"no {name} binaries: {reason}")


@pytest.fixture(scope="module")
def sets() -> dict[str, Path]:
    """The platform sets (FMI 2.0, 3.0), extracted once into read-only folders of the cache."""
    return {"2.0": builds.platform_fmus("2.0"), "3.0": builds.platform_fmus("3.0")}


@pytest.fixture(scope="module")
def extracted(sets, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("platforms")
    out = {}
    for version, folder in sets.items():
        for name in FMU_NAMES:
            with zipfile.ZipFile(folder / f"{name}.fmu") as archive:
                archive.extractall(root / version / name)
        out[version] = root / version
    return out


# ---------------------------------------------------------------------------------------------- the build
def test_every_native_fmu_carries_each_platform_and_x86_64_linux_is_unchanged(sets) -> None:
    found, _ = available_platforms()
    for version, folder in sets.items():
        native = builds.native_fmus(fmi_version=version)
        for name in FMU_NAMES:
            with (
                zipfile.ZipFile(folder / f"{name}.fmu") as archive,
                zipfile.ZipFile(native / f"{name}.fmu") as ref,
            ):
                binaries = sorted(n for n in archive.namelist() if n.startswith("binaries/"))
                expected = sorted(
                    f"binaries/{platform(p).folder(version)}/{name}{platform(p).suffix}"
                    for p in {HOST_PLATFORM, *found}
                )
                assert binaries == expected
                host = f"binaries/{platform(HOST_PLATFORM).folder(version)}/{name}.so"
                assert archive.read(host) == ref.read(
                    host
                )  # x86_64-linux byte for byte as before (and -Werror)
                assert archive.read("modelDescription.xml") == ref.read("modelDescription.xml")  # same GUID


def test_a_platform_without_its_compiler_is_left_out_with_the_reason(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    found, left_out = available_platforms(CROSS)
    assert found == ()
    assert set(left_out) == set(CROSS)
    assert (
        "aarch64-linux-gnu-gcc is not on PATH (Debian package gcc-aarch64-linux-gnu)"
        in left_out["aarch64-linux"]
    )
    assert "gcc-mingw-w64-x86-64" in left_out["x86_64-windows"]


def test_fdsc_build_platforms_option_and_its_note(monkeypatch, tmp_path, capsys) -> None:
    """``--platforms`` takes tuples, FMI 2.0 folder names or ``all``; without the cross compilers
    ``fdsc build`` says which platforms it leaves out and why, and builds the rest."""
    from fdsc import cli

    parser = cli.build_parser()
    assert parser.parse_args(["build", "--platforms", "all"]).platforms == list(PLATFORM_NAMES)
    assert parser.parse_args(["build", "--platforms", "win64,aarch64-linux"]).platforms == [
        "x86_64-windows",
        "aarch64-linux",
    ]
    with pytest.raises(SystemExit):
        parser.parse_args(["build", "--platforms", "x86_64-darwin"])
    assert parser.parse_args(["build"]).platforms is None
    chosen = []
    monkeypatch.setattr("fmu_export.build.build_all", lambda *a, **k: chosen.append(k["platforms"]) or [])
    monkeypatch.setattr("fmu_export.native_build.shutil.which", lambda name: None if "-" in name else name)
    assert cli.main(["build", "--dest", str(tmp_path)]) == 0
    assert chosen == [(HOST_PLATFORM,)]
    err = capsys.readouterr().err
    assert "no aarch64-linux binaries: its C compiler aarch64-linux-gnu-gcc is not on PATH" in err
    assert "no x86_64-windows binaries: its C compiler x86_64-w64-mingw32-gcc is not on PATH" in err


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_a_rebuild_is_byte_for_byte_identical_on_every_platform(sets, tmp_path, version) -> None:
    found, _ = available_platforms()
    if not found:
        pytest.skip("no cross compiler found")
    recipe = next(r for r in RECIPES if r.name == "FuzzyDSCController")
    again = build_native_fmu(
        recipe, tmp_path, ("-Werror",), fmi_version=version, platforms=(HOST_PLATFORM, *found)
    )
    assert again.read_bytes() == (sets[version] / again.name).read_bytes()


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} is not on PATH")
    return path


def test_binaries_export_only_fmi_functions_and_import_only_the_c_runtime(extracted) -> None:
    for version, root in extracted.items():
        prefix = "fmi2" if version == "2.0" else "fmi3"
        for name in FMU_NAMES:
            folder = root / name / "binaries"
            arm = folder / platform("aarch64-linux").folder(version) / f"{name}.so"
            if arm.is_file():
                nm, readelf = _tool("aarch64-linux-gnu-nm"), _tool("aarch64-linux-gnu-readelf")
                symbols = subprocess.run(
                    [nm, "-D", "--defined-only", str(arm)], capture_output=True, text=True
                )
                names = [line.split()[-1] for line in symbols.stdout.splitlines() if line.strip()]
                assert names and all(n.startswith(prefix) for n in names), (name, names)
                dynamic = subprocess.run([readelf, "-d", str(arm)], capture_output=True, text=True).stdout
                needed = sorted(
                    line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "NEEDED" in line
                )
                assert needed == ["libc.so.6", "libm.so.6"], (name, needed)
            dll = folder / platform("x86_64-windows").folder(version) / f"{name}.dll"
            if dll.is_file():
                objdump = _tool("x86_64-w64-mingw32-objdump")
                text = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True).stdout
                imports = sorted(
                    line.split(":")[1].strip() for line in text.splitlines() if "DLL Name:" in line
                )
                assert imports == ["KERNEL32.dll", "msvcrt.dll"], (name, imports)
                table = text.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
                exported = [line.split("]")[-1].strip() for line in table.splitlines() if "]" in line]
                assert exported and all(n.startswith(prefix) for n in exported), (name, exported)


# ---------------------------------------------------------------------------------------------- the C hosts
def _compile_host(source: str, target_platform: str, folder: Path) -> Path:
    """tests/c_host/<source> built for ``target_platform`` (no warning)."""
    _need(target_platform)
    compiler = platform(target_platform).compiler_command()
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", f"-I{HEADERS}", str(HOSTS / source)]
    if target_platform == "x86_64-windows":
        binary = folder / (Path(source).stem + ".exe")
        command = [compiler, "-D__USE_MINGW_ANSI_STDIO=1", *flags, "-o", str(binary)]
    else:
        binary = folder / Path(source).stem
        command = [compiler, *flags, "-o", str(binary), "-ldl"]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr.strip(), done.stderr
    return binary


@pytest.fixture(scope="module")
def wine_env(tmp_path_factory) -> dict[str, str]:
    """A private wine prefix, created once per session (``wineboot -i``: 10-30 s)."""
    _need("x86_64-windows")
    wine = _tool("wine")
    prefix = tmp_path_factory.mktemp("wineprefix")
    env = {
        "PATH": os.environ.get("PATH", "/usr/bin:/bin"),
        "HOME": str(prefix),
        "WINEPREFIX": str(prefix / "wine"),
        "WINEDEBUG": "-all",
        "WINEDLLOVERRIDES": "mscoree,mshtml=",
    }
    done = subprocess.run([wine, "wineboot", "-i"], capture_output=True, text=True, timeout=180, env=env)
    if done.returncode != 0:
        pytest.skip(f"wine could not create its prefix: {done.stderr[-500:]}")
    return env


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[tuple[str, str], Path]:
    """native_host (FMI 2.0) and native_host3 (FMI 3.0) for every platform whose compiler is found."""
    folder = tmp_path_factory.mktemp("hosts")
    found = [HOST_PLATFORM, *available_platforms(CROSS)[0]]
    out = {}
    for name in found:
        (folder / name).mkdir()
        for version, source in (("2.0", "native_host.c"), ("3.0", "native_host3.c")):
            out[(name, version)] = _compile_host(source, name, folder / name)
    return out


def _path(path: Path, target_platform: str) -> str:
    """A file path as the host on ``target_platform`` reads it (wine: the Z: drive)."""
    return "Z:" + str(path).replace("/", "\\") if target_platform == "x86_64-windows" else str(path)


def _fmu_line(root: Path, version: str, model: str, instance: str, target_platform: str) -> str:
    folder = root / model
    description = fmpy.read_model_description(str(folder))
    target = platform(target_platform)
    library = folder / "binaries" / target.folder(version) / f"{model}{target.suffix}"
    resources = _path(folder / "resources", target_platform)
    if version == "2.0":
        resources = "file:///" + resources.lstrip("/").replace("\\", "/") + "/"
    else:
        resources += "\\" if target_platform == "x86_64-windows" else "/"
    token = description.guid
    return f"fmu {_path(library, target_platform)} {resources} {token} {instance}"


def _references(folder: Path) -> dict[str, int]:
    description = fmpy.read_model_description(str(folder))
    return {v.name: v.valueReference for v in description.modelVariables}


def _paper_plan(root: Path, version: str, target_platform: str, steps: int) -> str:
    refs = {n: _references(root / FILES[n]) for n in ORDER}
    lines = [_fmu_line(root, version, FILES[n], n, target_platform) for n in ORDER]
    for source, target in CONNECTIONS:
        (a, va), (b, vb) = source.split("."), target.split(".")
        lines.append(f"connect {ORDER.index(a)} {refs[a][va]} {ORDER.index(b)} {refs[b][vb]}")
    record = [("plant", v) for v in ("l1", "l2", "l3", "gamma")]
    record += [("controller", v) for v in ("F1", "F2", "F3", "tau_gamma")] + [("reference", "pz_ref")]
    lines += [f"record {ORDER.index(n)} {refs[n][v]}" for n, v in record]
    lines.append(f"run {steps} 0.001")
    return "\n".join(lines) + "\n"


def _driving_plan(root: Path, version: str, target_platform: str, steps: int) -> str:
    """The driving manoeuvre: VehicleManoeuvre's outputs into MotionCueing's inputs of the same name."""
    vehicle, cueing = (
        fmpy.read_model_description(str(root / n)) for n in ("VehicleManoeuvre", "MotionCueing")
    )
    lines = [
        _fmu_line(root, version, "VehicleManoeuvre", "vehicle", target_platform),
        _fmu_line(root, version, "MotionCueing", "cueing", target_platform),
    ]
    inputs = {
        v.name: v.valueReference for v in cueing.modelVariables if v.causality == "input" and v.type == "Real"
    }
    for v in vehicle.modelVariables:
        if v.causality == "output" and v.name in inputs and v.type == "Real":
            lines.append(f"connect 0 {v.valueReference} 1 {inputs[v.name]}")
    for index, description in enumerate((vehicle, cueing)):
        outputs = [
            v for v in description.modelVariables if v.causality == "output" and v.type in ("Real", "Float64")
        ]
        lines += [f"record {index} {v.valueReference}" for v in outputs[:60]]
    lines.append(f"run {steps} 0.001")
    return "\n".join(lines) + "\n"


def _run(host: Path, plan_text: str, target_platform: str, folder: Path, wine_env: dict | None) -> np.ndarray:
    plan = folder / f"plan-{target_platform}.txt"
    plan.write_text(plan_text)
    if target_platform == "aarch64-linux":
        command = [_tool("qemu-aarch64"), "-L", "/usr/aarch64-linux-gnu", str(host), str(plan)]
        env: dict[str, str] = {}
    elif target_platform == "x86_64-windows":
        assert wine_env is not None
        command = [_tool("wine"), str(host), _path(plan, target_platform)]
        env = wine_env
    else:
        command, env = [str(host), str(plan)], {}
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, (target_platform, done.stderr[-3000:])
    lines = done.stdout.strip().splitlines()
    return np.array([[float(x) for x in line.split(",")] for line in lines[1:]])


def _compare(rows: np.ndarray, reference: np.ndarray, target_platform: str, what: str) -> None:
    assert rows.shape == reference.shape
    if target_platform != "x86_64-windows":
        assert np.array_equal(rows, reference), (target_platform, what)  # bit for bit
        return
    difference = np.abs(rows - reference)
    # relative to the variable's range over the run: a value at a zero crossing (a sine's -2.4e-17 where
    # mingw's sin gives 1.2e-16) has no relative precision of its own
    scale = np.maximum(np.max(np.abs(reference), axis=0), np.finfo(float).tiny)
    relative = difference / scale
    pointwise = difference / np.maximum(np.abs(reference), np.finfo(float).tiny)
    changed = np.argwhere(difference.any(axis=1))
    first = int(changed[0][0]) if len(changed) else -1
    print(
        f"\n{what} on x86_64-windows vs x86_64-linux: max |diff| {difference.max():.3g}, max relative "
        f"(to the variable's range) {relative.max():.3g}, max pointwise relative {pointwise.max():.3g} at "
        f"{np.unravel_index(np.argmax(pointwise), pointwise.shape)}, first differing row {first}, rows "
        f"differing {len(changed)} of {len(rows)}"
    )
    assert relative.max() <= WINDOWS_TOLERANCE, (what, relative.max())


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("target_platform", CROSS)
def test_the_c_host_runs_the_paper_loop_and_the_driving_manoeuvre_on_each_platform(
    request, hosts, extracted, tmp_path, version, target_platform
) -> None:
    """10 s of the closed paper loop and 5 s of the driving chain (every native FMU): aarch64 under qemu bit
    for bit the x86_64-linux run; win64 under wine within :data:`WINDOWS_TOLERANCE`."""
    _need(target_platform)
    env = request.getfixturevalue("wine_env") if target_platform == "x86_64-windows" else None
    root = extracted[version]
    for what, plan, steps in (
        ("paper loop", _paper_plan, 10_000),
        ("driving manoeuvre", _driving_plan, 5_000),
    ):
        reference = _run(
            hosts[(HOST_PLATFORM, version)],
            plan(root, version, HOST_PLATFORM, steps),
            HOST_PLATFORM,
            tmp_path,
            None,
        )
        assert reference.shape[0] == steps + 1 and np.ptp(reference[:, 1]) > 0
        rows = _run(
            hosts[(target_platform, version)],
            plan(root, version, target_platform, steps),
            target_platform,
            tmp_path,
            env,
        )
        _compare(rows, reference, target_platform, f"FMI {version} {what}")


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_the_sources_alone_rebuild_each_platforms_binary(sets, tmp_path, version) -> None:
    """``sources/`` and the FMU's own file list (FMI 2.0 SourceFiles, FMI 3.0 buildDescription.xml) give
    every platform's shipped binary again, byte for byte."""
    found, _ = available_platforms()
    fmu = sets[version] / "FuzzyDSCController.fmu"
    with zipfile.ZipFile(fmu) as archive:
        for name in (HOST_PLATFORM, *found):
            target = platform(name)
            binary = rebuild_from_sources(fmu, name, tmp_path / name)
            member = f"binaries/{target.folder(version)}/FuzzyDSCController{target.suffix}"
            assert binary.read_bytes() == archive.read(member), name


def test_the_fmi3_build_description_links_libm_only_on_linux(sets) -> None:
    description = fmpy.read_model_description(str(sets["3.0"] / "Platform4DOF.fmu"))
    assert description.buildConfigurations[0].modelIdentifier == "Platform4DOF"
    with zipfile.ZipFile(sets["3.0"] / "Platform4DOF.fmu") as archive:
        text = archive.read("sources/buildDescription.xml").decode()
    configurations = {c.get("platform"): c for c in ET.fromstring(text).findall("BuildConfiguration")}
    assert list(configurations) == ["x86_64-linux", "aarch64-linux", "x86_64-windows"]
    libraries = {p: [lib.get("name") for lib in c.findall("Library")] for p, c in configurations.items()}
    assert libraries == {"x86_64-linux": ["m"], "aarch64-linux": ["m"], "x86_64-windows": []}


@pytest.mark.parametrize("target_platform", CROSS)
def test_host_c_runs_the_plant_alone_on_each_platform(request, extracted, tmp_path, target_platform) -> None:
    """tests/c_host/host.c (one FMU, hover forces) on the FMI 2.0 plant: aarch64 bit for bit, win64 within
    :data:`WINDOWS_TOLERANCE`."""
    _need(target_platform)
    env = request.getfixturevalue("wine_env") if target_platform == "x86_64-windows" else None
    folder = extracted["2.0"] / "Platform4DOF"
    description = fmpy.read_model_description(str(folder))
    inputs = [
        v.valueReference for v in description.modelVariables if v.causality == "input" and v.type == "Real"
    ]
    outputs = [
        v.valueReference for v in description.modelVariables if v.causality == "output" and v.type == "Real"
    ]
    runs = {}
    for name in (HOST_PLATFORM, target_platform):
        host = _compile_host(
            "host.c", name, tmp_path / name if (tmp_path / name).mkdir() is None else tmp_path
        )
        target = platform(name)
        library = folder / "binaries" / target.folder("2.0") / f"Platform4DOF{target.suffix}"
        uri = "file:///" + _path(folder / "resources", name).lstrip("/").replace("\\", "/")
        arguments = [_path(library, name), uri, description.guid, "2000", "0.001"]
        arguments += [",".join(map(str, inputs)), ",".join(map(str, outputs[:12]))]
        if name == "aarch64-linux":
            command = [_tool("qemu-aarch64"), "-L", "/usr/aarch64-linux-gnu", str(host), *arguments]
        elif name == "x86_64-windows":
            command = [_tool("wine"), str(host), *arguments]
        else:
            command = [str(host), *arguments]
        done = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env or {})
        assert done.returncode == 0, (name, done.stderr[-3000:])
        lines = done.stdout.strip().splitlines()
        runs[name] = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    assert runs[HOST_PLATFORM].shape[0] == 2001
    _compare(runs[target_platform], runs[HOST_PLATFORM], target_platform, "host.c, the plant alone")


# ---------------------------------------------------------------------------------------------- cross-check
@pytest.mark.slow
def test_fdsc_crosscheck_writes_a_tree_fmpys_validator_accepts(request, sets, tmp_path) -> None:
    """The fmi-cross-check tree of every native FMU and platform, each imported by the importers here;
    fmpy's vendor-repository validator finds no problem, and fmpy and the C hosts pass every FMI 2.0 FMU
    on every platform built."""
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    from fdsc_apps.crosscheck import write_report

    found, _ = available_platforms()
    wine = request.getfixturevalue("wine_env") if "x86_64-windows" in found else None
    outcome = write_report(tmp_path, fmu_dirs=sets, wine_env=wine)
    fmus, results, problems = validate_repo(str(tmp_path))
    assert problems == [] and fmus >= 2 * len(FMU_NAMES) and results >= len(FMU_NAMES)
    for model in FMU_NAMES:
        assert outcome[("2.0", HOST_PLATFORM, "FMPy", model)] == "passed"
        assert outcome[("3.0", HOST_PLATFORM, "FMPy", model)] == "passed"
        for name in (HOST_PLATFORM, *found):
            assert outcome[("2.0", name, "fdsc-c-host", model)] == "passed", (name, model)
        folder = tmp_path / "fmus" / "2.0" / "cs" / "linux64" / "fdsc"
        (model_dir,) = [p / model for p in folder.iterdir()]
        assert {f"{model}.fmu", f"{model}_ref.csv", f"{model}_ref.opt", "README.md"} <= {
            p.name for p in model_dir.iterdir()
        }
        header = (model_dir / f"{model}_ref.csv").read_text().splitlines()[0].split(",")
        assert 2 <= len(header) <= 11  # time and at most ten variables
    assert (tmp_path / "fmus" / "2.0" / "cs" / "linux64" / "fdsc").is_dir()
    assert "fdsc cross-check results" in (tmp_path / "README.md").read_text()
    assert not [k for k, v in outcome.items() if v == "failed"]
