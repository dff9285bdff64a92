"""Package discovery for setuptools (the rest of the configuration is in pyproject.toml).

Every package is found (an FMU package is any ``*_fmu`` folder with an ``__init__.py``, so a new FMU needs
no entry here); the C sources of each ``native/`` folder and the SSP sources ``ssp/`` (installed as the
package data ``fmu_export.ssp_sources``) are data packages, declared so that setuptools ships them without a
warning. This file exists because setuptools reads either a package list or package discovery from
pyproject.toml, never discovery plus one mapped folder.
"""

from setuptools import find_namespace_packages, find_packages, setup

PACKAGES = ["*_fmu", "fmu_support", "cosim", "cosim.*", "fmu_export", "fdsc_apps", "fdsc"]
DATA_PACKAGES = ["*_fmu.native", "fmu_support.native"]
"""Folders of C sources (no ``__init__.py``): package data of the FMU they belong to."""
NOT_PACKAGES = ["build", "build.*", "dist", "dist.*"]
"""setuptools' own output folders: ``*`` matches dots, so ``*_fmu.native`` would also find the copies in
``build/lib/`` that an in-tree ``pip install .`` leaves behind, and a later wheel would ship them."""

setup(
    packages=[
        *find_packages(include=PACKAGES, exclude=NOT_PACKAGES),
        *find_namespace_packages(include=DATA_PACKAGES, exclude=NOT_PACKAGES),
        "fmu_export.ssp_sources",
        "fmu_export.ssp_sources.driving",
    ],
    package_dir={"fmu_export.ssp_sources": "ssp"},
)
