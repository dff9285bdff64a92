"""Every native FMU (each recipe's) built with AddressSanitizer and UndefinedBehaviorSanitizer under the
hypothesis fuzzing of tests/test_fuzzing.py, scaled to 10 000 cases per FMU: 0 findings (any sanitizer report aborts the
process; the FMI oracle is native_fmu_helpers.fuzz). The Python process loads libasan first (LD_PRELOAD);
leak detection is off there (the interpreter's own allocations), leaks are valgrind's job
(test_native_fmus_hosts.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmu_export.recipes import FMU_NAMES

CASES = 10_000
HELPER = Path(__file__).parent / "native_fmu_helpers.py"


def sanitizer_runtime() -> str:
    path = subprocess.run(
        ["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True
    ).stdout.strip()
    if not path or not os.path.isabs(path) or not os.path.exists(path):
        pytest.skip(f"gcc has no AddressSanitizer runtime (gcc -print-file-name=libasan.so gave {path!r})")
    return path


MIN_CASES = {"VehicleManoeuvre": 1000, "MotionCueing": 1000}
"""Cases that must run, and cases that must be refused (a step or the initialization), per FMU (default 500)."""


@pytest.mark.slow
@pytest.mark.outside_tool
@pytest.mark.parametrize("fmu", FMU_NAMES)
def test_sanitized_native_fmus_survive_the_fuzzing(sanitized_native_dir, fmu) -> None:
    sanitized_dir = sanitized_native_dir
    with zipfile.ZipFile(sanitized_dir / f"{fmu}.fmu") as archive:
        binary = archive.read(f"binaries/linux64/{fmu}.so")
    assert b"__asan_report" in binary and b"__ubsan_handle" in binary  # the sanitizers are compiled in
    env = {
        **os.environ,
        "LD_PRELOAD": sanitizer_runtime(),
        "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1",
        "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1",
        "PYTHONPATH": os.pathsep.join([str(HELPER.parent), str(HELPER.parent.parent)]),
    }
    done = subprocess.run(
        [sys.executable, str(HELPER), "fuzz", str(sanitized_dir / f"{fmu}.fmu"), str(CASES)],
        capture_output=True,
        text=True,
        env=env,
        timeout=3000,
    )
    assert done.returncode == 0, done.stderr[-6000:]
    assert "ERROR: AddressSanitizer" not in done.stderr and "runtime error:" not in done.stderr, done.stderr[
        -6000:
    ]
    counts = json.loads(done.stdout.strip().splitlines()[-1])
    print(f"{fmu}: {counts}")
    assert counts["cases"] >= CASES and counts["state round trips"] == counts["cases"]
    least = MIN_CASES.get(fmu, 500)
    assert counts["cases that ran"] > least
    assert counts.get("cases with a refused step", 0) + counts.get("failed initializations", 0) > least
