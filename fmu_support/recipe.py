"""What the exporter needs to build one FMU, declared by the FMU's own package (its ``recipe.py``).

An FMU package lists its FMUs as :class:`FmuRecipe` objects in ``<package>/recipe.py:RECIPES`` and
registers that tuple once, in pyproject.toml's entry-point group ``fdsc.fmus``; the exporter
(:mod:`fmu_export.recipes`) reads the group and builds every flavour (pythonfmu, native FMI 2.0 and 3.0) from
the same recipe. Not bundled into the FMUs: no slave imports it.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from fmu_support.variables import FmuTable

ROOT = Path(__file__).resolve().parent.parent
"""The folder that holds the packages (the repository in a checkout, site-packages when installed)."""
FMI_LAYER = Path(__file__).resolve().parent / "native"
"""The shared C FMI layer (``fmu_support/native``): every native FMU is its model over these files."""
LAYER_SOURCES = ("fdsc_repr.c", "fdsc_instance.c", "fmi2Functions.c")
LAYER_HEADERS = ("fdsc_fp.h", "fdsc_repr.h", "fdsc_instance.h")


def layer_sources(fmi_version: str = "2.0") -> tuple[str, ...]:
    """The shared layer's C files for an FMI version (fmi2Functions.c or fmi3Functions.c)."""
    if fmi_version not in ("2.0", "3.0"):
        raise ValueError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    return LAYER_SOURCES if fmi_version == "2.0" else (*LAYER_SOURCES[:-1], "fmi3Functions.c")


@dataclass(frozen=True)
class FmuRecipe:
    """One FMU: its model identifier, pythonfmu slave script, the packages it imports from, its variable
    table and the C sources of its native core and adapter."""

    name: str
    """The model identifier (``<name>.fmu``)."""
    script: Path
    """The pythonfmu slave script."""
    packages: tuple[str, ...]
    """The packages whose modules the slave may import (bundled into the FMU's ``resources/``)."""
    table: str | FmuTable
    """The FmuTable, or where to import it from (``module:attribute``)."""
    sources: tuple[str, ...]
    """C files relative to :data:`ROOT` (the layer's files are added); their folders' headers go too."""
    resources: tuple[str, ...] = ()
    """Files relative to :data:`ROOT` that every flavour carries in ``resources/``."""
    carries_tables: bool = False
    """The FMU's ``resources/`` also carries the build's reference tables (its ``table_file`` names them)."""

    def load_table(self) -> FmuTable:
        """The FmuTable of :attr:`table` (imported when it is named)."""
        if isinstance(self.table, FmuTable):
            return self.table
        module, attribute = self.table.split(":")
        return getattr(importlib.import_module(module), attribute)

    def resource_paths(self) -> list[Path]:
        """The files of :attr:`resources`."""
        return [ROOT / name for name in self.resources]

    def source_paths(self, fmi_version: str = "2.0") -> list[Path]:
        """Every C source and header that goes into ``sources/``, layer first, without duplicates."""
        files = [FMI_LAYER / name for name in LAYER_HEADERS]
        files += [FMI_LAYER / s for s in layer_sources(fmi_version)]
        folders: list[Path] = []
        for source in self.sources:
            path = ROOT / source
            files.append(path)
            if path.parent not in folders:
                folders.append(path.parent)
        for folder in folders:
            files += sorted(folder.glob("*.h"))
        unique: list[Path] = []
        for path in files:
            if path not in unique:
                unique.append(path)
        names = [p.name for p in unique]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"{self.name}: sources/ is flat, but these names occur twice: {duplicates}")
        return unique
