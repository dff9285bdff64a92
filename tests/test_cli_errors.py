"""One error for one mistake: ``fdsc run`` fed bad values, bad SSPs and failing FMUs prints the error that
caused it and where its rows are, and nothing else (the whole stderr is asserted), on every flavour; the
clean-up follows the FMI 2.0 and 3.0 state machines (terminate only from step mode), so no FMU complains
about a call in the wrong state."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from native_fmu_helpers import PITCH_FAILURE

from cosim.instance import INITIALIZATION, INSTANTIATED, NOT_INSTANTIATED, STEPPING, TERMINATED, open_instance
from cosim.master import MasterError, simulate
from cosim.ssp import load_ssp

SSPS = {
    "python": ("FuzzyDSCPlatform.ssp", "fmi2"),
    "native": ("FuzzyDSCPlatformNative.ssp", "fmi2"),
    "fmi3": ("FuzzyDSCPlatformFMI3.ssp", "fmi3"),
}


def fdsc_run(ssp: Path, folder: Path, *args: str) -> tuple[int, list[str]]:
    """``fdsc run`` in a fresh interpreter in ``folder``: exit code and the lines of stderr."""
    command = [sys.executable, "-m", "fdsc", "run", str(ssp), "-o", "out.csv", *args]
    done = subprocess.run(command, cwd=folder, capture_output=True, text=True, timeout=120)
    return done.returncode, done.stderr.splitlines()


@pytest.mark.parametrize("flavour", SSPS)
def test_a_bad_set_value_gives_its_error_and_nothing_else(built, tmp_path, flavour) -> None:
    code, err = fdsc_run(built / SSPS[flavour][0], tmp_path, "--stop-time", "0.01", "--set", "plant.m_h=nan")
    assert (code, err) == (1, ["fdsc run: error: plant.m_h: 'nan' is not a valid Real value"])


@pytest.mark.parametrize("flavour", SSPS)
def test_a_parameter_that_fails_the_initialization_gives_its_error_and_the_rows(
    built, tmp_path, flavour
) -> None:
    api = SSPS[flavour][1]
    code, err = fdsc_run(
        built / SSPS[flavour][0], tmp_path, "--stop-time", "0.1", "--set", "controller.k1=-5"
    )
    what = "returned ok, but it logged an error" if flavour == "python" else "returned error"
    getter = "fmi2GetReal" if api == "fmi2" else "fmi3GetFloat64"
    assert code == 1
    assert err == [
        f"fdsc run: error: controller: {getter} {what} at t = 0 s: computing the initial outputs of controller "
        "failed: k1 must be > 0 1/s, got -5.0",
        f"fdsc run: the 0 rows computed before the failure are in {'out.csv'}",
    ]


@pytest.mark.parametrize("flavour", SSPS)
def test_a_step_the_plant_refuses_gives_the_warning_the_user_caused_the_error_and_the_rows(
    built, tmp_path, flavour
) -> None:
    api = SSPS[flavour][1]
    sets = [arg for name, value in PITCH_FAILURE.items() for arg in ("--set", f"{name}={value}")]
    code, err = fdsc_run(built / SSPS[flavour][0], tmp_path, "--stop-time", "5", *sets)
    assert code == 1 and len(err) == 3, err
    assert err[0].startswith("WARNING cosim.fmu: [reference] reference pose at t = 0.135 s")  # the amplitudes
    assert err[1].startswith(
        f"fdsc run: error: plant: {api}DoStep returned discard at t = 1.455 s: step from"
    )
    assert err[1].endswith("describe no pitch angle for a=0.5 m")
    assert err[2] == "fdsc run: the 1456 rows computed before the failure are in out.csv"
    assert len((tmp_path / "out.csv").read_text().splitlines()) == 1457  # the header and the 1456 rows


def test_an_ssp_that_is_no_archive_gives_one_line(tmp_path) -> None:
    bad = tmp_path / "bad.ssp"
    bad.write_text("this is not a zip archive\n")
    code, err = fdsc_run(bad, tmp_path, "--stop-time", "0.01")
    assert code == 1 and len(err) == 1 and err[0].startswith("fdsc run: error: ") and "bad.ssp" in err[0], err


@pytest.mark.parametrize("flavour", SSPS)
def test_the_clean_up_terminates_only_from_step_mode(built, flavour) -> None:
    """The instance's FMI state through a run that fails in initialization mode: no fmi2Terminate /
    fmi3Terminate is called there (the FMUs would log 'not allowed'); after a finished run, from step mode."""
    system = load_ssp(built / SSPS[flavour][0])
    system.components["controller"].parameters["k1"] = -5.0
    with pytest.raises(MasterError):
        simulate(system, stop_time=0.01)
    path = system.components["plant"].fmu
    instance = open_instance(path, "plant")
    try:
        assert instance.mode == NOT_INSTANTIATED
        instance.begin(0.0)
        assert instance.mode == INSTANTIATED
        instance.terminate()  # not allowed here: nothing is called
        assert instance.mode == INSTANTIATED and not instance.errors()
        instance.enter_initialization(0.0, 1.0)
        assert instance.mode == INITIALIZATION
        instance.terminate()
        assert instance.mode == INITIALIZATION and not instance.errors()
        instance.exit_initialization(0.0)
        assert instance.mode == STEPPING
        instance.terminate()
        assert instance.mode == TERMINATED and not instance.errors()
    finally:
        instance.close()
    assert instance.mode == NOT_INSTANTIATED
