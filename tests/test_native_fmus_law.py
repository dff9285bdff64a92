"""The native FMUs with the observer DSC (control_law = 1) and the plant's sensor noise, against the Python FMUs.

Closed loops of the three FMUs run by our master on both flavours give every recorded output bit for bit
(load estimates and noisy measurements included); FMU state save, restore and serialization reproduce the
noise sequence and the observer state; the refusals (parameters at initialization: fmi2Error, steps:
fmi2Discard) log the Python flavour's words. The same style as tests/test_native_fmus.py (NativeSlave on
both flavours, messages compared as lists).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from native_fmu_helpers import DISCARD, ERROR, FMUS, OK, Library, NativeSlave, libraries

from controller_fmu.observer_dsc import improved_parameters
from cosim.master import simulate
from fdsc_apps.scenario import paper_system

MEASURED = ("l1", "l2", "l3", "gamma", "dl1", "dl2", "dl3", "dgamma")
POSE = ("pz", "alpha", "beta")
D_HAT = ("d_hat1", "d_hat2", "d_hat3", "d_hat4")
NOISE = {"noise_l": 1e-5, "noise_dl": 1e-3, "noise_gamma": 1e-5, "noise_dgamma": 1e-3}
HOLD = (10.0 + 30.0 / 3.0) * 9.8 + 900.0 / 3.0  # robot gravity plus a third of the person per leg [N]
OBSERVER = {f"controller.{k}": v for k, v in improved_parameters().items()}


@pytest.fixture(scope="module")
def libs(native_dir):
    yield from libraries(Library, native_dir, FMUS)


@pytest.fixture(scope="module")
def py_libs(fmu_dir):
    yield from libraries(Library, fmu_dir, FMUS)


# ---------------------------------------------------------------------------------------------- closed loops
LOOPS = {
    # name: (parameters, stop time [s])
    "observer DSC, paper scenario, sensor noise": (
        OBSERVER | {f"plant.{k}": v for k, v in NOISE.items()} | {"plant.noise_seed": 7},
        10.0,
    ),
    "observer DSC, exact nominal model, 1500 N off centre, F_dist, saturation, noise": (
        OBSERVER
        | {
            "controller.nominal_model": 1,
            "controller.F_max": 700.0,
            "controller.observer_bandwidth_gamma": 25.0,
        }
        | {"plant.m_h": 1500.0 / 9.8, "plant.x_h": 0.05, "plant.y_h": -0.05, "plant.F_dist": 200.0}
        | {"plant.noise_l": 1e-4, "plant.noise_dgamma": 1e-2, "plant.noise_seed": -123456},
        3.0,
    ),
    "paper Fuzzy-DSC with sensor noise": (
        {f"plant.{k}": v for k, v in NOISE.items()} | {"plant.noise_seed": 2**31 - 1},
        2.0,
    ),
}


@pytest.mark.parametrize("case", list(LOOPS))
def test_closed_loops_give_every_output_bit_for_bit(fmu_dir, native_dir, case) -> None:
    """cosim.master.simulate on the Python and on the native FMUs: every recorded column, every step."""
    parameters, stop = LOOPS[case]
    use_fuzzy = parameters.get("controller.use_fuzzy", True)
    results = {
        flavour: simulate(paper_system(folder, use_fuzzy, parameters), stop_time=stop)
        for flavour, folder in (("python", fmu_dir), ("native", native_dir))
    }
    python, native = results["python"], results["native"]
    assert native.columns == python.columns and len(native.columns) > 40
    for name in (*MEASURED, *POSE):
        assert f"plant.{name}" in native.columns
    for name in D_HAT:
        assert f"controller.{name}" in native.columns
    assert native.rows.shape == python.rows.shape == (round(stop * 1000) + 1, len(python.columns))
    assert native.rows.tobytes() == python.rows.tobytes()  # bit for bit, -0.0 and all
    load = native["controller.d_hat1"] + native["controller.d_hat2"] + native["controller.d_hat3"]
    if "controller.F_max" in parameters:  # the legs saturate; the estimate stays within +-F_max
        limit = parameters["controller.F_max"]
        assert np.max(np.abs(native["controller.F1"])) == limit
        assert all(np.max(np.abs(native[f"controller.d_hat{i}"])) <= limit for i in (1, 2, 3))
    elif parameters.get("controller.control_law") == 1:  # the estimate carries the driver (and F_dist)
        carried = 9.8 * parameters.get("plant.m_h", 900.0 / 9.8) + parameters.get("plant.F_dist", 0.0)
        assert abs(load[-1] - carried) < 0.05 * carried
    else:
        assert not load.any()


def test_the_noise_acts_on_the_measured_outputs_only(native_dir) -> None:
    """Against the same run without noise: the measured outputs differ from the first sample on, the pose
    (forward kinematics of the true state) differs only through the closed loop, a step later."""
    parameters, _ = LOOPS["observer DSC, paper scenario, sensor noise"]
    noisy = simulate(paper_system(native_dir, False, parameters), stop_time=0.05)
    clean = simulate(
        paper_system(native_dir, False, {k: v for k, v in parameters.items() if "noise" not in k}),
        stop_time=0.05,
    )
    for name in MEASURED:
        assert noisy[f"plant.{name}"][0] != clean[f"plant.{name}"][0], name
    for name in POSE:
        assert noisy[f"plant.{name}"][0] == clean[f"plant.{name}"][0], name
        assert noisy[f"plant.{name}"][-1] != clean[f"plant.{name}"][-1], name


# ---------------------------------------------------------------------------------------------- state
def _drive_plant(s: NativeSlave, steps: int) -> list[list[float]]:
    rows = []
    for _ in range(steps):
        y = s.get(*MEASURED)
        s.set(
            F1=HOLD + 20000 * (0.5 - y[0]) - 2000 * y[4],
            F2=HOLD + 300 * math.sin(s.t),
            F3=HOLD - 20000 * (y[2] - 0.5) - 2000 * y[6],
            tau_gamma=10.0 * math.sin(3 * s.t) - 50.0 * y[7],
            F_dist=50.0 * math.sin(s.t),
        )
        assert s.step() == OK, s.errors()
        rows.append(s.get(*MEASURED, *POSE, "end_stop_hits"))
    return rows


def _drive_controller(s: NativeSlave, steps: int) -> list[list[float]]:
    rows = []
    for _ in range(steps):
        s.set(l1=0.5 + 0.01 * math.sin(7 * s.t), dl1=0.07 * math.cos(7 * s.t), pz_ref=0.01 * s.t, dl3=0.02)
        assert s.step() == OK, s.errors()
        rows.append(s.get("F1", "F2", "F3", "tau_gamma", "e_l1", *D_HAT))
    return rows


CASES = {
    "Platform4DOF": (NOISE | {"noise_seed": 99, "weight_amplitude": 45.0}, _drive_plant),
    "FuzzyDSCController": (improved_parameters() | {"nominal_model": 1}, _drive_controller),
}


@pytest.mark.parametrize("fmu", list(CASES))
def test_state_restore_reproduces_the_noise_and_the_observer(libs, py_libs, fmu) -> None:
    """Get, set and (de)serialize the FMU state mid-run: the continuation repeats itself exactly, in place
    and in another instance, and equals the Python flavour's continuation."""
    start, drive = CASES[fmu]
    with NativeSlave(libs[fmu], start=start) as s, NativeSlave(py_libs[fmu], start=start) as p:
        assert s.statuses == [OK] * 4, s.errors()
        assert drive(s, 333) == drive(p, 333)
        state, python_state = s.get_state(), p.get_state()
        blob, t = s.serialize(state), s.t
        first = drive(s, 400)
        assert first == drive(p, 400)
        assert len({tuple(row) for row in first}) == len(first)  # it moves (and the noise is drawn)
        assert s.set_state(state) == OK and p.set_state(python_state) == OK
        s.t = p.t = t
        assert drive(s, 400) == first == drive(p, 400)
        assert s.free_state(state) == OK
    with NativeSlave(libs[fmu], name="other", initialize=False) as s:
        status, restored = s.deserialize(blob)
        assert status == OK and s.set_state(restored) == OK
        s.t = t
        assert drive(s, 400) == first
        s.free_state(restored)


def test_without_noise_the_seed_changes_nothing(libs) -> None:
    with (
        NativeSlave(libs["Platform4DOF"], start={"noise_seed": 5}) as a,
        NativeSlave(libs["Platform4DOF"], start={"noise_seed": -5}) as b,
    ):
        assert _drive_plant(a, 300) == _drive_plant(b, 300)
    with (
        NativeSlave(libs["Platform4DOF"], start=NOISE | {"noise_seed": 5}) as a,
        NativeSlave(libs["Platform4DOF"], start=NOISE | {"noise_seed": -5}) as b,
    ):
        assert _drive_plant(a, 10) != _drive_plant(b, 10)


# ---------------------------------------------------------------------------------------------- refusals
INVALID = [
    # (FMU, start values, words of the message)
    (
        "FuzzyDSCController",
        {"control_law": 2},
        "control_law must be 0 (paper DSC / Fuzzy-DSC) or 1 (observer DSC), got 2",
    ),
    ("FuzzyDSCController", {"control_law": -1, "use_fuzzy": False}, "got -1"),
    ("FuzzyDSCController", {"control_law": 1}, "needs use_fuzzy = false, got use_fuzzy = True"),
    (
        "FuzzyDSCController",
        {"control_law": 1, "use_fuzzy": True, "nominal_model": 5},
        "needs use_fuzzy = false",
    ),
    ("FuzzyDSCController", {"observer_bandwidth_l": 0.0}, "observer_bandwidth_l must be > 0 1/s, got 0.0"),
    (
        "FuzzyDSCController",
        {"observer_bandwidth_gamma": -0.0, "control_law": 1, "use_fuzzy": False},
        "got -0.0",
    ),
    ("FuzzyDSCController", {"observer_bandwidth_gamma": -3.0, "k1": -1.0}, "k1 must be > 0 1/s"),
    (
        "FuzzyDSCController",
        {"observer_bandwidth_l": -1.0, "control_law": 7},
        "observer_bandwidth_l must be > 0",
    ),
    (
        "FuzzyDSCController",
        {"control_law": 1, "use_fuzzy": False, "F_max": 0.0},
        "F_max must be > 0 N, got 0.0",
    ),
    ("FuzzyDSCController", {"observer_bandwidth_l": math.nan}, "observer_bandwidth_l = nan 1/s refused"),
    ("Platform4DOF", {"noise_l": -1e-5}, "noise_l must be >= 0 m, got -1e-05"),
    ("Platform4DOF", {"noise_dl": -1.0, "noise_gamma": -1.0}, "noise_dl must be >= 0 m/s, got -1.0"),
    ("Platform4DOF", {"noise_dgamma": -5e-324}, "noise_dgamma must be >= 0 rad/s, got -5e-324"),
    ("Platform4DOF", {"noise_gamma": -1.0, "l1_0": 0.9}, "l1_0 = 0.9 m lies outside the stroke"),
    ("Platform4DOF", {"noise_gamma": -1.0, "dl2_0": math.inf}, "dl2_0 = inf m/s refused"),
    ("Platform4DOF", {"noise_gamma": math.inf}, "noise_gamma = inf rad refused"),
]


@pytest.mark.parametrize("fmu,start,words", INVALID)
def test_invalid_parameters_fail_initialization_with_the_python_words(
    libs, py_libs, fmu, start, words
) -> None:
    with NativeSlave(libs[fmu], start=start) as n, NativeSlave(py_libs[fmu], start=start) as p:
        assert n.statuses[-1] == ERROR and words in n.errors()
        assert n.step() == ERROR and "fmi2DoStep is not allowed in failed" in n.last()[1]
        p.step()
        assert [m for _, m in n.messages] == [m for _, m in p.messages]


def test_a_step_too_long_for_the_observer_is_discarded_with_the_python_words(libs, py_libs) -> None:
    """dt >= 2/L: fmi2Discard, the state kept; the next (shorter) steps continue as in the Python flavour."""
    start = improved_parameters() | {"observer_bandwidth_l": 20.0, "observer_bandwidth_gamma": 50.0}
    with (
        NativeSlave(libs["FuzzyDSCController"], start=start) as n,
        NativeSlave(py_libs["FuzzyDSCController"], start=start) as p,
    ):
        for s in (n, p):
            s.rows = _drive_controller(s, 50)
            s.set(l2=0.51)
            s.statuses = [s.step(0.04), s.step(0.1), s.step(0.039)]
            s.rows += _drive_controller(s, 50)
        assert n.statuses == [DISCARD, DISCARD, OK]
        assert [m for _, m in n.messages] == [m for _, m in p.messages]
        assert n.messages[0][1].endswith(
            "failed: communication step dt = 0.04 s is too long for the disturbance observer (explicit Euler "
            "with observer_bandwidth_gamma = 50.0 1/s is stable only for dt < 2/observer_bandwidth_gamma = "
            "0.04 s)"
        )
        assert "observer_bandwidth_l = 20.0 1/s" in n.messages[1][1]
        assert n.rows == p.rows


def test_an_observer_state_that_would_not_be_finite_is_refused(libs, py_libs) -> None:
    """Extreme but finite inputs (a yaw rate near 3e306, F_max 1e308): z = z_base + dt z_rate overflows;
    the step is discarded with the Python words, the state kept, and both flavours go on alike."""
    start = improved_parameters() | {"F_max": 1e308, "tau_max": 1e308}
    start |= {"observer_bandwidth_l": 1.0, "observer_bandwidth_gamma": 1.0}
    m44 = 50.0 + 7.2  # I_gamma0 + I_pz of the nominal robot: the yaw row of M0
    k2_effective = 50.0 + 7.0 * 7.0 / (2.0 * 0.5)
    rate = 1.66e308 / m44
    start |= {"dgamma": rate, "dgamma_ref": rate + 0.9e308 / (k2_effective * m44)}  # the first evaluation
    with (
        NativeSlave(libs["FuzzyDSCController"], start=start) as n,
        NativeSlave(py_libs["FuzzyDSCController"], start=start) as p,
    ):
        assert n.get("tau_gamma") == p.get("tau_gamma") and n.get("tau_gamma")[0] > 1e307
        for s in (n, p):
            s.statuses = [s.step(0.17), s.step(1e-3), s.step(1e-3)]  # shorter steps keep z finite
            s.outputs = s.get("tau_gamma", "d_hat4", "F1")
        assert n.statuses == [DISCARD, OK, OK]
        assert [m for _, m in n.messages] == [m for _, m in p.messages]
        assert n.messages[0][1].endswith(
            "failed: the controller state z would be [0.0, 0.0, 0.0, inf]; the step is refused"
        )
        assert n.outputs == p.outputs and all(math.isfinite(v) for v in n.outputs)


def test_noise_blob_with_a_zero_generator_is_refused(libs) -> None:
    """A state blob whose generator words are all zero (made to pass the layer's checksum) is refused at
    fmi2SetFMUstate with GaussianSource.set_state's words, as the Python flavour refuses such a state."""
    from test_native_fmus import _forge

    with NativeSlave(libs["Platform4DOF"], start=NOISE | {"noise_seed": 3}) as s:
        _drive_plant(s, 5)
        blob = s.serialize(s.get_state())
        words = b"".join(
            int(w).to_bytes(8, "little") for w in _generator_words(s)
        )  # the four words of FdscGaussianSource, as the model state holds them
        assert blob.count(words) == 1
        status, state = s.deserialize(_forge(blob.replace(words, bytes(32))))
        assert status == OK
        assert s.set_state(state) == ERROR
        assert "noise generator state must not be all zero" in s.last()[1]


def _generator_words(s: NativeSlave) -> list[int]:
    """The generator words after the draws so far, from the Python reference generator."""
    from plant_fmu.noise import GaussianSource

    source = GaussianSource(3)
    for _ in range(8 * 6 // 2):  # 6 publications (initialization + 5 steps) of 8 normals, 2 per pair
        source.uniform()
        source.uniform()
    return source.s


def test_native_controller_publishes_zero_estimates_for_the_paper_law(libs, py_libs) -> None:
    with NativeSlave(libs["FuzzyDSCController"]) as n, NativeSlave(py_libs["FuzzyDSCController"]) as p:
        assert _drive_controller(n, 100) == _drive_controller(p, 100)
        assert n.get(*D_HAT) == p.get(*D_HAT) == [0.0] * 4


def test_a_step_whose_noisy_outputs_overflow_is_discarded_and_undone_in_both(libs, py_libs) -> None:
    """noise_dl = 1e308: a normal sample beyond 1.8 makes a measured rate infinite after the plant has
    stepped; the step is discarded and everything undone (state, generator, time) in both flavours, so
    the same step fails again the same way and the outputs stay those before it."""
    for seed in range(1, 200):
        with (
            NativeSlave(libs["Platform4DOF"], start={"noise_dl": 1e308, "noise_seed": seed}) as n,
            NativeSlave(py_libs["Platform4DOF"], start={"noise_dl": 1e308, "noise_seed": seed}) as p,
        ):
            if n.last() is not None and n.last()[0] >= 3:
                continue  # this seed's first publication overflows: initialization refused
            statuses = {"n": [], "p": []}
            for _ in range(30):
                for key, s in (("n", n), ("p", p)):
                    s.set(F1=HOLD, F2=HOLD, F3=HOLD)
                    statuses[key].append(s.step())
                if statuses["n"][-1] != OK:
                    break
            if statuses["n"][-1] == OK:
                continue  # no overflow in 30 steps for this seed
            assert statuses["n"] == statuses["p"] and statuses["n"][-1] == DISCARD
            before = (n.get(*MEASURED, *POSE), p.get(*MEASURED, *POSE))
            assert before[0] == before[1]
            assert n.step() == p.step() == DISCARD  # undone: the same draws overflow again
            assert [m for _, m in n.messages][-2:] == [m for _, m in p.messages][-2:]
            assert "would be inf" in n.messages[-1][1] or "would be -inf" in n.messages[-1][1]
            assert (n.get(*MEASURED, *POSE), p.get(*MEASURED, *POSE)) == before
            assert n.serialize(n.get_state()) == n.serialize(n.get_state())
            return
    pytest.fail("no seed in 1..199 overflowed after a successful initialization")
