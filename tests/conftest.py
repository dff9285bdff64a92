"""Shared fixtures: the project's FMUs, built once per test session into a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmu_export.build import build_fmus


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding freshly built Platform4DOF.fmu, FuzzyDSCController.fmu and MotionReference.fmu."""
    dest = tmp_path_factory.mktemp("fmus")
    build_fmus(dest)
    return dest
