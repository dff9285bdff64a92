"""pythonfmu 0.7.0's exit-time use-after-free: the repair of the Linux binary, and a host process under valgrind."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import pythonfmu

from fmu_export.binary_patch import (
    DEFECTIVE,
    EXIT_HOOK,
    BinaryPatchError,
    elf_symbol_offset,
    repair_fmu,
    repair_library,
)
from fmu_export.recipes import FMU_NAMES

FMUS = FMU_NAMES
"""Every FMU the build makes: each carries the repaired binary."""
LOOP = ("Platform4DOF", "FuzzyDSCController", "MotionReference")
"""The paper loop's FMUs, loaded together in the memcheck host."""
LIBRARY = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"

# a host that loads, steps and frees each FMU given on the command line, then exits normally
HOST = """
import shutil, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
for path in sys.argv[1:]:
    md = read_model_description(path)
    folder = extract(path)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="host")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    for k in range(3):
        slave.doStep(k * 1e-3, 1e-3)
    slave.terminate()
    slave.freeInstance()
    shutil.rmtree(folder)
"""


def library_members(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as archive:
        return {n: archive.read(n) for n in archive.namelist() if n.startswith("binaries/linux64/")}


def test_the_installed_pythonfmu_binary_is_the_one_the_repair_knows() -> None:
    # a pythonfmu upgrade changes this hash: re-check the defect (valgrind test below) and update DEFECTIVE
    assert hashlib.sha256(LIBRARY.read_bytes()).hexdigest() in DEFECTIVE


def test_the_repair_changes_one_byte_at_the_exit_hook() -> None:
    original = LIBRARY.read_bytes()
    repaired = repair_library(original)
    assert repaired is not None and len(repaired) == len(original)
    changed = [i for i, (a, b) in enumerate(zip(original, repaired)) if a != b]
    hook = elf_symbol_offset(original, EXIT_HOOK)
    assert changed == [hook + 4]
    assert repaired[hook : hook + 5] == bytes.fromhex("f30f1efac3")  # endbr64; ret
    assert repair_library(repaired) is None  # idempotent: a repaired binary is not a known defective one


def test_unknown_binaries_are_left_alone_and_a_mismatch_is_refused() -> None:
    assert repair_library(b"\x7fELF\x02\x01" + bytes(100)) is None
    with pytest.raises(BinaryPatchError, match="symbol nothing_like_this not found"):
        elf_symbol_offset(LIBRARY.read_bytes(), "nothing_like_this")
    with pytest.raises(BinaryPatchError, match="not a 64-bit little-endian ELF"):
        elf_symbol_offset(b"MZ" + bytes(100), EXIT_HOOK)


@pytest.mark.parametrize("fmu", FMUS)
def test_built_fmus_carry_the_repaired_binary(fmu_dir, fmu) -> None:
    members = library_members(fmu_dir / f"{fmu}.fmu")
    assert list(members) == [f"binaries/linux64/{fmu}.so"]
    expected = repair_library(LIBRARY.read_bytes())
    assert members[f"binaries/linux64/{fmu}.so"] == expected
    assert repair_fmu(fmu_dir / f"{fmu}.fmu") == []  # nothing left to repair


def unrepaired_copy(fmu: Path, target: Path) -> Path:
    """``fmu`` with pythonfmu's original Linux binary put back: the negative control."""
    original = LIBRARY.read_bytes()
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for info in source.infolist():
            linux = info.filename.startswith("binaries/linux64/")
            out.writestr(info, original if linux else source.read(info))
    return target


def invalid_accesses(log: str, markers: tuple[str, ...]) -> list[str]:
    """valgrind error records about invalid reads, writes or frees whose stack mentions one of ``markers``."""
    records = re.split(r"\n==\d+== \n", log)
    return [
        r for r in records if re.search(r"== Invalid (read|write|free)", r) and any(m in r for m in markers)
    ]


@pytest.mark.slow
@pytest.mark.outside_tool  # valgrind
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_a_host_process_exits_without_touching_freed_memory(fmu_dir, tmp_path) -> None:
    """memcheck on a plain fmpy host: the repaired FMUs make no invalid access; the original binary does."""
    control = unrepaired_copy(fmu_dir / "MotionReference.fmu", tmp_path / "MotionReference.fmu")
    runs = {
        "repaired": [str(fmu_dir / f"{f}.fmu") for f in LOOP],
        "original": [str(control)],
    }
    env = {**os.environ, "PYTHONMALLOC": "malloc"}
    procs = {
        name: subprocess.Popen(
            ["valgrind", f"--log-file={tmp_path / name}.log", sys.executable, "-c", HOST, *fmus],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for name, fmus in runs.items()
    }
    for name, proc in procs.items():
        output, _ = proc.communicate(timeout=300)
        assert proc.returncode == 0, (name, output)
    markers = tuple(f"{f}.so" for f in LOOP) + ("finalizePythonInterpreter",)
    assert invalid_accesses((tmp_path / "repaired.log").read_text(), markers) == []
    found = invalid_accesses((tmp_path / "original.log").read_text(), markers)
    assert found and "finalizePythonInterpreter" in found[0] and "free'd" in found[0]
