"""Tests of the observer DSC, the third control law (controller_fmu/observer_dsc.py, control_law = 1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fmi_helpers import Slave

from controller_fmu.dsc import DSCController, DSCGains
from controller_fmu.fuzzy import default_channels
from controller_fmu.observer_dsc import (
    LAW_OBSERVER,
    LAW_PAPER,
    ObserverDSCController,
    ObserverGains,
    improved_parameters,
    make_controller,
)
from controller_fmu.variables import CONTROLLER
from plant_fmu import dynamics
from plant_fmu.parameters import PlatformParameters
from plant_fmu.platform import PlatformSimulator
from plant_fmu.reduced_model import reduced_gravity, reduced_mass_matrix

P = PlatformParameters()
HOME = (P.l0, P.l0, P.l0, 0.0)
ZERO = (0.0, 0.0, 0.0, 0.0)
M0 = np.array(reduced_mass_matrix(P))
D0 = np.array(reduced_gravity(P))


def simulate_nominal(controller, q_ref_of_t, load_of_t, duration: float, dt: float = 1e-3, q0=HOME) -> dict:
    """Closed loop on the controller's nominal model M0 ddq = u - D0 - d(t) (d: the unknown load).

    The command is evaluated at t_k and held over the step, as in the co-simulation; with u and d held the
    acceleration is constant over the step, so the update below is the exact solution.
    """
    m0_inverse = np.linalg.inv(M0)
    q = np.array(q0, dtype=float)
    dq = np.zeros(4)
    steps = round(duration / dt)
    rows: dict[str, list] = {"t": [], "e1": [], "u": [], "d_hat": [], "d": [], "saturated": [], "z": []}
    for k in range(steps + 1):
        t = k * dt
        q_ref, dq_ref = q_ref_of_t(t)
        d = np.array(load_of_t(t), dtype=float)
        out = controller.evaluate(q_ref, dq_ref, q, dq)
        rows["t"].append(t)
        rows["e1"].append(out.e1)
        rows["u"].append(out.u)
        rows["d_hat"].append(getattr(out, "d_hat", ZERO))
        rows["d"].append(d)
        rows["saturated"].append(any(out.saturated))
        rows["z"].append(list(getattr(controller, "_z", None) or ZERO))
        if k == steps:
            break
        a = m0_inverse @ (np.array(out.u) - D0 - d)
        q = q + dq * dt + 0.5 * a * dt * dt
        dq = dq + a * dt
        controller.advance(dt)
    return {key: np.array(value) for key, value in rows.items()}


def set_point(q_ref):
    return lambda t: (q_ref, ZERO)


def constant(load):
    return lambda t: load


# ------------------------------------------------------------------------------------------ parameters


def test_defaults_and_the_tuned_parameter_set() -> None:
    gains = ObserverGains()
    assert gains.bandwidths() == (40.0, 40.0, 40.0, 40.0)
    tuned = improved_parameters()
    assert tuned == {
        "control_law": 1,
        "use_fuzzy": False,
        "observer_bandwidth_l": 40.0,
        "observer_bandwidth_gamma": 40.0,
    }
    for name, value in tuned.items():  # every entry is an FMU parameter of the controller
        assert CONTROLLER[name].causality == "parameter"
        assert type(CONTROLLER[name].start) is type(value) or name == "control_law"
    assert CONTROLLER["control_law"].start == LAW_PAPER  # the default stays the paper's law
    assert CONTROLLER["observer_bandwidth_l"].unit == "1/s"
    assert CONTROLLER["observer_bandwidth_gamma"].unit == "1/s"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"observer_bandwidth_l": 0.0}, "observer_bandwidth_l must be > 0 1/s, got 0.0"),
        ({"observer_bandwidth_l": -40.0}, "observer_bandwidth_l must be > 0 1/s, got -40.0"),
        ({"observer_bandwidth_gamma": 0}, "observer_bandwidth_gamma must be > 0 1/s, got 0"),
        ({"observer_bandwidth_gamma": math.nan}, "observer_bandwidth_gamma must be a finite number, got nan"),
        ({"observer_bandwidth_l": math.inf}, "observer_bandwidth_l must be a finite number, got inf"),
        ({"observer_bandwidth_l": True}, "observer_bandwidth_l must be a finite number, got True"),
        ({"observer_bandwidth_gamma": "40"}, "observer_bandwidth_gamma must be a finite number, got '40'"),
    ],
)
def test_invalid_observer_gains_name_the_value(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ObserverGains(**kwargs)


def test_contradictory_and_unknown_laws_are_refused() -> None:
    with pytest.raises(
        ValueError, match="control_law = 1 .observer DSC. needs use_fuzzy = false, got use_fuzzy = True"
    ):
        make_controller(P, control_law=LAW_OBSERVER, use_fuzzy=True)
    for law in (2, -1, True, 1.0):
        with pytest.raises(ValueError, match=f"control_law must be 0 .* or 1 .*, got {law!r}"):
            make_controller(P, control_law=law, use_fuzzy=False)
    with pytest.raises(TypeError, match="observer must be an ObserverGains"):
        make_controller(P, control_law=LAW_OBSERVER, use_fuzzy=False, observer=(40.0, 40.0))


def test_law_0_is_the_paper_law_unchanged() -> None:
    for use_fuzzy in (False, True):
        built = make_controller(P, DSCGains(), default_channels(), use_fuzzy, control_law=LAW_PAPER)
        assert type(built) is DSCController
        direct = DSCController(P, DSCGains(), default_channels(), use_fuzzy)
        a = simulate_nominal(built, set_point((0.51, 0.5, 0.49, 0.05)), constant((300, 300, 300, 0)), 0.5)
        b = simulate_nominal(direct, set_point((0.51, 0.5, 0.49, 0.05)), constant((300, 300, 300, 0)), 0.5)
        assert a["u"].tobytes() == b["u"].tobytes()
    assert type(make_controller(P, control_law=LAW_OBSERVER, use_fuzzy=False)) is ObserverDSCController


# ------------------------------------------------------------------------------------------ the law by hand


def test_two_evaluations_by_hand() -> None:
    """First call after reset and one advance, every number worked out by hand (L = 40 1/s, G2 gains).

    M0 diagonal 17.93333, off-diagonal 2.53333 (legs), 57.2 (yaw); D0 = 196 N; K2eff = 99 (test_dsc.py).
    Call A: q = (0.51, 0.5, 0.5, 0), dq = 0, reference home at rest. e1 = (0.01, 0, 0, 0),
      xbar2 = x2d = (-0.04, 0, 0, 0), dx2d = 0, s = dq - xbar2 = (0.04, 0, 0, 0) = e2 (x2d = xbar2);
      p = L M0 dq = 0, so z := p = 0 and d_hat = 0; u = D0 - 99 * 0.04 * M0[:, 0] = D0 - 3.96 M0[:, 0]
      = (196 - 71.016, 196 - 10.032, 196 - 10.032, 0) = (124.984, 185.968, 185.968, 0).
      z_rate = L (u - D0 - d_hat) = 40 * (-71.016, -10.032, -10.032, 0) = (-2840.64, -401.28, -401.28, 0).
    advance(0.01): z = 0.01 * z_rate = (-28.4064, -4.0128, -4.0128, 0) (the filter stays: xbar2 = x2d).
    Call B, the same inputs: the platform did not accelerate although u < D0, so the observer reads a
      load lifting it: d_hat = z - p = (-28.4064, -4.0128, -4.0128, 0) and u = u_A + d_hat
      = (96.5776, 181.9552, 181.9552, 0).
    """
    c = ObserverDSCController(P)
    a = c.evaluate(HOME, ZERO, (0.51, 0.5, 0.5, 0.0), ZERO)
    assert a.s == pytest.approx((0.04, 0.0, 0.0, 0.0), abs=1e-15)
    assert a.e2 == a.s
    assert a.d_hat == (0.0, 0.0, 0.0, 0.0)
    assert a.u == pytest.approx((124.984, 185.968, 185.968, 0.0), abs=1e-9)
    assert a.F_ff == (0.0, 0.0, 0.0, 0.0)
    c.advance(0.01)
    b = c.evaluate(HOME, ZERO, (0.51, 0.5, 0.5, 0.0), ZERO)
    assert b.d_hat == pytest.approx((-28.4064, -4.0128, -4.0128, 0.0), abs=1e-9)
    assert b.u == pytest.approx((96.5776, 181.9552, 181.9552, 0.0), abs=1e-9)
    assert b.x2d == a.x2d


def test_surface_uses_the_unfiltered_virtual_control() -> None:
    """s = dq - xbar2 = e2 + (x2d - xbar2): the DSC surface corrected by the known filter error."""
    c = ObserverDSCController(P)
    c.evaluate(HOME, ZERO, HOME, ZERO)
    c.advance(1e-3)
    out = c.evaluate(HOME, (0.1, 0.0, -0.05, 0.2), (0.505, 0.5, 0.5, 0.01), (0.02, 0.0, 0.0, 0.1))
    for i in range(4):
        assert out.s[i] == pytest.approx(out.e2[i] + out.x2d[i] - out.xbar2[i], abs=1e-15)
        assert out.s[i] != out.e2[i] or out.x2d[i] == out.xbar2[i]


# ------------------------------------------------------------------------------------------ properties


def test_constant_load_estimate_converges_and_the_set_point_error_vanishes() -> None:
    load = (300.0, 250.0, 350.0, 4.0)
    target = (0.52, 0.49, 0.5, 0.1)
    run = simulate_nominal(ObserverDSCController(P), set_point(target), constant(load), 6.0)
    assert run["d_hat"][-1] == pytest.approx(load, rel=1e-9)
    assert np.max(np.abs(run["e1"][-1])) < 1e-9
    # pure DSC on the same loop keeps the static error (M0^-1 d)/(k1 K2eff) of docs/model.md section 5
    dsc = simulate_nominal(DSCController(P, use_fuzzy=False), set_point(target), constant(load), 6.0)
    predicted = np.linalg.solve(M0, np.array(load)) / (4.0 * 99.0)
    assert dsc["e1"][-1] == pytest.approx(-predicted, rel=0.02)
    assert np.max(np.abs(dsc["e1"][-1])) > 0.02


def test_the_estimate_is_a_first_order_lag_of_the_load_with_bandwidth_L() -> None:
    """A step of the load: d_hat - d decays by (1 - L dt) per step, i.e. like exp(-L t)."""
    load = lambda t: (300.0, 300.0, 300.0, 0.0) if t < 0.5 else (400.0, 300.0, 300.0, 10.0)  # noqa: E731
    for bandwidth in (20.0, 40.0, 80.0):
        c = ObserverDSCController(P, observer=ObserverGains(bandwidth, bandwidth))
        run = simulate_nominal(c, set_point(HOME), load, 0.5 + 3.0 / bandwidth)
        k = round(0.5 / 1e-3) + 1  # the first evaluation that sees the new load's effect
        error = run["d_hat"][k:, 0] - 400.0
        ratio = error[1:20] / error[:19]
        assert ratio == pytest.approx(np.full(19, 1.0 - bandwidth * 1e-3), abs=1e-9)
        assert run["d_hat"][-1, 3] == pytest.approx(10.0, rel=0.1)


def test_the_filter_lag_no_longer_reaches_the_position_error() -> None:
    """Sinusoidal reference, no load: DSC's error is the lag tau ddq_ref / k1; observer DSC's is ~50x less."""
    omega = 2.0 * math.pi * 0.1
    amplitude = math.radians(20.0)

    def reference(t):
        heave = 0.02 * math.sin(2.0 * omega * t)
        yaw = amplitude * math.sin(omega * t)
        return (
            (P.l0 + heave, P.l0 + heave, P.l0 + heave, yaw),
            (0.04 * omega * math.cos(2.0 * omega * t),) * 3 + (amplitude * omega * math.cos(omega * t),),
        )

    dsc = simulate_nominal(DSCController(P, use_fuzzy=False), reference, constant(ZERO), 12.0)
    new = simulate_nominal(ObserverDSCController(P), reference, constant(ZERO), 12.0)
    window = dsc["t"] >= 2.0
    dsc_yaw = np.max(np.abs(dsc["e1"][window, 3]))
    # the lag: e1 ~ -tau ddq_ref / k1 through 1/(s + k1), |e1| = tau omega^2 A / sqrt(k1^2 + omega^2)
    assert dsc_yaw == pytest.approx(0.09 * omega**2 * amplitude / math.hypot(4.0, omega), rel=0.05)
    for channel in (0, 3):
        assert np.max(np.abs(new["e1"][window, channel])) < np.max(np.abs(dsc["e1"][window, channel])) / 50.0


def test_payload_estimate_on_the_real_plant_equals_the_drivers_weight_share() -> None:
    """The exact plant with an off-centre driver, holding home: d_hat -> W dz_h/dq, the error -> 0."""
    plant = PlatformParameters(x_h=0.04, y_h=-0.03)
    controller = ObserverDSCController(plant.without_person())
    simulator = PlatformSimulator(plant)
    for _ in range(4000):
        y = simulator.y
        out = controller.evaluate(HOME, ZERO, y[:4], y[4:])
        simulator.set_inputs(out.u)
        simulator.step(1e-3)
        controller.advance(1e-3)
    y = simulator.y
    out = controller.evaluate(HOME, ZERO, y[:4], y[4:])
    share = np.array(dynamics.com_height_gradient(plant, y[:4])) * plant.m_h * plant.g
    assert share[:3].sum() == pytest.approx(900.0, rel=1e-6)
    assert out.d_hat == pytest.approx(tuple(share), abs=1e-3)
    assert max(abs(e) for e in out.e1) < 1e-7


def test_saturation_does_not_disturb_the_estimate_and_recovery_stays_fast() -> None:
    """A 5 cm heave step with F_max = 600 N saturates the legs; the observer is fed the applied command."""
    load = (300.0, 300.0, 300.0, 5.0)

    def step_reference(t):
        h = 0.05 if t >= 1.0 else 0.0
        return (P.l0 + h, P.l0 + h, P.l0 + h, 0.0), ZERO

    free = simulate_nominal(ObserverDSCController(P), step_reference, constant(load), 4.0)
    clipped = simulate_nominal(ObserverDSCController(P, F_max=600.0), step_reference, constant(load), 4.0)
    assert not free["saturated"].any()
    assert clipped["saturated"].sum() >= 20
    assert np.max(np.abs(clipped["u"][:, :3])) == 600.0
    # the load estimate stays exact through the saturation (no wind-up of the observer)
    settled_estimate = clipped["t"] >= 0.5  # d_hat starts at 0 and has converged long before the step at 1 s
    assert np.max(np.abs(clipped["d_hat"][settled_estimate] - np.array(load))) < 1e-6

    def settled(run, threshold=1e-4):
        outside = np.nonzero(np.max(np.abs(run["e1"]), axis=1) > threshold)[0]
        return run["t"][outside[-1]]

    assert settled(clipped) - settled(free) < 0.05


@pytest.mark.parametrize("overload", [2300.0, 5000.0])
def test_overload_beyond_the_actuators_keeps_the_state_bounded(overload: float) -> None:
    """A load above F_max for 0.3 s: d_hat stays within +-F_max, z bounded, the estimate recovers in 0.2 s."""

    def load(t):
        return (overload if 1.0 <= t < 1.3 else 300.0, 300.0, 300.0, 0.0)

    run = simulate_nominal(ObserverDSCController(P), set_point(HOME), load, 6.0)
    assert np.max(np.abs(run["d_hat"])) <= P.F_max
    assert np.max(run["d_hat"][:, 0]) == P.F_max  # the clip was active
    assert np.all(np.isfinite(run["z"]))
    after = run["t"] >= 1.3 + 0.2
    assert np.max(np.abs(run["d_hat"][after] - run["d"][after])) < 1.0
    assert np.max(np.abs(run["e1"][run["t"] >= 5.0])) < 1e-3  # back on the reference


def test_noisy_velocity_keeps_the_state_finite_and_bounded() -> None:
    rng = np.random.default_rng(3)
    c = ObserverDSCController(P)
    for _ in range(2000):
        dq = rng.normal(0.0, 1.0, 4)
        out = c.evaluate(HOME, ZERO, HOME, dq)
        assert np.max(np.abs(out.d_hat[:3])) <= P.F_max and abs(out.d_hat[3]) <= P.tau_max
        c.advance(1e-3)
    assert all(math.isfinite(v) for v in c.get_state()["z"])


# ------------------------------------------------------------------------------------------ state


def _drive(controller, steps: int, t0: float) -> list:
    out = []
    for k in range(steps):
        t = t0 + k * 1e-3
        q = (0.5 + 0.01 * math.sin(7.0 * t), 0.5, 0.5 - 0.002 * t, 0.01 * math.cos(3.0 * t))
        dq = (0.07 * math.cos(7.0 * t), 0.0, -0.002, -0.03 * math.sin(3.0 * t))
        result = controller.evaluate((0.5 + 0.01 * t, 0.5, 0.5, 0.0), (0.01, 0.0, 0.0, 0.0), q, dq)
        out.append((result.u, result.d_hat, result.s))
        controller.advance(1e-3)
    return out


def test_state_round_trip_is_bit_exact_through_json() -> None:
    c = ObserverDSCController(P)
    _drive(c, 300, 0.0)
    state = json.loads(json.dumps(c.get_state(), allow_nan=False))
    first = _drive(c, 300, 0.3)
    copy = ObserverDSCController(P)
    copy.set_state(state)
    assert _drive(copy, 300, 0.3) == first
    fresh = ObserverDSCController(P).get_state()
    assert fresh["initialized"] is False and fresh["observer"] is False
    restored = ObserverDSCController(P)
    _drive(restored, 10, 0.0)
    restored.set_state(fresh)  # back to "not started": the next evaluate re-initializes
    assert _drive(restored, 5, 0.0) == _drive(ObserverDSCController(P), 5, 0.0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"observer": 1}, "state\\['observer'\\] must be a bool, got 1"),
        ({"z": [0.0, 0.0, math.nan, 0.0]}, "state\\['z'\\]\\[3\\] must be finite, got nan"),
        ({"z_rate": [0.0, 0.0, 0.0]}, "state\\['z_rate'\\] must have 4 entries, got 3"),
    ],
)
def test_malformed_state_is_refused(change: dict, message: str) -> None:
    c = ObserverDSCController(P)
    _drive(c, 3, 0.0)
    state = {**c.get_state(), **change}
    with pytest.raises(ValueError, match=message):
        c.set_state(state)
    for key in ("z", "z_base", "z_rate", "observer"):
        incomplete = dict(c.get_state())
        del incomplete[key]
        with pytest.raises(ValueError, match=f"state lacks the entry '{key}'"):
            c.set_state(incomplete)


def test_advance_refuses_steps_the_explicit_euler_observer_cannot_take() -> None:
    c = ObserverDSCController(P, observer=ObserverGains(40.0, 100.0))
    with pytest.raises(ValueError, match="advance called before any evaluate"):
        c.advance(1e-3)
    c.evaluate(HOME, ZERO, HOME, ZERO)
    before = c.get_state()
    with pytest.raises(ValueError, match=r"observer_bandwidth_gamma = 100.0 1/s is stable only for dt < 2/"):
        c.advance(0.02)
    with pytest.raises(ValueError, match=r"dt = 0.05 s is too long for the disturbance observer"):
        c.advance(0.05)
    assert c.get_state() == before  # a refused step changes nothing
    c.advance(0.019)


# ------------------------------------------------------------------------------------------ the FMU


@pytest.fixture(scope="module")
def controller_fmu(fmu_dir):
    return fmu_dir / "FuzzyDSCController.fmu"


def test_fmu_variables_are_appended_with_units(controller_fmu) -> None:
    from fmpy import read_model_description

    md = read_model_description(str(controller_fmu))
    variables = {v.name: v for v in md.modelVariables}
    original_last = variables["tau_max"].valueReference
    new = (
        "d_hat1",
        "d_hat2",
        "d_hat3",
        "d_hat4",
        "control_law",
        "observer_bandwidth_l",
        "observer_bandwidth_gamma",
    )
    assert [variables[n].valueReference for n in new] == list(range(original_last + 1, original_last + 8))
    assert variables["F1"].valueReference == 16  # the original order is kept
    assert [variables[f"d_hat{i}"].unit for i in (1, 2, 3, 4)] == ["N", "N", "N", "N.m"]
    assert variables["control_law"].type == "Integer" and variables["control_law"].start == "0"
    assert variables["observer_bandwidth_l"].unit == "1/s"
    dependencies = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert dependencies["d_hat1"] == dependencies["F1"]


def test_fmu_refuses_the_contradictory_combination_and_invalid_gains(controller_fmu) -> None:
    with Slave(controller_fmu, start={"control_law": 1}) as s:  # use_fuzzy keeps its default, true
        assert "control_law = 1 (observer DSC) needs use_fuzzy = false, got use_fuzzy = True" in s.errors()
        assert s.step() == 2
    with Slave(controller_fmu, start={"control_law": 3, "use_fuzzy": False}) as s:
        assert "control_law must be 0 (paper DSC / Fuzzy-DSC) or 1 (observer DSC), got 3" in s.errors()
        assert s.step() == 2
    start = {**improved_parameters(), "observer_bandwidth_gamma": -5.0}
    with Slave(controller_fmu, start=start) as s:
        assert "observer_bandwidth_gamma must be > 0 1/s, got -5.0" in s.errors()
        assert s.step() == 2
    with Slave(controller_fmu, start={**improved_parameters(), "observer_bandwidth_l": 100.0}) as s:
        assert s.step(0.02) == 2
        assert "observer_bandwidth_l = 100.0 1/s is stable only for dt < 2/observer_bandwidth_l" in s.errors()
        assert s.step() == 0
    with Slave(controller_fmu, start={"observer_bandwidth_l": -1.0}) as s:  # law 0: the gain is still checked
        assert "observer_bandwidth_l must be > 0 1/s, got -1.0" in s.errors()


def test_fmu_outputs_and_state_round_trip(controller_fmu) -> None:
    def drive(s, steps):
        out = []
        for _ in range(steps):
            s.set(l1=0.5 + 0.01 * math.sin(7 * s.t), dl1=0.07 * math.cos(7 * s.t), pz_ref=0.01 * s.t)
            out.append(s.get("F1", "F2", "tau_gamma", "d_hat1", "d_hat4", "F_ff1"))
            assert s.step() == 0
        return out

    with Slave(controller_fmu, start=improved_parameters()) as s:
        first_outputs = s.get("F1", "d_hat1", "F_ff1", "e_l1")
        assert first_outputs == [pytest.approx(196.0), 0.0, 0.0, 0.0]  # at rest on the reference: D0
        drive(s, 100)
        blob = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
        t = s.t
        first = drive(s, 100)
    assert any(row[3] != 0.0 for row in first) and all(row[5] == 0.0 for row in first)
    with Slave(controller_fmu, name="copy", start=improved_parameters()) as s:
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
        s.t = t
        assert drive(s, 100) == first
    with Slave(controller_fmu) as s:  # the paper's law publishes d_hat = 0
        assert [row[3] for row in drive(s, 5)] == [0.0] * 5


def test_fmu_refuses_a_step_that_would_make_the_state_non_finite(controller_fmu) -> None:
    with Slave(controller_fmu, start=improved_parameters()) as s:
        assert s.step() == 0
        s.set(dl1=1e306)
        assert s.step() == 2
        assert "would be" in s.errors()
        s.set(dl1=0.0)
        assert s.step() == 0
        assert all(math.isfinite(v) for v in s.get("F1", "F2", "F3", "tau_gamma", "d_hat1"))


def test_closed_loop_paper_scenario_meets_the_targets(fmu_dir) -> None:
    """Three FMUs, 4 s: errors from the plant's true pose over [2, 4] s, load estimate ~ 300 N per leg."""
    from cosim.master import simulate
    from fdsc_apps.scenario import paper_system
    from fmu_support.kinematics import inverse_kinematics

    system = paper_system(
        fmu_dir, parameters={f"controller.{k}": v for k, v in improved_parameters().items()}
    )
    result = simulate(system, stop_time=4.0, step=1e-3, progress=False)
    window = result.time >= 2.0
    true_legs = np.array(
        [
            inverse_kinematics(P.a, P.l0, *pose)
            for pose in zip(result["plant.pz"], result["plant.alpha"], result["plant.beta"])
        ]
    )
    reference_legs = np.array(
        [
            inverse_kinematics(P.a, P.l0, *pose)
            for pose in zip(
                result["reference.pz_ref"], result["reference.alpha_ref"], result["reference.beta_ref"]
            )
        ]
    )
    e_l = np.max(np.abs(true_legs - reference_legs)[window])
    e_gamma = np.max(np.abs(result["plant.gamma"] - result["reference.gamma_ref"])[window])
    assert e_l <= 0.0006
    assert e_gamma <= 0.0005
    means = [float(np.mean(result[f"controller.d_hat{i}"][window])) for i in (1, 2, 3)]
    assert sum(means) == pytest.approx(900.0, rel=0.02)  # the driver's weight, shared between the legs
    assert means == pytest.approx([300.0] * 3, abs=30.0)  # (the rest: his inertia while the panel tilts)
    # the controller's own error outputs agree with the true pose here (no sensor noise)
    assert np.max(np.abs(result["controller.e_l1"][window])) == pytest.approx(
        np.max(np.abs((true_legs - reference_legs)[window, 0])), rel=1e-6
    )
