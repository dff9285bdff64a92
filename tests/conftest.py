"""Shared fixtures: the project's FMU sets, each built once (tests/builds.py caches them by content across
pytest-xdist workers and runs). The sets are read-only: a test that changes one fails the run."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import builds
import pytest


@pytest.fixture(scope="session", autouse=True)
def _sets_stay_unchanged() -> Iterator[None]:
    """Fail the run when a test wrote into a shared FMU set (it must copy the set into tmp_path first)."""
    yield
    changed = builds.check_unchanged()
    assert not changed, f"tests changed the shared FMU sets {changed}; copy a set before changing it"


@pytest.fixture(scope="session")
def fmu_dir() -> Path:
    """The pythonfmu FMUs: Platform4DOF, FuzzyDSCController, MotionReference, VehicleManoeuvre, MotionCueing."""
    return builds.python_fmus()


@pytest.fixture(scope="session")
def native_dir() -> Path:
    """The native FMI 2.0 FMUs (no tables embedded)."""
    return builds.native_fmus()


@pytest.fixture(scope="session")
def fmi3_dir() -> Path:
    """The native FMI 3.0 FMUs (no tables embedded)."""
    return builds.native_fmus(fmi_version="3.0")


@pytest.fixture(scope="session")
def sanitized_native_dir() -> Path:
    """The native FMI 2.0 FMUs compiled with AddressSanitizer and UndefinedBehaviorSanitizer."""
    return builds.native_fmus(builds.SANITIZE)


@pytest.fixture(scope="session")
def built() -> Path:
    """What ``fdsc build`` writes (every flavour, tables embedded, the SSPs, the compiled loop)."""
    return builds.build_tree()
