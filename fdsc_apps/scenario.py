"""The paper's closed loop as a :class:`~cosim.system.System`: reference -> controller -> plant -> controller.

The loop is defined once, in the SSP source ``ssp/SystemStructure.ssd`` (installed as package data): its
components and connections are read from there, so the SSP that other tools load (libcosim, fmpy) and the
system the master runs without an SSP (:func:`paper_system`, the container FMU) cannot drift apart.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cosim.paths import SSD_NAME
from cosim.ssp import read_loop
from cosim.sweep import FolderSystem
from cosim.system import System
from fmu_export.paths import FMU_DIR, ssp_source_dir

COMPONENTS, CONNECTIONS = read_loop(ssp_source_dir() / SSD_NAME)
"""(instance, FMU file stem) of the loop in the SSD's order (reference, plant, controller: the plant before
the controller, see ssp/README.md), and every connection as (source, target) in dependency order
(reference -> controller, plant -> controller, controller -> plant), as in the SSD."""

FMU_STEMS = tuple(stem for _, stem in COMPONENTS)
"""The FMUs the loop needs."""

PAPER_FOLDER = FolderSystem("paper", f"{__name__}:paper_system", FMU_STEMS, str(FMU_DIR))
"""A sweep of the paper loop built from a folder of FMUs (default ``build/fmus``): :func:`paper_system`."""

ERROR_COLUMNS = ("controller.e_l1", "controller.e_l2", "controller.e_l3", "controller.e_gamma")


def paper_system(
    fmu_dir: Path | str = FMU_DIR,
    use_fuzzy: bool = True,
    parameters: dict[str, Any] | None = None,
    name: str = "FuzzyDSCPlatform",
) -> System:
    """The three FMUs of ``fmu_dir`` connected as in the paper; ``parameters``: {'instance.var': value}."""
    fmu_dir = Path(fmu_dir)
    system = System(name)
    for instance, stem in COMPONENTS:
        system.add(instance, fmu_dir / f"{stem}.fmu")
    system.set("controller.use_fuzzy", bool(use_fuzzy))
    for source, target in CONNECTIONS:
        system.connect(source, target)
    for key, value in (parameters or {}).items():
        system.set(key, value)
    return system
