"""Exact nonlinear dynamics (docs/model.md section 3): generated M, h, D, Z against independent computations."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from fmu_support.kinematics import SQRT3, forward_kinematics, inverse_kinematics
from plant_fmu import dynamics as dyn
from plant_fmu import dynamics_generated as gen
from plant_fmu.parameters import PlatformParameters
from plant_fmu.reduced_model import reduced_gravity, reduced_mass_matrix

ROBOT = PlatformParameters().without_person()
PERSON = PlatformParameters()
# asymmetric inertias and an off-centre person so that no term vanishes by symmetry
GENERAL = PlatformParameters(
    I_px=3.1,
    I_py=4.4,
    I_pz=5.3,
    I_gamma0=41.0,
    m_h=85.0,
    x_h=0.03,
    y_h=-0.05,
    h_h=0.45,
    I_hx=7.5,
    I_hy=8.5,
    I_hz=2.5,
)
ALL = {"robot": ROBOT, "person": PERSON, "general": GENERAL}
MAX_TILT = math.radians(15.0)


# ---------------------------------------------------------------------------------------------------
# helpers: random workspace states and an independent numerical model built from rotation matrices


def joint_state(
    p: PlatformParameters, pz: float, alpha: float, beta: float, gamma: float = 0.3
) -> np.ndarray:
    """Joint vector q = (l1, l2, l3, gamma) of a panel pose [m, rad]."""
    return np.array([*inverse_kinematics(p.a, p.l0, pz, alpha, beta), gamma])


def workspace_states(p: PlatformParameters, n: int, seed: int):
    """Random (q, dq) with |alpha|, |beta| <= 15 deg, legs in the stroke and moderate rates."""
    rng = np.random.default_rng(seed)
    states = []
    while len(states) < n:
        pz = rng.uniform(-0.2, 0.2)
        alpha, beta = rng.uniform(-MAX_TILT, MAX_TILT, size=2)
        q = joint_state(p, pz, alpha, beta, rng.uniform(-math.pi, math.pi))
        if np.all((q[:3] >= p.l_min) & (q[:3] <= p.l_max)):
            states.append((q, rng.normal(scale=[0.3, 0.3, 0.3, 1.0])))
    return states


def rot_x(t):
    return np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])


def rot_y(t):
    return np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])


def rot_z(t):
    return np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])


def panel_frame(p: PlatformParameters, q):
    """Panel centre height p_z [m] and orientation Rz(gamma) Rx(alpha) Ry(beta) from the joints."""
    pz, alpha, beta = forward_kinematics(p.a, p.l0, q[0], q[1], q[2])
    return pz, rot_z(q[3]) @ rot_x(alpha) @ rot_y(beta)


def person_height(p: PlatformParameters, q) -> float:
    """Person CoM height (p_z e_z + R r_h)_z from rotation matrices [m]."""
    pz, rot = panel_frame(p, q)
    return pz + (rot @ np.array([p.x_h, p.y_h, p.h_h]))[2]


def numeric_kinetic_energy(p: PlatformParameters, q, dq, step: float = 1e-5) -> float:
    """T of robot plus person from geometry: time derivatives by central differences along q + t dq [J]."""
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    (pz_p, rot_p), (pz_m, rot_m) = panel_frame(p, q + step * dq), panel_frame(p, q - step * dq)
    _, rot = panel_frame(p, q)
    d_pz = (pz_p - pz_m) / (2 * step)
    d_rot = (rot_p - rot_m) / (2 * step)
    w_hat = rot.T @ d_rot
    omega = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
    r_h = np.array([p.x_h, p.y_h, p.h_h])
    v_h = np.array([0.0, 0.0, d_pz]) + d_rot @ r_h
    inertia = np.diag([p.I_px + p.I_hx, p.I_py + p.I_hy, p.I_pz + p.I_hz])
    return (
        0.5 * (p.m_2 + p.m_dc) * dq[:3] @ dq[:3]
        + 0.5 * p.I_gamma0 * dq[3] ** 2
        + 0.5 * p.m_p * d_pz**2
        + 0.5 * omega @ inertia @ omega
        + 0.5 * p.m_h * v_h @ v_h
    )


def numeric_mass_matrix(p: PlatformParameters, q) -> np.ndarray:
    """M from the numerical T by polarisation: T is a quadratic form in dq."""
    e = np.eye(4)
    t = [numeric_kinetic_energy(p, q, e[i]) for i in range(4)]
    m = np.diag(2.0 * np.array(t))
    for i in range(4):
        for j in range(i + 1, 4):
            m[i, j] = m[j, i] = numeric_kinetic_energy(p, q, e[i] + e[j]) - t[i] - t[j]
    return m


def mass(p: PlatformParameters, q) -> np.ndarray:
    return np.array(dyn.mass_matrix(p, tuple(q)))


def tilt_state(alpha_deg: float, beta_deg: float, p: PlatformParameters = ROBOT) -> np.ndarray:
    return joint_state(p, 0.0, math.radians(alpha_deg), math.radians(beta_deg))


# ---------------------------------------------------------------------------------------------------
# parameter packing


def test_pack_parameters_follows_parameter_order():
    packed = dyn.pack_parameters(GENERAL)
    assert len(packed) == len(gen.PARAMETER_ORDER) == 16
    assert gen.PARAMETER_ORDER == (
        "a",
        "m_p",
        "m_2",
        "m_dc",
        "I_px",
        "I_py",
        "I_pz",
        "I_gamma0",
        "g",
        "m_h",
        "x_h",
        "y_h",
        "h_h",
        "I_hx",
        "I_hy",
        "I_hz",
    )
    assert packed == tuple(float(getattr(GENERAL, n)) for n in gen.PARAMETER_ORDER)
    assert all(isinstance(v, float) for v in packed)


def test_pack_robot_parameters_zeroes_only_the_person():
    robot = dict(zip(gen.PARAMETER_ORDER, dyn.pack_robot_parameters(GENERAL)))
    for name in ("m_h", "x_h", "y_h", "h_h", "I_hx", "I_hy", "I_hz"):
        assert robot[name] == 0.0
    assert robot["I_py"] == 4.4 and robot["a"] == 0.5 and robot["m_dc"] == 3.0
    assert dyn.pack_robot_parameters(GENERAL) == dyn.pack_parameters(GENERAL.without_person())


def test_model_terms_returns_22_floats():
    terms = gen.model_terms(dyn.pack_parameters(GENERAL), 0.1, -0.05, 0.1, 0.2, -0.3, 0.4)
    assert len(terms) == 22 == len(gen.OUTPUT_ORDER)
    assert all(isinstance(v, float) and math.isfinite(v) for v in terms)


# ---------------------------------------------------------------------------------------------------
# mass matrix


@pytest.mark.parametrize("name", ALL)
def test_mass_matrix_symmetric_positive_definite_over_workspace(name):
    p = ALL[name]
    for q, _ in workspace_states(p, 60, seed=11):
        m = mass(p, q)
        assert np.array_equal(m, m.T)
        eig = np.linalg.eigvalsh(m)
        # at zero tilt the lightest leg mode is M0_11 - M0_12 = 15.4 kg (robot alone); tilt only adds inertia
        assert eig[0] > 15.0, (q, eig)


@pytest.mark.parametrize("name", ALL)
def test_mass_matrix_against_numerical_kinetic_energy(name):
    p = ALL[name]
    for q, _ in workspace_states(p, 12, seed=12):
        m, m_num = mass(p, q), numeric_mass_matrix(p, q)
        assert np.max(np.abs(m - m_num)) < 1e-7 * np.max(np.abs(m)), (q, m - m_num)


@pytest.mark.parametrize("name", ALL)
def test_kinetic_energy_against_numerical_kinetic_energy(name):
    p = ALL[name]
    for q, dq in workspace_states(p, 12, seed=13):
        t = dyn.kinetic_energy(p, tuple(q), tuple(dq))
        assert t > 0.0
        assert t == pytest.approx(numeric_kinetic_energy(p, q, dq), rel=1e-8)


def test_robot_mass_matrix_at_zero_tilt_equals_reduced_model():
    for p in (ROBOT, GENERAL.without_person(), PlatformParameters(a=0.35).without_person()):
        for gamma in (0.0, 1.2):
            m = mass(p, joint_state(p, 0.07, 0.0, 0.0, gamma))
            assert np.max(np.abs(m - np.array(reduced_mass_matrix(p)))) < 1e-12


def test_reduced_mass_matrix_numbers_of_model_section_4_1():
    m0 = np.array(reduced_mass_matrix(ROBOT))
    assert np.diag(m0)[:3] == pytest.approx([17.9333333] * 3, abs=1e-6)
    assert m0[0, 1] == pytest.approx(2.5333333, abs=1e-6) and m0[1, 2] == pytest.approx(2.5333333, abs=1e-6)
    assert m0[3, 3] == pytest.approx(57.2)


def person_share_at_zero_tilt(p: PlatformParameters) -> np.ndarray:
    q = joint_state(p, 0.0, 0.0, 0.0)
    return mass(p, q) - mass(p.without_person(), q)


def test_person_share_of_mass_matrix_at_zero_tilt_on_axis():
    p = PERSON  # x_h = y_h = 0
    a, m, h = p.a, p.m_h, p.h_h
    dm = person_share_at_zero_tilt(p)
    # T_h = m/2 dp_z^2 + (I_hx + m h^2)/2 dalpha^2 + (I_hy + m h^2)/2 dbeta^2 + I_hz/2 dgamma^2
    assert dm[0, 0] == pytest.approx((p.I_hy + m * (a**2 + h**2)) / (9 * a**2), rel=1e-13)
    assert dm[0, 0] == pytest.approx(20.0, abs=0.5)  # "doubles the leg-space inertia" (model 3.5)
    assert dm[1, 1] == pytest.approx(
        m / 9 + (p.I_hx + m * h**2) / (12 * a**2) + (p.I_hy + m * h**2) / (36 * a**2), rel=1e-13
    )
    assert dm[2, 2] == pytest.approx(dm[1, 1], rel=1e-13)
    assert dm[1, 2] == pytest.approx(
        m / 9 - (p.I_hx + m * h**2) / (12 * a**2) + (p.I_hy + m * h**2) / (36 * a**2), rel=1e-13
    )
    assert dm[0, 1] == pytest.approx(m / 9 - (p.I_hy + m * h**2) / (18 * a**2), rel=1e-13)
    assert dm[0, 2] == pytest.approx(dm[0, 1], rel=1e-13)
    assert dm[3, 3] == pytest.approx(p.I_hz, rel=1e-13)
    assert np.max(np.abs(dm[:3, 3])) < 1e-14


def test_person_share_of_mass_matrix_at_zero_tilt_off_axis():
    p = PlatformParameters(x_h=0.03)
    a, m, h, x = p.a, p.m_h, p.h_h, p.x_h
    dm = person_share_at_zero_tilt(p)
    # v_h = (h dbeta, x dgamma - h dalpha, dp_z - x dbeta) at zero tilt
    assert dm[3, 3] == pytest.approx(p.I_hz + m * x**2, rel=1e-13)
    assert dm[1, 3] == pytest.approx(-m * h * x / (2 * SQRT3 * a), rel=1e-13)
    assert dm[2, 3] == pytest.approx(+m * h * x / (2 * SQRT3 * a), rel=1e-13)
    assert abs(dm[0, 3]) < 1e-14
    assert dm[0, 0] == pytest.approx(
        m / 9 + (p.I_hy + m * (h**2 + x**2)) / (9 * a**2) + 2 * m * x / (9 * a), rel=1e-13
    )


@pytest.mark.parametrize(
    ("tilt_deg", "expected_percent", "expected_coupling"),
    [(2.0, 0.32, 0.115), (5.0, 0.80, 0.287), (10.0, 1.67, 0.582), (15.0, 2.71, 0.892)],
)
def test_model_table_4_3_distance_from_reduced_model(tilt_deg, expected_percent, expected_coupling):
    m0 = np.array(reduced_mass_matrix(ROBOT))
    m = mass(ROBOT, tilt_state(tilt_deg, tilt_deg))
    ratio = np.linalg.norm(m - m0) / np.linalg.norm(m0)
    assert 100.0 * ratio == pytest.approx(expected_percent, abs=0.05)
    assert np.max(np.abs(m[:3, 3])) == pytest.approx(expected_coupling, abs=0.0015)


def test_robot_mass_matrix_matches_closed_form_of_model_section_3_2():
    p = GENERAL.without_person()
    a, ipx, ipy, ipz = p.a, p.I_px, p.I_py, p.I_pz
    base = p.m_2 + p.m_dc + p.m_p / 9
    for alpha, beta in ((0.2, -0.15), (-0.25, 0.1), (0.05, 0.26)):
        ca, sa, cb, sb, ta, tb = (
            math.cos(alpha),
            math.sin(alpha),
            math.cos(beta),
            math.sin(beta),
            math.tan(alpha),
            math.tan(beta),
        )
        m = mass(p, joint_state(p, 0.0, alpha, beta))
        c2 = ca**2 * cb**2
        expected = {
            (0, 0): base + ipy / (9 * a**2 * c2),
            (0, 1): p.m_p / 9 - ipy / (18 * a**2 * c2) - SQRT3 * ipy * sa * sb / (18 * a**2 * ca**3 * cb**2),
            (0, 2): p.m_p / 9 - ipy / (18 * a**2 * c2) + SQRT3 * ipy * sa * sb / (18 * a**2 * ca**3 * cb**2),
            (1, 1): base
            + (ipx * cb**2 + ipz * sb**2) / (12 * a**2 * ca**2)
            + ipy * (ca + SQRT3 * sa * sb) ** 2 / (36 * a**2 * ca**4 * cb**2),
            (2, 2): base
            + (ipx * cb**2 + ipz * sb**2) / (12 * a**2 * ca**2)
            + ipy * (ca - SQRT3 * sa * sb) ** 2 / (36 * a**2 * ca**4 * cb**2),
            (1, 2): p.m_p / 9
            - (ipx * cb**2 + ipz * sb**2) / (12 * a**2 * ca**2)
            + ipy * (ca**2 - 3 * sa**2 * sb**2) / (36 * a**2 * ca**4 * cb**2),
            (0, 3): -ipy * ta / (3 * a * cb),
            (1, 3): (ipy * ta / cb + SQRT3 * ipy * ta**2 * tb - SQRT3 * (ipx - ipz) * sb * cb) / (6 * a),
            (2, 3): (ipy * ta / cb - SQRT3 * ipy * ta**2 * tb + SQRT3 * (ipx - ipz) * sb * cb) / (6 * a),
            (3, 3): p.I_gamma0 + ipx * sb**2 * ca**2 + ipy * sa**2 + ipz * ca**2 * cb**2,
        }
        for (i, j), value in expected.items():
            assert m[i, j] == pytest.approx(value, rel=1e-12, abs=1e-13), (alpha, beta, i, j)


# ---------------------------------------------------------------------------------------------------
# gravity


@pytest.mark.parametrize("name", ALL)
def test_robot_gravity_is_constant_over_the_workspace(name):
    p = ALL[name]
    expected = (p.m_2 + p.m_p / 3.0) * p.g
    assert expected == pytest.approx(196.0)
    for q, _ in workspace_states(p, 30, seed=21):
        d = dyn.robot_gravity_vector(p, tuple(q))
        assert d[:3] == pytest.approx([expected] * 3, rel=1e-15) and d[3] == 0.0
        assert d == pytest.approx(reduced_gravity(p), rel=1e-15)


@pytest.mark.parametrize("name", ["person", "general"])
def test_com_height_gradient_against_finite_differences(name):
    p = ALL[name]
    step = 1e-6
    for q, _ in workspace_states(p, 20, seed=22):
        z = np.array(dyn.com_height_gradient(p, tuple(q)))
        numeric = np.array(
            [
                (person_height(p, q + step * e) - person_height(p, q - step * e)) / (2 * step)
                for e in np.eye(4)
            ]
        )
        assert np.max(np.abs(z - numeric)) < 1e-8, (q, z, numeric)
        assert dyn.person_com_height(p, tuple(q)) == pytest.approx(person_height(p, q), abs=1e-15)


def test_com_height_gradient_at_zero_tilt():
    p = GENERAL
    a = p.a
    z = dyn.com_height_gradient(p, tuple(joint_state(p, 0.0, 0.0, 0.0)))
    # z_h = p_z + y_h alpha - x_h beta + O(angle^2)
    dz_dalpha, dz_dbeta = p.y_h, -p.x_h
    expected = (
        np.array([1 / 3, 1 / 3, 1 / 3, 0.0])
        + dz_dalpha * np.array([0, 1, -1, 0]) / (2 * SQRT3 * a)
        + dz_dbeta * np.array([-2, 1, 1, 0]) / (6 * a)
    )
    assert np.max(np.abs(np.array(z) - expected)) < 1e-15


def test_destabilising_stiffness_of_the_person_height():
    # d(m_h g Z)/dalpha at zero tilt = -m_h g h_h J_alpha (model 3.5), via the l2 - l3 mode
    p = PERSON
    step = 1e-6
    q0 = joint_state(p, 0.0, 0.0, 0.0)
    z_p = np.array(dyn.com_height_gradient(p, tuple(joint_state(p, 0.0, step, 0.0))))
    z_m = np.array(dyn.com_height_gradient(p, tuple(joint_state(p, 0.0, -step, 0.0))))
    stiffness = p.m_h * p.g * (z_p - z_m) / (2 * step)
    j_alpha = np.array([0.0, 1.0, -1.0, 0.0]) / (2 * SQRT3 * p.a)
    assert np.max(np.abs(stiffness + p.m_h * p.g * p.h_h * j_alpha)) < 1e-5
    assert np.array(dyn.com_height_gradient(p, tuple(q0))) == pytest.approx(
        [1 / 3, 1 / 3, 1 / 3, 0.0], abs=1e-16
    )


@pytest.mark.parametrize("name", ALL)
def test_gravity_vector_is_the_gradient_of_the_potential_energy(name):
    p = ALL[name]
    step = 1e-6
    for q, _ in workspace_states(p, 20, seed=23):
        numeric = np.array(
            [
                (dyn.potential_energy(p, tuple(q + step * e)) - dyn.potential_energy(p, tuple(q - step * e)))
                / (2 * step)
                for e in np.eye(4)
            ]
        )
        g = np.array(dyn.gravity_vector(p, tuple(q)))
        assert np.max(np.abs(g - numeric)) < 1e-5, (q, g, numeric)
        z = np.array(dyn.com_height_gradient(p, tuple(q)))
        assert np.max(np.abs(g - np.array(dyn.robot_gravity_vector(p, tuple(q))) - p.m_h * p.g * z)) < 1e-12


@pytest.mark.parametrize("name", ALL)
def test_model_gives_the_three_terms_of_one_evaluation_exactly(name):
    p = ALL[name]
    for q, dq in workspace_states(p, 10, seed=29):
        q, dq = tuple(q), tuple(dq)
        assert dyn.model(p, q, dq) == (
            dyn.mass_matrix(p, q),
            dyn.coriolis_vector(p, q, dq),
            dyn.gravity_vector(p, q),
        )


def test_potential_energy_at_home():
    p = PERSON
    q = (p.l0, p.l0, p.l0, 0.4)
    assert dyn.potential_energy(p, q) == pytest.approx(p.g * (3 * p.m_2 * p.l0 + p.m_h * p.h_h), rel=1e-15)


# ---------------------------------------------------------------------------------------------------
# Coriolis, centrifugal and gyroscopic terms


def test_coriolis_at_zero_tilt_is_the_gyroscopic_closed_form():
    p = GENERAL.without_person()
    a = p.a
    rng = np.random.default_rng(31)
    k_leg = (p.I_px + p.I_py - p.I_pz) / (18 * a**2)
    k_yaw = (p.I_px - p.I_py - p.I_pz) / (36 * a**2)
    assert abs(k_leg) > 0.1 and abs(k_yaw) > 0.1
    for _ in range(10):
        dl1, dl2, dl3, dg = rng.normal(size=4)
        q = joint_state(p, rng.uniform(-0.1, 0.1), 0.0, 0.0, rng.uniform(-3, 3))
        h = dyn.coriolis_vector(p, tuple(q), (dl1, dl2, dl3, dg))
        expected = (
            -SQRT3 * dg * (dl2 - dl3) * k_leg,
            SQRT3 * dg * (dl1 - dl3) * k_leg,
            -SQRT3 * dg * (dl1 - dl2) * k_leg,
            SQRT3 * (dl2 - dl3) * (2 * dl1 - dl2 - dl3) * k_yaw,
        )
        assert np.max(np.abs(np.subtract(h, expected))) < 1e-12 * (1 + np.max(np.abs(expected)))


def test_coriolis_of_a_thin_plate_at_zero_tilt_has_no_leg_terms():
    p = PlatformParameters(I_px=3.6, I_py=3.6, I_pz=7.2).without_person()
    h = dyn.coriolis_vector(p, tuple(joint_state(p, 0.0, 0.0, 0.0)), (0.3, -0.2, 0.5, 1.5))
    assert np.max(np.abs(h[:3])) < 1e-14
    # h4 = sqrt(3) (dl2 - dl3)(2 dl1 - dl2 - dl3)(I_px - I_py - I_pz)/(36 a^2) = sqrt(3) (-0.7)(0.3)(-7.2)/9
    assert h[3] == pytest.approx(SQRT3 * 0.7 * 0.3 * 0.8, rel=1e-13)


def christoffel_coriolis(p: PlatformParameters, q, dq, step: float = 1e-6) -> np.ndarray:
    """h_k = sum_ij (dM_kj/dq_i - 1/2 dM_ij/dq_k) dq_i dq_j with dM/dq by central differences of M(q)."""
    dm = [(mass(p, q + step * e) - mass(p, q - step * e)) / (2 * step) for e in np.eye(4)]
    return np.array(
        [
            sum((dm[i][k, j] - 0.5 * dm[k][i, j]) * dq[i] * dq[j] for i in range(4) for j in range(4))
            for k in range(4)
        ]
    )


@pytest.mark.parametrize("name", ALL)
def test_coriolis_against_finite_difference_christoffel_symbols(name):
    p = ALL[name]
    for q, dq in workspace_states(p, 20, seed=32):
        h = np.array(dyn.coriolis_vector(p, tuple(q), tuple(dq)))
        numeric = christoffel_coriolis(p, q, dq)
        assert np.max(np.abs(h - numeric)) <= 1e-6 * np.max(np.abs(numeric)), (q, dq, h, numeric)
        assert np.max(np.abs(h)) > 1e-3


def test_coriolis_is_quadratic_in_the_rates():
    p = GENERAL
    q, dq = workspace_states(p, 1, seed=33)[0]
    h1 = np.array(dyn.coriolis_vector(p, tuple(q), tuple(dq)))
    h3 = np.array(dyn.coriolis_vector(p, tuple(q), tuple(-3.0 * dq)))
    assert np.max(np.abs(h3 - 9.0 * h1)) < 1e-12 * np.max(np.abs(h3))
    assert dyn.coriolis_vector(p, tuple(q), (0.0, 0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------------------------------------------
# the linear solver and the accelerations


def upper(m) -> tuple[float, ...]:
    return tuple(
        float(m[i][j])
        for i, j in ((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))
    )


def test_solve_spd4_against_numpy():
    rng = np.random.default_rng(41)
    for _ in range(200):
        a = rng.normal(size=(4, 4))
        m = a @ a.T + 0.05 * np.eye(4)
        b = rng.normal(size=4) * 100
        x = dyn.solve_spd4(upper(m), tuple(b))
        ref = np.linalg.solve(m, b)
        assert np.max(np.abs(np.array(x) - ref)) < 1e-9 * (1 + np.max(np.abs(ref))) * np.linalg.cond(m)
    for q, _ in workspace_states(GENERAL, 20, seed=42):
        m = mass(GENERAL, q)
        b = rng.normal(size=4) * 100
        assert np.array(dyn.solve_spd4(upper(m), tuple(b))) == pytest.approx(np.linalg.solve(m, b), rel=1e-12)


@pytest.mark.parametrize(
    ("matrix", "pivot"),
    [
        (np.diag([1.0, 2.0, -3.0, 4.0]), "d3"),
        (np.diag([-1.0, 2.0, 3.0, 4.0]), "d1"),
        (np.array([[1.0, 2.0, 0, 0], [2.0, 1.0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "d2"),  # indefinite
        (np.array([[1.0, 0, 0, 1.0], [0, 1, 0, 0], [0, 0, 1, 0], [1.0, 0, 0, 1.0]]), "d4"),  # singular
        (np.diag([1.0, 1.0, 1.0, math.nan]), "d4"),
    ],
)
def test_solve_spd4_rejects_matrices_that_are_not_positive_definite(matrix, pivot):
    with pytest.raises(ValueError, match=f"not positive definite: pivot {pivot}"):
        dyn.solve_spd4(upper(matrix), (1.0, 2.0, 3.0, 4.0))


def test_solve_spd4_rejects_wrong_sizes():
    with pytest.raises(ValueError, match="10 upper-triangle entries"):
        dyn.solve_spd4((1.0, 0.0, 0.0, 1.0), (1.0, 2.0, 3.0, 4.0))


@pytest.mark.parametrize("name", ALL)
def test_accelerations_solve_the_equations_of_motion(name):
    p = ALL[name]
    P = dyn.pack_parameters(p)
    rng = np.random.default_rng(43)
    for q, dq in workspace_states(p, 10, seed=44):
        f = rng.normal(scale=[300, 300, 300, 30], size=4)
        weight = p.m_h * p.g * (1 + 0.05 * rng.normal())
        ddq = dyn.accelerations(P, p.a, p.l0, tuple(q), tuple(dq), tuple(f), weight)
        rhs = (
            f
            - np.array(dyn.coriolis_vector(p, tuple(q), tuple(dq)))
            - np.array(dyn.robot_gravity_vector(p, tuple(q)))
            - weight * np.array(dyn.com_height_gradient(p, tuple(q)))
        )
        assert np.array(ddq) == pytest.approx(np.linalg.solve(mass(p, q), rhs), rel=1e-10, abs=1e-12)


@pytest.mark.parametrize("name", ALL)
def test_static_holding_force_gives_zero_acceleration(name):
    p = ALL[name]
    P = dyn.pack_parameters(p)
    for q, _ in workspace_states(p, 10, seed=45):
        hold = dyn.gravity_vector(p, tuple(q))
        ddq = dyn.accelerations(P, p.a, p.l0, tuple(q), (0.0, 0.0, 0.0, 0.0), hold, p.m_h * p.g)
        assert np.max(np.abs(ddq)) < 1e-12


def test_accelerations_reject_impossible_legs_naming_them():
    p = ROBOT
    with pytest.raises(ValueError, match="roll"):
        dyn.accelerations(
            dyn.pack_parameters(p), p.a, p.l0, (0.5, 2.0, -1.0, 0.0), (0.0,) * 4, (0.0,) * 4, 0.0
        )
    with pytest.raises(ValueError, match="pitch"):
        dyn.accelerations(
            dyn.pack_parameters(p), p.a, p.l0, (3.0, 0.5, 0.5, 0.0), (0.0,) * 4, (0.0,) * 4, 0.0
        )
    with pytest.raises(ValueError, match="q must have 4 entries"):
        dyn.mass_matrix(p, (0.5, 0.5, 0.5))


@pytest.mark.parametrize("name", ["robot", "general"])
def test_energy_is_conserved_under_constant_joint_forces(name):
    """RK4 without damping: E = T + V - F.q is constant when F and the weight are constant."""
    p = ALL[name]
    P = dyn.pack_parameters(p)
    weight = p.m_h * p.g
    q = joint_state(p, 0.0, math.radians(4.0), math.radians(-3.0), 0.2)
    dq = np.array([0.05, -0.08, 0.03, 0.6])
    # hold the start pose statically plus a small imbalance so that the platform moves but stays inside
    f = np.array(dyn.gravity_vector(p, tuple(q))) + np.array([2.0, -3.0, 1.0, 0.5])

    def energy(q, dq):
        return dyn.kinetic_energy(p, tuple(q), tuple(dq)) + dyn.potential_energy(p, tuple(q)) - f @ q

    def rate(state):
        x, v = state[:4], state[4:]
        return np.concatenate([v, dyn.accelerations(P, p.a, p.l0, tuple(x), tuple(v), tuple(f), weight)])

    state = np.concatenate([q, dq])
    e0 = energy(q, dq)
    dt = 1e-3
    for _ in range(500):
        k1 = rate(state)
        k2 = rate(state + 0.5 * dt * k1)
        k3 = rate(state + 0.5 * dt * k2)
        k4 = rate(state + dt * k3)
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    t_end = dyn.kinetic_energy(p, tuple(state[:4]), tuple(state[4:]))
    assert np.max(np.abs(state[:3] - q[:3])) > 1e-3  # it did move
    assert abs(energy(state[:4], state[4:]) - e0) < 1e-9 * max(t_end, 1.0)


# ---------------------------------------------------------------------------------------------------
# the generated module is up to date


def test_generated_module_header():
    text = Path(gen.__file__).read_text(encoding="utf-8")
    head = text.splitlines()[:3]
    assert head[0] == "# GENERATED FILE - do not edit by hand."
    assert "python -m plant_fmu.generate_dynamics" in head[1] and "plant_fmu/generate_dynamics.py" in head[1]
    assert "import numpy" not in text and "import sympy" not in text


@pytest.mark.skipif(
    importlib.util.find_spec("sympy") is None,
    reason="sympy is not installed; it is needed only to regenerate plant_fmu/dynamics_generated.py",
)
@pytest.mark.slow  # sympy regenerates the model terms
def test_generated_module_matches_the_generator():
    from plant_fmu.generate_dynamics import generate_source, generate_sources

    committed = Path(gen.__file__).read_text(encoding="utf-8")
    assert generate_source() == committed, (
        "plant_fmu/dynamics_generated.py is stale: run `python -m plant_fmu.generate_dynamics`"
    )
    for target, text in generate_sources().items():  # the Python module and the native C twin
        assert target.read_text(encoding="utf-8") == text, (
            f"{target.name} is stale: run `python -m plant_fmu.generate_dynamics`"
        )
