"""Package discovery for setuptools (the rest of the configuration is in pyproject.toml).

Every package is found (an FMU package is any ``*_fmu`` folder with an ``__init__.py``, so a new FMU needs
no entry here); the C sources of each ``native/`` folder (and its subfolders) and the SSP sources ``ssp/``
(installed as the package data ``fmu_export.ssp_sources``) are data packages, declared so that setuptools
ships them without a warning. This file exists because setuptools reads either a package list or package
discovery from pyproject.toml, never discovery plus one mapped folder.
"""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGES = find_packages(
    include=["*_fmu", "fmu_support", "cosim", "cosim.*", "fmu_export", "fdsc_apps", "fdsc"]
)
DATA_PACKAGES = [
    ".".join(folder.parts)
    for package in PACKAGES
    for folder in sorted(Path(*package.split(".")).glob("native/**/"))
    if folder.is_dir() and "__pycache__" not in folder.parts
]
"""Folders of C sources below a package (no ``__init__.py``): package data of the FMU they belong to.
Found below the packages only, never by a pattern over the tree (an in-tree ``build/lib`` would match)."""

setup(
    packages=[*PACKAGES, *DATA_PACKAGES, "fmu_export.ssp_sources", "fmu_export.ssp_sources.driving"],
    package_dir={"fmu_export.ssp_sources": "ssp"},
)
