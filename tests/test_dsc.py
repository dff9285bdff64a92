"""Tests of the DSC law (controller_fmu/dsc.py, docs/model.md section 5, corrected)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controller_fmu.dsc import DSCController, DSCGains, reference_to_joint_space
from controller_fmu.fuzzy import default_channels
from controller_fmu.reference import ReferenceSettings, reference_pose
from fmu_support.kinematics import inverse_kinematics
from plant_fmu.parameters import PlatformParameters
from plant_fmu.reduced_model import reduced_gravity, reduced_mass_matrix

P = PlatformParameters()
HOME = (P.l0, P.l0, P.l0, 0.0)
ZERO = (0.0, 0.0, 0.0, 0.0)


def simulate_nominal(
    controller: DSCController, q_ref_of_t, duration: float, dt: float = 1e-3, q0=HOME, dq0=ZERO
) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop on the controller's own nominal model M0 ddq = u - D0, no disturbance.

    As in a co-simulation the command is evaluated at t_k and held over [t_k, t_k + dt], then the
    controller is advanced once. With u constant over the step the accelerations are constant, so
    q += dq dt + a dt^2/2, dq += a dt is the exact (RK4-equal) solution of the step.
    """
    m0_inverse = np.linalg.inv(np.array(reduced_mass_matrix(P)))
    d0 = np.array(reduced_gravity(P))
    q = np.array(q0, dtype=float)
    dq = np.array(dq0, dtype=float)
    steps = round(duration / dt)
    times = np.arange(steps + 1) * dt
    e1 = np.empty((steps + 1, 4))
    for k, t in enumerate(times):
        q_ref, dq_ref = q_ref_of_t(t)
        out = controller.evaluate(q_ref, dq_ref, q, dq)
        e1[k] = out.e1
        if k == steps:
            break
        a = m0_inverse @ (np.array(out.u) - d0)
        q = q + dq * dt + 0.5 * a * dt * dt
        dq = dq + a * dt
        controller.advance(dt)
    return times, e1


# ------------------------------------------------------------------------------------------ gains


def test_gains_defaults_and_k2_effective() -> None:
    g = DSCGains()
    assert (g.k1, g.tau, g.k2, g.rho, g.eps) == (4.0, 0.09, 50.0, 7.0, 0.5)
    assert g.k2_effective == 99.0  # 50 + 7^2/(2*0.5)
    assert DSCGains(k2=3.5, rho=9.82, eps=0.5).k2_effective == pytest.approx(99.9324)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"tau": -1}, "tau must be > 0 s, got -1"),
        ({"tau": 0.0}, "tau must be > 0 s, got 0.0"),
        ({"k1": 0.0}, "k1 must be > 0 1/s, got 0.0"),
        ({"eps": -0.5}, "eps must be > 0"),
        ({"k2": -1.0}, "k2 must be >= 0 1/s, got -1.0"),
        ({"rho": -7.0}, "rho must be >= 0"),
        ({"k1": math.nan}, "k1 must be a finite number, got nan"),
        ({"tau": math.inf}, "tau must be a finite number, got inf"),
        ({"k2": True}, "k2 must be a finite number, got True"),
    ],
)
def test_invalid_gains_raise_with_name_and_value(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        DSCGains(**kwargs)


def test_zero_k2_and_rho_are_allowed() -> None:
    assert DSCGains(k2=0.0, rho=0.0).k2_effective == 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"nominal_model": 2}, "nominal_model must be 0 .reduced. or 1 .exact., got 2"),
        ({"F_max": 0.0}, "F_max must be > 0 N, got 0.0"),
        ({"tau_max": -300.0}, "tau_max must be > 0 N.m, got -300.0"),
        ({"channels": default_channels()[:3]}, "channels must be 4 FuzzyChannel"),
    ],
)
def test_invalid_controller_arguments(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DSCController(P, **kwargs)


# ------------------------------------------------------------------------------------------ the law by hand


def test_hand_computed_steps_of_u() -> None:
    """Two evaluations and one advance, every number worked out by hand (default parameters, G2 gains).

    M0 with m_2 = 10, m_dc = 3, m_p = 30, I_px = I_py = 3.6, a = 0.5 (a^2 = 0.25):
      diagonal 10 + 3 + 30/9 + 3.6/(9*0.25) = 16.3333 + 1.6 = 17.93333 (all three legs, as 3.6/3 + 3.6/9 = 1.6),
      off-diagonal 30/9 - 3.6/(18*0.25) = 3.33333 - 0.8 = 2.53333, yaw 50 + 7.2 = 57.2.
    D0 = (10 + 30/3) * 9.8 = 196 N per leg. K2eff = 50 + 49/(2*0.5) = 99.

    Step A (first call: x2d := xbar2): q_ref = home, dq_ref = 0, q = (0.51, 0.5, 0.5, 0), dq = 0
      e1 = (0.01, 0, 0, 0), xbar2 = -4 e1 = (-0.04, 0, 0, 0) = x2d, dx2d = 0, e2 = dq - x2d = (0.04, 0, 0, 0)
      u = D0 + M0 (0 - 99 e2) = D0 - 3.96 * M0[:, 0] = (196 - 71.016, 196 - 10.032, 196 - 10.032, 0).
    advance(0.01): x2d += 0.01 (xbar2 - x2d)/0.09 = unchanged (xbar2 = x2d).
    Step B: q_ref = (0.5, 0.5, 0.5, 0.1), dq_ref = (0.1, 0, 0, 0.2), q = (0.505, 0.5, 0.5, 0.09), dq = (0.02, 0, 0, 0.1)
      e1 = (0.005, 0, 0, -0.01), xbar2 = (0.1 - 0.02, 0, 0, 0.2 + 0.04) = (0.08, 0, 0, 0.24)
      dx2d = (xbar2 - x2d)/0.09 = (0.12/0.09, 0, 0, 0.24/0.09) = (1.333333, 0, 0, 2.666667)
      e2 = dq - x2d = (0.06, 0, 0, 0.1); bracket = dx2d - 99 e2 = (1.333333 - 5.94, 0, 0, 2.666667 - 9.9)
         = (-4.606667, 0, 0, -7.233333)
      u1 = 196 - 17.93333 * 4.606667 = 196 - 82.61289 = 113.38711
      u2 = u3 = 196 - 2.53333 * 4.606667 = 196 - 11.67022 = 184.32978
      u4 = -57.2 * 7.233333 = -413.74667 -> saturated to -300 N.m
    advance(0.009): x2d = (-0.04 + 0.009 * 0.12/0.09, 0, 0, 0 + 0.009 * 0.24/0.09) = (-0.028, 0, 0, 0.024).
    """
    c = DSCController(P, DSCGains(), use_fuzzy=False)
    a = c.evaluate(HOME, ZERO, (0.51, 0.5, 0.5, 0.0), ZERO)
    assert a.e1 == pytest.approx((0.01, 0.0, 0.0, 0.0), abs=1e-15)
    assert a.x2d == pytest.approx((-0.04, 0.0, 0.0, 0.0), abs=1e-15)
    assert a.dx2d == (0.0, 0.0, 0.0, 0.0)
    assert a.u == pytest.approx((124.984, 185.968, 185.968, 0.0), abs=1e-9)
    assert a.u == a.u_unsaturated
    c.advance(0.01)
    b = c.evaluate((0.5, 0.5, 0.5, 0.1), (0.1, 0.0, 0.0, 0.2), (0.505, 0.5, 0.5, 0.09), (0.02, 0.0, 0.0, 0.1))
    assert b.xbar2 == pytest.approx((0.08, 0.0, 0.0, 0.24), abs=1e-15)
    assert b.dx2d == pytest.approx((1.3333333333, 0.0, 0.0, 2.6666666667), abs=1e-9)
    assert b.e2 == pytest.approx((0.06, 0.0, 0.0, 0.1), abs=1e-15)
    assert b.u_unsaturated == pytest.approx((113.38711, 184.32978, 184.32978, -413.74667), abs=1e-5)
    assert b.u == pytest.approx((113.38711, 184.32978, 184.32978, -300.0), abs=1e-5)
    assert b.saturated == (False, False, False, True)
    assert b.F_ff == (0.0, 0.0, 0.0, 0.0)
    c.advance(0.009)
    again = c.evaluate(HOME, ZERO, HOME, ZERO)
    assert again.x2d == pytest.approx((-0.028, 0.0, 0.0, 0.024), abs=1e-15)


def test_hand_computed_fuzzy_term_is_added() -> None:
    """Step B of the previous test with the fuzzy term on.

    F1 at e1 = 0.005 = delta/2: mu_Z = mu_P = 0.5 -> 0.5 (-2000 * 0.005) + 0.5 (-550 - 20 * 0.005) = -5 - 275.05
       = -280.05 N. F2 = F3 = 0 (e1 = 0). F4 at e1 = -0.01 = -delta_gamma/2: mu_N = mu_Z = 0.5
       -> 0.5 (-20 * -0.01) + 0.5 (-0.1 * -0.01) = 0.1 + 0.0005 = 0.1005 N.m.
    """
    c = DSCController(P, DSCGains(), use_fuzzy=True)
    c.evaluate(HOME, ZERO, (0.51, 0.5, 0.5, 0.0), ZERO)
    c.advance(0.01)
    b = c.evaluate((0.5, 0.5, 0.5, 0.1), (0.1, 0.0, 0.0, 0.2), (0.505, 0.5, 0.5, 0.09), (0.02, 0.0, 0.0, 0.1))
    assert b.F_ff == pytest.approx((-280.05, 0.0, 0.0, 0.1005), abs=1e-9)
    assert b.u_unsaturated == pytest.approx(
        (113.38711 - 280.05, 184.32978, 184.32978, -413.74667 + 0.1005), abs=1e-5
    )


def test_evaluate_is_pure_after_the_first_call() -> None:
    c = DSCController(P)
    args = ((0.52, 0.49, 0.5, 0.1), (0.01, -0.02, 0.0, 0.05), (0.5, 0.5, 0.51, 0.0), (0.0, 0.1, 0.0, -0.2))
    first = c.evaluate(*args)
    # x2d(0) = xbar2(0): the filter starts without lag
    assert first.x2d == first.xbar2
    assert first.dx2d == (0.0, 0.0, 0.0, 0.0)
    assert c.evaluate(*args) == first
    c.evaluate(HOME, ZERO, HOME, ZERO)  # another input: x2d is still the initial one
    assert c.evaluate(*args) == first
    c.reset()
    assert c.evaluate(HOME, ZERO, HOME, ZERO).x2d == (0.0, 0.0, 0.0, 0.0)


def test_advance_uses_the_last_evaluation() -> None:
    c = DSCController(P, DSCGains(tau=0.1), use_fuzzy=False)
    c.evaluate(HOME, ZERO, HOME, ZERO)  # x2d = 0
    c.evaluate(HOME, (0.3, 0.0, -0.2, 1.0), HOME, ZERO)  # xbar2 = dq_ref; x2d unchanged
    c.advance(0.02)  # x2d = 0 + 0.02 * xbar2 / 0.1 = 0.2 xbar2
    out = c.evaluate(HOME, ZERO, HOME, ZERO)
    assert out.x2d == pytest.approx((0.06, 0.0, -0.04, 0.2), abs=1e-15)


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_advance_rejects_bad_dt(dt: float) -> None:
    c = DSCController(P)
    c.evaluate(HOME, ZERO, HOME, ZERO)
    with pytest.raises(ValueError, match="dt must be finite and > 0 s"):
        c.advance(dt)


def test_advance_refuses_steps_where_the_euler_filter_is_unstable() -> None:
    c = DSCController(P, DSCGains(tau=0.09), use_fuzzy=False)
    c.evaluate(HOME, ZERO, HOME, ZERO)  # x2d = 0
    c.evaluate(HOME, (0.3, 0.0, -0.2, 1.0), HOME, ZERO)  # xbar2 = dq_ref
    before = c.get_state()
    with pytest.raises(ValueError, match=r"dt = 0\.18 s is too long .* dt < 2 tau = 0\.18 s"):
        c.advance(0.18)
    assert c.get_state() == before  # the filter state is untouched
    c.advance(0.179)  # just stable: |1 - dt/tau| < 1, x2d = (0.179 / 0.09) xbar2
    assert c.get_state()["x2d"] == pytest.approx([0.179 / 0.09 * v for v in (0.3, 0.0, -0.2, 1.0)], abs=1e-15)


def test_advance_before_evaluate_raises() -> None:
    c = DSCController(P)
    with pytest.raises(ValueError, match="before any evaluate"):
        c.advance(1e-3)
    c.evaluate(HOME, ZERO, HOME, ZERO)
    c.reset()
    with pytest.raises(ValueError, match="before any evaluate"):
        c.advance(1e-3)


def test_evaluate_rejects_bad_inputs() -> None:
    c = DSCController(P)
    with pytest.raises(ValueError, match=r"dq\[2\] must be finite, got nan"):
        c.evaluate(HOME, ZERO, HOME, (0.0, math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="q_ref must have 4 entries, got 3"):
        c.evaluate(HOME[:3], ZERO, HOME, ZERO)
    with pytest.raises(ValueError, match="before any evaluate"):
        c.advance(1e-3)  # a rejected evaluation does not initialize the filter


def test_saturation_is_applied_and_reported() -> None:
    c = DSCController(P, use_fuzzy=False, F_max=1500.0, tau_max=50.0)
    # legs 1 and 3 far from the reference at high speed, leg 2 and yaw moderate
    out = c.evaluate(HOME, ZERO, (0.6, 0.5, 0.4, 0.0), (1.0, 0.0, -1.0, 0.2))
    raw = out.u_unsaturated
    assert raw[0] < -1500.0 and raw[2] > 1500.0 and abs(raw[1]) < 1500.0 and raw[3] < -50.0
    assert out.u == (-1500.0, raw[1], 1500.0, -50.0)
    assert out.saturated == (True, False, True, True)


# ------------------------------------------------------------------------------------------ state


def test_state_round_trip_is_bit_exact() -> None:
    c = DSCController(P, DSCGains(tau=0.07))
    settings = ReferenceSettings()
    q, dq = (0.501, 0.499, 0.5, 0.001), (0.01, -0.02, 0.003, 0.1)
    for k in range(7):
        r = reference_pose(settings, 0.37 * k)
        q_ref, dq_ref = reference_to_joint_space(P, r[:4], r[4:])
        c.evaluate(q_ref, dq_ref, q, dq)
        c.advance(1e-3 * (k + 1) / 3.0)
    state = c.get_state()
    text = json.dumps(state)
    restored = DSCController(P, DSCGains(tau=0.07))
    restored.set_state(json.loads(text))
    assert restored.get_state() == state
    for controller in (c, restored):
        controller.advance(1.7e-3)
    args = ((0.51, 0.5, 0.49, 0.2), (0.1, 0.0, 0.0, 0.3), q, dq)
    assert restored.evaluate(*args) == c.evaluate(*args)  # dataclass equality: every float bit-equal
    assert restored.get_state() == c.get_state()


def test_state_of_a_fresh_controller_round_trips() -> None:
    c = DSCController(P)
    state = json.loads(json.dumps(c.get_state()))
    assert state["initialized"] is False
    other = DSCController(P)
    other.evaluate(HOME, ZERO, (0.6, 0.5, 0.5, 0.0), ZERO)
    other.set_state(state)
    with pytest.raises(ValueError, match="before any evaluate"):
        other.advance(1e-3)


@pytest.mark.parametrize(
    ("state", "match"),
    [
        ({"x2d": [0.0] * 4, "xbar2": [0.0] * 4}, "initialized"),
        ({"initialized": True, "x2d": [0.0] * 3, "xbar2": [0.0] * 4}, "x2d.* must have 4 entries"),
        (
            {"initialized": True, "x2d": [0.0] * 4, "xbar2": [0.0, math.inf, 0.0, 0.0]},
            "xbar2.* must be finite",
        ),
        ({"initialized": "yes", "x2d": [0.0] * 4, "xbar2": [0.0] * 4}, "must be a bool"),
    ],
)
def test_set_state_rejects_malformed(state: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DSCController(P).set_state(state)


# ------------------------------------------------------------------------------------------ closed loop


@pytest.mark.parametrize("use_fuzzy", [False, True])
def test_constant_set_point_converges_on_the_nominal_model(use_fuzzy: bool) -> None:
    q_target = (0.55, 0.47, 0.52, 0.2)  # 5 cm, 3 cm, 2 cm and 0.2 rad from home
    c = DSCController(P, DSCGains(), use_fuzzy=use_fuzzy)
    times, e1 = simulate_nominal(c, lambda t: (q_target, ZERO), duration=6.0)
    assert np.abs(e1[0]).max() == pytest.approx(0.2)
    assert np.abs(e1[times >= 5.0]).max() < 1e-6


def test_smooth_reference_error_within_the_filter_lag_bound() -> None:
    r"""The tracking error on profile 0 is the filter lag: bounded by ||g||_1 max|q_ref''| and of that order.

    On its own nominal model the law cancels M0 and D0 exactly, so per channel ddq = dx2d - K2eff e2, i.e.
    e2' = ddq - dx2d = -K2eff e2 with e2(0) = 0 (the loop starts at rest on the reference, and
    x2d(0) = xbar2(0) = 0): e2 stays 0 and dq = x2d (the paper's e1' = -k1 e1 + e2 + xi2 with e2 = 0). With X2d = (s Xd - k1 (X - Xd))/(tau s + 1) and
    s X = X2d this gives X (tau s^2 + s + k1) = (s + k1) Xd, hence

        E1(s) = -tau s^2 / (tau s^2 + s + k1) Xd(s) = G(s) [s^2 Xd(s)],   G(s) = -tau / (tau s^2 + s + k1).

    So e1 = g * q_ref'' (convolution, zero initial state) and |e1(t)| <= ||g||_1 max_t |q_ref''(t)| for all t,
    start-up ramp included. With k1 = 4, tau = 0.09 the poles are -sigma +- j w_d, sigma = 1/(2 tau) = 5.556,
    w_d = sqrt(k1/tau - sigma^2) = 3.685 rad/s; g(t) = -exp(-sigma t) sin(w_d t)/w_d, whose half-wave areas
    fall by r = exp(-sigma pi/w_d) = 0.0088 each, so ||g||_1 = (tau/k1)(1 + r)/(1 - r)
    = (tau/k1) coth(pi sigma/(2 w_d)) = 0.0225 * 1.0177 = 0.02290 s^2.
    Bound per channel B = 0.02290 * max|q_ref''|: legs (3.47, 9.44, 5.63) mm, yaw 9.16 mrad (the ramp's
    peak accelerations dominate legs 2, 3 and yaw). Simulated (dt = 1 ms): (3.37, 8.72, 5.43) mm, 8.10 mrad,
    i.e. 0.88-0.97 of B. The discrete loop differs from the continuous one by ~1e-5 relative.

    Steady state (t > 5 s, ramp and closed-loop transients gone): yaw is one sinusoid A = 20 deg at
    w = 2 pi 0.1 rad/s, so |e_gamma| -> A |G(jw)| w^2 = A tau w^2 / sqrt((k1 - tau w^2)^2 + w^2) = 3.090 mrad.
    """
    gains = DSCGains()
    settings = ReferenceSettings()

    def q_ref_of_t(t: float):
        r = reference_pose(settings, t)
        return reference_to_joint_space(P, r[:4], r[4:])

    c = DSCController(P, gains, use_fuzzy=False)
    duration, dt = 20.0, 1e-3
    times, e1 = simulate_nominal(c, q_ref_of_t, duration, dt)
    measured = np.abs(e1).max(axis=0)

    # max |q_ref''| by central differences of the analytic rates, on the same grid
    h = 1e-5
    ddq = np.array(
        [(np.array(q_ref_of_t(t + h)[1]) - np.array(q_ref_of_t(t - h)[1])) / (2 * h) for t in times]
    )
    k1, tau = gains.k1, gains.tau
    sigma = 1.0 / (2.0 * tau)
    w_d = math.sqrt(k1 / tau - sigma * sigma)
    g_l1 = (tau / k1) / math.tanh(math.pi * sigma / (2.0 * w_d))
    assert g_l1 == pytest.approx(0.022898, rel=1e-4)
    bound = g_l1 * np.abs(ddq).max(axis=0)
    assert bound == pytest.approx([3.470e-3, 9.443e-3, 5.635e-3, 9.155e-3], rel=2e-3)
    assert np.all(measured <= bound)
    assert np.all(measured >= 0.8 * bound)  # the same order: the lag is the whole error

    w = 2.0 * math.pi * settings.gamma_frequency
    steady_gamma = settings.gamma_amplitude * tau * w * w / math.hypot(k1 - tau * w * w, w)
    assert steady_gamma == pytest.approx(3.0898e-3, rel=1e-4)
    assert np.abs(e1[times > 5.0, 3]).max() == pytest.approx(steady_gamma, rel=1e-3)


# ------------------------------------------------------------------------------------------ nominal models


def test_controller_ignores_the_person() -> None:
    args = ((0.52, 0.49, 0.5, 0.1), (0.01, -0.02, 0.0, 0.05), (0.5, 0.51, 0.5, 0.0), (0.0, 0.1, 0.0, -0.2))
    heavy = PlatformParameters(m_h=150.0, h_h=0.6, x_h=0.03)
    for nominal_model in (0, 1):
        a = DSCController(P.without_person(), nominal_model=nominal_model).evaluate(*args)
        b = DSCController(heavy, nominal_model=nominal_model).evaluate(*args)
        assert a == b


def test_exact_nominal_model_uses_the_robot_dynamics() -> None:
    dynamics = pytest.importorskip("plant_fmu.dynamics")
    robot = P.without_person()
    # at home and at rest the exact robot model equals the reduced one (docs/model.md section 4; numerically 8e-17 apart)
    args_home = ((0.52, 0.49, 0.5, 0.1), (0.01, -0.02, 0.0, 0.05), HOME, ZERO)
    reduced = DSCController(P, nominal_model=0).evaluate(*args_home)
    exact = DSCController(P, nominal_model=1).evaluate(*args_home)
    assert exact.u_unsaturated == pytest.approx(reduced.u_unsaturated, abs=1e-9)
    # tilted and moving: u = h(q, dq) + D(q) + M(q) bracket + F_ff, with M, h, D of the robot alone
    q = tuple(inverse_kinematics(P.a, P.l0, 0.02, math.radians(8.0), math.radians(-6.0))) + (0.3,)
    dq = (0.05, -0.1, 0.08, 0.6)
    args = ((0.5, 0.5, 0.5, 0.25), (0.02, 0.0, -0.01, 0.1), q, dq)
    out = DSCController(P, nominal_model=1).evaluate(*args)
    bracket = np.array(out.dx2d) - 99.0 * np.array(out.e2)
    expected = (
        np.array(dynamics.coriolis_vector(robot, q, dq))
        + np.array(dynamics.gravity_vector(robot, q))
        + np.array(dynamics.mass_matrix(robot, q)) @ bracket
        + np.array(out.F_ff)
    )
    assert out.u_unsaturated == pytest.approx(expected, abs=1e-9)
    reduced_tilted = DSCController(P, nominal_model=0).evaluate(*args)
    assert abs(out.u_unsaturated[3] - reduced_tilted.u_unsaturated[3]) > 0.1  # the leg-yaw coupling M_i4


# ------------------------------------------------------------------------------------------ reference


def test_reference_to_joint_space() -> None:
    pose = (0.02, math.radians(3.0), math.radians(-4.0), 0.3)
    rates = (0.05, 0.1, -0.2, 0.7)
    q_ref, dq_ref = reference_to_joint_space(P, pose, rates)
    assert q_ref[:3] == pytest.approx(inverse_kinematics(P.a, P.l0, *pose[:3]), abs=1e-15)
    assert q_ref[3] == 0.3 and dq_ref[3] == 0.7  # gamma is actuated directly
    # rates = d/dt IK(pose + t rates), by central differences
    h = 1e-6
    plus = inverse_kinematics(P.a, P.l0, *(p + h * r for p, r in zip(pose[:3], rates[:3])))
    minus = inverse_kinematics(P.a, P.l0, *(p - h * r for p, r in zip(pose[:3], rates[:3])))
    assert dq_ref[:3] == pytest.approx([(a - b) / (2 * h) for a, b in zip(plus, minus)], abs=1e-8)
    with pytest.raises(ValueError, match="pose_ref must have 4 entries"):
        reference_to_joint_space(P, pose[:3], rates)
