"""Where fdsc reads and writes files: the build folder, the FMUs and the SSP in it, the installed sources.

``build/`` is relative to the working directory, so ``fdsc build`` writes ``./build/`` wherever it runs (the
repository root under ``make``, any empty folder after ``pip install``). The sources fdsc needs at run time
(the SSP's ``SystemStructure.ssd`` and ``*.ssv``, the packages bundled into the FMUs) are found through the
installed packages, never through the repository layout.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Iterable
from pathlib import Path

from .errors import MissingFileError

BUILD_DIR = Path("build").absolute()
"""Default output folder of ``fdsc build`` and input folder of the other commands: ``build/`` in the working
directory (as it is when cosim is imported)."""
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
DRIVING_NATIVE_SSP_NAME = "DrivingSimulatorNative.ssp"
"""The driving simulator's SSP with the native FMUs."""
DEFAULT_SSP = BUILD_DIR / SSP_NAME
"""The SSP archive ``fdsc build`` writes and ``fdsc run``, ``fdsc sweep`` and ``fdsc validate`` pick up."""
SSD_NAME = "SystemStructure.ssd"
SSP_SOURCES_PACKAGE = "cosim.ssp_sources"
"""The repository's ``ssp/`` folder, installed as package data under this name (see pyproject.toml)."""


def ssp_source_dir() -> Path:
    """The SSP sources: ``SystemStructure.ssd`` and the parameter sets ``*.ssv``.

    Installed, they are the package data ``cosim.ssp_sources``; in a source checkout that is not installed,
    the ``ssp/`` folder beside the ``cosim`` package.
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


def require_fmus(
    folder: Path | str, stems: Iterable[str], error: type[Exception] = MissingFileError
) -> dict[str, Path]:
    """``{stem: folder/stem.fmu}``, or ``error`` naming the first FMU that is missing (build them first)."""
    folder = Path(folder)
    paths = {stem: folder / f"{stem}.fmu" for stem in stems}
    for path in paths.values():
        if not path.is_file():
            raise error(f"{path} is missing: run 'fdsc build' first")
    return paths
