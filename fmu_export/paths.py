"""Where the project's build puts things: the FMU folders and SSPs in ``build/``, the installed SSP sources.

``build/`` is relative to the working directory (:data:`cosim.paths.BUILD_DIR`), so ``fdsc build`` writes
``./build/`` wherever it runs (the repository root under ``make``, any empty folder after ``pip install``).
The sources the build needs (the SSP's ``SystemStructure.ssd`` and ``*.ssv``, the packages bundled into the
FMUs) are found through the installed packages, never through the repository layout.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from cosim.errors import MissingFileError
from cosim.paths import BUILD_DIR, SSD_NAME

FMU_DIR = BUILD_DIR / "fmus"
"""Where ``fdsc build`` puts the FMUs."""
NATIVE_FMU_DIR = BUILD_DIR / "fmus-native"
"""Where ``fdsc build`` puts the native (C) flavour of the FMUs."""
NATIVE_FMI3_FMU_DIR = BUILD_DIR / "fmus-fmi3"
"""Where ``fdsc build`` puts the native flavour as FMI 3.0 FMUs."""
SSP_NAME = "FuzzyDSCPlatform.ssp"
NATIVE_SSP_NAME = "FuzzyDSCPlatformNative.ssp"
FMI3_SSP_NAME = "FuzzyDSCPlatformFMI3.ssp"
"""The SSP of the FMI 3.0 native FMUs (the same SSD and sets as the others)."""
DRIVING_SSP_NAME = "DrivingSimulator.ssp"
"""The driving simulator's SSP (``ssp/driving/``) with the Python FMUs."""
DRIVING_NATIVE_SSP_NAME = "DrivingSimulatorNative.ssp"
"""The driving simulator's SSP with the native FMUs."""
DEFAULT_SSP = BUILD_DIR / SSP_NAME
"""The SSP archive ``fdsc build`` writes and ``fdsc run``, ``fdsc sweep`` and ``fdsc validate`` pick up."""
SSP_SOURCES_PACKAGE = "fmu_export.ssp_sources"
"""The repository's ``ssp/`` folder, installed as package data under this name (see pyproject.toml)."""
DRIVING_SOURCES = "driving"
"""The driving simulator's SSP sources: a folder of the SSP sources."""


def ssp_source_dir() -> Path:
    """The SSP sources: ``SystemStructure.ssd`` and the parameter sets ``*.ssv``.

    Installed, they are the package data ``fmu_export.ssp_sources``; in a source checkout that is not
    installed, the ``ssp/`` folder beside the ``fmu_export`` package.
    """
    try:
        folder = importlib.resources.files(SSP_SOURCES_PACKAGE)
    except ModuleNotFoundError:
        folder = None
    if isinstance(folder, Path) and (folder / SSD_NAME).is_file():
        return folder
    checkout = Path(__file__).resolve().parent.parent / "ssp"
    if (checkout / SSD_NAME).is_file():
        return checkout
    raise MissingFileError(
        f"the SSP sources ({SSD_NAME}, *.ssv) are not installed: neither the package data "
        f"{SSP_SOURCES_PACKAGE} nor {checkout} holds {SSD_NAME}; reinstall fdsc"
    )


def driving_source_dir() -> Path:
    """The driving simulator's SSP sources (``ssp/driving/``: its SSD and parameter sets)."""
    folder = ssp_source_dir() / DRIVING_SOURCES
    if not (folder / SSD_NAME).is_file():
        raise MissingFileError(f"{folder / SSD_NAME} is missing: the driving simulator's SSP source")
    return folder
