"""The master's generic file conventions: the working build folder, the SSD's name, the FMUs-exist check.

``build/`` is relative to the working directory, so a run finds (and the compiled loop caches its library
in) ``./build/`` wherever it runs. What the project's build writes there (which FMUs, which SSPs) is the
exporter's knowledge (:mod:`fmu_export.paths`), not the master's.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from .errors import MissingFileError

BUILD_DIR = Path("build").absolute()
"""Default build folder: ``build/`` in the working directory (as it is when cosim is imported)."""
SSD_NAME = "SystemStructure.ssd"
"""The system structure's file name in an SSP (SSP 1.0)."""
SWEEP_OUTPUT = Path("results") / "sweep.csv"
"""Default results file of a sweep (relative to the working directory); here so the CLI names it without
importing the sweep runner."""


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
