"""The flavour a command runs without an SSP: native when built, ``--flavour python`` one flag away,
``--flavour native`` an error without a native build, a note when it falls back; named in the output and in
the results' JSON sidecar."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.errors import CommandError
from cosim.ssp import load_ssp
from fdsc_apps.scenario import FMU_STEMS, paper_system
from fmu_export.flavours import archive_flavour, built_system, flavour_of, folder_flavour


def test_built_system_prefers_native_and_falls_back_with_a_note(tmp_path) -> None:
    build = tmp_path / "build"
    build.mkdir()
    (build / "FuzzyDSCPlatform.ssp").write_bytes(b"")
    python = built_system("paper", None, FMU_STEMS, build)
    assert (python.flavour, python.ssp) == ("python", build / "FuzzyDSCPlatform.ssp")
    assert "native FMUs are not built" in python.note and "FuzzyDSCPlatformNative.ssp" in python.note
    with pytest.raises(CommandError, match="--flavour native: the native FMUs are not built"):
        built_system("paper", "native", FMU_STEMS, build)
    (build / "fmus-native").mkdir()
    for stem in FMU_STEMS:
        (build / "fmus-native" / f"{stem}.fmu").write_bytes(b"")
    folder = built_system("paper", None, FMU_STEMS, build)  # no native SSP: the native FMUs' loop
    assert (folder.flavour, folder.ssp, folder.fmu_dir, folder.note) == (
        "native",
        None,
        build / "fmus-native",
        None,
    )
    (build / "FuzzyDSCPlatformNative.ssp").write_bytes(b"")
    native = built_system("paper", None, FMU_STEMS, build)
    assert (native.flavour, native.ssp, native.note) == ("native", build / "FuzzyDSCPlatformNative.ssp", None)
    assert built_system("paper", "python", FMU_STEMS, build).ssp == build / "FuzzyDSCPlatform.ssp"
    driving = built_system("driving", "python", None, build)
    assert (driving.flavour, driving.ssp, driving.fmu_dir) == ("python", None, build / "fmus")
    with pytest.raises(CommandError, match="unknown flavour 'fast'"):
        built_system("paper", "fast", FMU_STEMS, build)


def test_the_flavour_of_a_system_is_read_from_its_fmus(built, fmu_dir, native_dir) -> None:
    assert flavour_of(paper_system(fmu_dir)) == folder_flavour(fmu_dir, FMU_STEMS) == "python"
    assert flavour_of(paper_system(native_dir)) == folder_flavour(native_dir, FMU_STEMS) == "native"
    for name, flavour in (
        ("FuzzyDSCPlatform.ssp", "python"),
        ("FuzzyDSCPlatformNative.ssp", "native"),
        ("FuzzyDSCPlatformFMI3.ssp", "native"),
        ("DrivingSimulatorNative.ssp", "native"),
    ):
        assert archive_flavour(built / name) == flavour_of(load_ssp(built / name)) == flavour, name
    mixed = paper_system(fmu_dir)
    mixed.components["plant"].fmu = native_dir / "Platform4DOF.fmu"
    assert flavour_of(mixed) == "mixed"


def _fdsc(arguments: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fdsc.cli", *arguments],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=dict(os.environ),
        timeout=300,
    )


def _build_links(folder: Path, built: Path, names: tuple[str, ...]) -> None:
    (folder / "build").mkdir(parents=True)
    for name in names:
        (folder / "build" / name).symlink_to(built / name)


def test_commands_run_the_native_flavour_by_default_and_say_so(tmp_path, built) -> None:
    work = tmp_path / "work"
    _build_links(work, built, ("FuzzyDSCPlatform.ssp", "FuzzyDSCPlatformNative.ssp", "fmus", "fmus-native"))
    done = _fdsc(["run", "--stop-time", "0.05", "-o", "n.csv"], work)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == f"flavour: native ({work / 'build' / 'FuzzyDSCPlatformNative.ssp'})"
    assert done.stderr == ""
    assert json.loads((work / "n.csv.json").read_text())["metadata"]["flavour"] == "native"
    done = _fdsc(["run", "--flavour", "python", "--stop-time", "0.05", "-q", "-o", "p.csv"], work)
    assert done.returncode == 0 and done.stdout == "" and done.stderr == "", done.stderr
    assert json.loads((work / "p.csv.json").read_text())["metadata"]["flavour"] == "python"
    assert (work / "p.csv").read_text() == (work / "n.csv").read_text()  # bit for bit
    done = _fdsc(["run", str(built / "FuzzyDSCPlatform.ssp"), "--flavour", "native", "-q"], work)
    assert done.returncode == 1 and "--flavour picks the built SSP" in done.stderr
    done = _fdsc(
        ["sweep", "--grid", "plant.m_h=0,50", "--serial", "--stop-time", "0.05", "-o", "s.csv"], work
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == f"flavour: native ({work / 'build' / 'FuzzyDSCPlatformNative.ssp'})"
    done = _fdsc(
        [
            "sweep",
            "--grid",
            "plant.m_h=0",
            "--serial",
            "--stop-time",
            "0.05",
            "--flavour",
            "python",
            "-o",
            "t.csv",
        ],
        work,
    )
    assert done.returncode == 0 and done.stdout.startswith("flavour: python ("), done.stderr


def test_without_a_native_build_python_runs_with_a_note_and_native_is_an_error(tmp_path, built) -> None:
    work = tmp_path / "work"
    _build_links(work, built, ("FuzzyDSCPlatform.ssp", "DrivingSimulator.ssp", "fmus"))
    done = _fdsc(["run", "--stop-time", "0.05", "-o", "p.csv"], work)
    assert done.returncode == 0, done.stderr
    assert done.stderr.splitlines() == [
        f"fdsc: note: the native FMUs are not built ({work / 'build' / 'FuzzyDSCPlatformNative.ssp'} is "
        "missing): running the Python flavour ('fdsc build' builds both)"
    ]
    assert done.stdout.startswith("flavour: python (")
    assert json.loads((work / "p.csv.json").read_text())["metadata"]["flavour"] == "python"
    done = _fdsc(["run", "--flavour", "native", "-q"], work)
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.splitlines() == [
        f"fdsc run: error: --flavour native: the native FMUs are not built "
        f"({work / 'build' / 'FuzzyDSCPlatformNative.ssp'} is missing): run 'fdsc build' (it compiles them "
        "with a C compiler), or use --flavour python"
    ]
    done = _fdsc(["drive", "--flavour", "native", "-q", "--output-dir", "d"], work)
    assert done.returncode == 1 and "fdsc drive: error: --flavour native" in done.stderr
    done = _fdsc(["drive", "--stop-time", "0.1", "--no-plots", "-q", "--output-dir", "d"], work)
    assert done.returncode == 0 and "native FMUs are not built" in done.stderr, done.stderr
    assert json.loads((work / "d" / "drive.csv.json").read_text())["metadata"]["flavour"] == "python"
