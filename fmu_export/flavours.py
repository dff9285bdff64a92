"""Which flavour of the built FMUs a command runs when it is given no SSP, and which flavour a system is.

The native flavour (C FMUs: ``build/FuzzyDSCPlatformNative.ssp``, ``build/DrivingSimulatorNative.ssp``,
``build/fmus-native/``) is the default when it is built: the same results bit for bit, many times faster.
``flavour='python'`` picks the pythonfmu FMUs (``build/FuzzyDSCPlatform.ssp``, ``build/DrivingSimulator.ssp``,
``build/fmus/``); ``flavour='native'`` without a native build is an error; no flavour and no native build
falls back to the Python flavour with a note saying so.
"""

from __future__ import annotations

import io
import re
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.errors import CommandError
from cosim.fmu_info import read_fmu_info
from cosim.paths import BUILD_DIR

from .paths import (
    DRIVING_NATIVE_SSP_NAME,
    DRIVING_SSP_NAME,
    FMU_DIR,
    NATIVE_FMU_DIR,
    NATIVE_SSP_NAME,
    SSP_NAME,
)

if TYPE_CHECKING:
    from cosim.system import System

FLAVOURS = ("native", "python")
"""The flavours a command picks with ``--flavour`` (default: native when built)."""
SYSTEMS = {
    "paper": {"native": NATIVE_SSP_NAME, "python": SSP_NAME},
    "driving": {"native": DRIVING_NATIVE_SSP_NAME, "python": DRIVING_SSP_NAME},
}
"""The built SSP of each system and flavour (in ``build/``)."""
FOLDERS = {"native": NATIVE_FMU_DIR, "python": FMU_DIR}
PYTHON_TOOL = "pythonfmu"
"""How a pythonfmu FMU's ``generationTool`` starts (case-insensitive)."""


@dataclass(frozen=True)
class BuiltSystem:
    """What a command without an SSP runs: ``ssp`` (None: the FMUs of ``fmu_dir``, connected by the
    application), its ``flavour``, and ``note``: why it is not the default flavour (None when it is)."""

    flavour: str
    ssp: Path | None
    fmu_dir: Path
    note: str | None = None


def _built(ssp: Path, fmu_dir: Path, stems: tuple[str, ...] | None) -> bool:
    if ssp.is_file():
        return True
    if stems is None:
        return fmu_dir.is_dir() and any(fmu_dir.glob("*.fmu"))
    return all((fmu_dir / f"{stem}.fmu").is_file() for stem in stems)


def built_system(
    system: str, flavour: str | None, stems: Iterable[str] | None = None, build_dir: Path | None = None
) -> BuiltSystem:
    """The built ``system`` ('paper' or 'driving') of ``flavour`` (None: native when built, else Python);
    ``stems``: the FMUs the application needs when there is no SSP (None: any FMU in the folder counts)."""
    if flavour is not None and flavour not in FLAVOURS:
        raise CommandError(f"unknown flavour {flavour!r}: expected {' or '.join(FLAVOURS)}")
    build = BUILD_DIR if build_dir is None else Path(build_dir)
    stems = None if stems is None else tuple(stems)
    native_ssp = build / SYSTEMS[system]["native"]
    native_dir = build / FOLDERS["native"].name
    note = None
    if flavour in (None, "native"):
        if _built(native_ssp, native_dir, stems):
            return BuiltSystem("native", native_ssp if native_ssp.is_file() else None, native_dir)
        if flavour == "native":
            raise CommandError(
                f"--flavour native: the native FMUs are not built ({native_ssp} is missing): run 'fdsc "
                "build' (it compiles them with a C compiler), or use --flavour python"
            )
        note = (
            f"the native FMUs are not built ({native_ssp} is missing): running the Python flavour "
            "('fdsc build' builds both)"
        )
    python_ssp = build / SYSTEMS[system]["python"]
    return BuiltSystem(
        "python", python_ssp if python_ssp.is_file() else None, build / FOLDERS["python"].name, note
    )


def flavour_of(system: System) -> str:
    """'python' when every FMU of ``system`` is a pythonfmu one, 'native' when none is, else 'mixed'."""
    return _flavour(
        {
            read_fmu_info(component.fmu, name).generation_tool.lower().startswith(PYTHON_TOOL)
            for name, component in system.components.items()
        }
    )


def _tool_is_python(model_description: bytes) -> bool:
    match = re.search(rb'generationTool\s*=\s*"([^"]*)"', model_description)
    if match is None:
        return False
    return match.group(1).decode(errors="replace").lower().startswith(PYTHON_TOOL)


def _fmu_is_python(fmu: zipfile.ZipFile) -> bool:
    return _tool_is_python(fmu.read("modelDescription.xml"))


def folder_flavour(folder: Path, stems: Iterable[str]) -> str:
    """The flavour of the FMUs ``stems`` in ``folder`` ('unknown' when one cannot be read)."""
    try:
        found = set()
        for stem in stems:
            with zipfile.ZipFile(Path(folder) / f"{stem}.fmu") as fmu:
                found.add(_fmu_is_python(fmu))
        return _flavour(found)
    except (OSError, KeyError, zipfile.BadZipFile):
        return "unknown"


def archive_flavour(ssp: Path) -> str:
    """The flavour of the FMUs in an SSP's ``resources/`` (archive or folder), without extracting it
    ('unknown' when they cannot be read)."""
    try:
        found = set()
        if Path(ssp).is_dir():
            for path in sorted((Path(ssp) / "resources").glob("*.fmu")):
                with zipfile.ZipFile(path) as fmu:
                    found.add(_fmu_is_python(fmu))
        else:
            with zipfile.ZipFile(ssp) as archive:
                for name in archive.namelist():
                    if name.startswith("resources/") and name.endswith(".fmu"):
                        with zipfile.ZipFile(io.BytesIO(archive.read(name))) as fmu:
                            found.add(_fmu_is_python(fmu))
        return _flavour(found)
    except (OSError, KeyError, zipfile.BadZipFile):
        return "unknown"


def _flavour(python: set[bool]) -> str:
    if not python:
        return "unknown"
    if python == {True}:
        return "python"
    if python == {False}:
        return "native"
    return "mixed"
