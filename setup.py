"""Package discovery for setuptools (the rest of the configuration is in pyproject.toml).

Every package is found (an FMU package is any ``*_fmu`` folder with an ``__init__.py``, so a new FMU needs
no entry here); the SSP sources ``ssp/`` install as the package data ``fmu_export.ssp_sources``. This file
exists because setuptools reads either a package list or package discovery from pyproject.toml, never
discovery plus one mapped folder.
"""

from setuptools import find_packages, setup

PACKAGES = ["*_fmu", "fmu_support", "cosim", "cosim.*", "fmu_export", "fdsc_apps", "fdsc"]

setup(
    packages=[*find_packages(include=PACKAGES), "fmu_export.ssp_sources"],
    package_dir={"fmu_export.ssp_sources": "ssp"},
)
