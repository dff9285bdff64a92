"""Misuse of the FMI call sequence, parameter validation, state of every FMU, concurrency, real-time pacing."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from fmi_helpers import Slave

from cosim.master import simulate
from cosim.results import read_csv
from fdsc_apps.scenario import paper_system
from fmu_export.recipes import FMU_NAMES

FMUS = FMU_NAMES


@pytest.mark.parametrize("fmu", FMUS)
def test_call_sequence_misuse_is_answered_with_an_error(fmu_dir, fmu) -> None:
    with Slave(fmu_dir / f"{fmu}.fmu", initialize=False) as s:
        assert s.step() == 2 and "fmi2DoStep is not allowed in instantiated" in s.errors()
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        assert s.step() == 2 and "not allowed in initialization mode" in s.errors()
        s.fmu.exitInitializationMode()
        assert s.step(-1e-3) == 2 and "must be > 0 s and finite, got -0.001" in s.errors()
        assert s.step(float("nan")) == 2
        s.t = 1.0
        assert s.step() == 2 and "does not continue the FMU's time 0.0 s" in s.errors()
        s.t = 0.0
        assert s.step() == 0
        output = next(v for v in s.md.modelVariables if v.causality == "output" and v.type == "Real")
        s.messages.clear()
        s.fmu.setReal([output.valueReference], [1.0])
        assert f"{output.name} is an output and cannot be set" in s.errors()
        fixed = next(v for v in s.md.modelVariables if v.causality == "parameter" and v.type == "Real")
        s.messages.clear()
        s.fmu.setReal([fixed.valueReference], [1.0])
        assert f"{fixed.name} is a fixed parameter and cannot be set in step mode" in s.errors()
        s.fmu.terminate()
        s.messages.clear()
        assert s.step() == 2 and "not allowed in terminated" in s.errors()
        s.fmu.setReal([fixed.valueReference], [2.0])
        assert "after fmi2Terminate" in s.errors()


PLANT_INVALID = [
    ("m_p", 0.0, "m_p must be > 0 kg, got 0.0"),
    ("m_2", -1.0, "m_2 must be > 0 kg"),
    ("I_px", 0.0, "I_px must be > 0 kg.m2"),
    ("I_gamma0", -5.0, "I_gamma0 must be > 0"),
    ("a", 0.0, "a must be > 0 m, got 0.0"),
    ("a", 0.05, "a = 0.05 m is too small for the stroke"),
    ("l_min", 0.9, "l_min must be < l_max"),
    ("m_h", -1.0, "m_h must be >= 0 kg, got -1.0"),
    ("I_hx", -1.0, "I_hx must be >= 0"),
    ("rtol", 0.0, "rtol must be > 0"),
    ("atol", -1e-9, "atol must be > 0"),
    ("F_max", 0.0, "F_max must be > 0 N"),
    ("integrator", 7, "integrator must be one of [0, 1], got 7"),
]
CONTROLLER_INVALID = [
    ("k1", 0.0, "k1 must be > 0 1/s, got 0.0"),
    ("tau", -0.09, "tau must be > 0 s"),
    ("eps", 0.0, "eps must be > 0"),
    ("k2", -1.0, "k2 must be >= 0"),
    ("delta_l", 0.0, "delta_l"),
    ("m_p", -30.0, "m_p must be > 0 kg"),
    ("nominal_model", 5, "nominal_model must be 0 (reduced) or 1 (exact), got 5"),
    ("F_max", -1.0, "F_max must be > 0 N"),
]
REFERENCE_INVALID = [
    ("profile", 9, "profile must be 0 (sinusoids), 1 (steps) or 2 (table), got 9"),
    ("step_period", 0.0, "step_period must be > 0 s"),
    ("profile", 2, "table_file must name a CSV file when profile = 2"),
]


@pytest.mark.parametrize(
    "fmu,name,value,message",
    [("Platform4DOF", *c) for c in PLANT_INVALID]
    + [("FuzzyDSCController", *c) for c in CONTROLLER_INVALID]
    + [("MotionReference", *c) for c in REFERENCE_INVALID],
)
def test_invalid_parameters_are_rejected_with_name_and_value(fmu_dir, fmu, name, value, message) -> None:
    with Slave(fmu_dir / f"{fmu}.fmu", start={name: value}) as s:
        assert message in s.errors()
        assert s.step() == 2


def test_reference_state_round_trip(fmu_dir) -> None:
    with Slave(fmu_dir / "MotionReference.fmu", start={"pz_amplitude": 0.3}) as s:
        for _ in range(1500):
            s.step()
        blob = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
        t = s.t
        first = []
        for _ in range(2000):
            s.step()
            first.append(s.get("pz_ref", "dgamma_ref", "workspace_violations"))
    with Slave(fmu_dir / "MotionReference.fmu", name="copy", start={"pz_amplitude": 0.3}) as s:
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
        s.t = t
        again = []
        for _ in range(2000):
            s.step()
            again.append(s.get("pz_ref", "dgamma_ref", "workspace_violations"))
    assert again == first
    assert first[-1][2] > first[0][2]  # the violation counter is part of the state and keeps counting


def test_two_cosimulations_in_two_threads_match_sequential_runs(fmu_dir) -> None:
    sequential = [simulate(paper_system(fmu_dir, use_fuzzy=f), stop_time=1.0).rows for f in (True, False)]
    results: dict[bool, np.ndarray] = {}
    errors: list[BaseException] = []

    def worker(use_fuzzy: bool) -> None:
        try:
            results[use_fuzzy] = simulate(paper_system(fmu_dir, use_fuzzy=use_fuzzy), stop_time=1.0).rows
        except BaseException as exc:  # noqa: BLE001 - reported by the main thread
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(f,)) for f in (True, False)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert not errors
    np.testing.assert_array_equal(results[True], sequential[0])
    np.testing.assert_array_equal(results[False], sequential[1])


def test_two_processes_at_once_match_one_at_a_time(fmu_dir, tmp_path) -> None:
    script = (
        "import sys; from fdsc_apps.scenario import paper_system; from cosim.master import simulate; "
        "simulate(paper_system(sys.argv[1], use_fuzzy=sys.argv[2] == '1'), stop_time=1.0, "
        "output=sys.argv[3])"
    )
    procs = [
        subprocess.Popen([sys.executable, "-c", script, str(fmu_dir), flag, str(tmp_path / f"p{flag}.csv")])
        for flag in ("1", "0")
    ]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    for flag in ("1", "0"):
        alone = simulate(paper_system(fmu_dir, use_fuzzy=flag == "1"), stop_time=1.0)
        np.testing.assert_array_equal(read_csv(tmp_path / f"p{flag}.csv").rows, alone.rows)


@pytest.mark.slow  # paced to the wall clock
def test_real_time_pacing_within_five_percent(tmp_path_factory) -> None:
    """Pacing holds the wall clock to simulated time (and 4x faster); the native FMUs run ~50x faster than
    real time, so the test measures the pacing, not whether a loaded machine keeps up with Python FMUs."""
    from native_fmu_helpers import build_native

    fmu_dir = build_native()
    started = time.perf_counter()
    result = simulate(paper_system(fmu_dir), stop_time=2.0, real_time=True)
    wall = time.perf_counter() - started
    assert result.statistics["wall_time_s"] == pytest.approx(2.0, rel=0.05)
    assert wall == pytest.approx(2.0, rel=0.05) or wall < 2.1 + 0.5  # set-up (extracting FMUs) comes on top
    assert "overruns" in result.statistics and result.statistics["worst_lateness_s"] >= 0.0
    fast = simulate(paper_system(fmu_dir), stop_time=2.0, real_time=True, speed=4.0)
    assert fast.statistics["wall_time_s"] == pytest.approx(0.5, rel=0.1)
