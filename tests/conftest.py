"""Shared fixtures: the project's FMUs, built once per test session into a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.build import build_fmus


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding freshly built Platform4DOF.fmu, FuzzyDSCController.fmu and MotionReference.fmu."""
    dest = tmp_path_factory.mktemp("fmus")
    build_fmus(dest)
    return dest


_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _EXIT_STATUS.append(int(exitstatus))


def pytest_unconfigure(config: pytest.Config) -> None:
    """Leave without interpreter finalization once pytest has reported everything.

    A process that loaded and unloaded pythonfmu FMU binaries many times (fmpy's freeInstance also dlcloses
    them) occasionally aborts during interpreter shutdown with glibc's "corrupted double-linked list",
    after all results are written (bench/plant_step.py: 2 of about 20 runs). The suite's verdict is final by
    now, so it exits with it directly rather than let that teardown turn a pass into a crash.
    """
    import os
    import sys

    if _EXIT_STATUS and os.environ.get("FDSC_PYTEST_NORMAL_EXIT") != "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS[-1])
