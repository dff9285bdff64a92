"""Exact nonlinear dynamics M(q) ddq + C(q, dq) dq + D(q) + w Z(q) = F of the platform (docs/model.md, section 3).

Thin, documented API over the generated module :mod:`plant_fmu.dynamics_generated` (written by
``python -m plant_fmu.generate_dynamics``). Plain Python on floats, stdlib only: it runs inside the FMUs.

Coordinates and units: q = (l1, l2, l3, gamma) [m, m, m, rad], dq [m/s, rad/s], F = (F1, F2, F3, tau_gamma)
[N, N, N, N*m]. M is in kg on the legs, kg*m on the leg-yaw coupling and kg*m^2 on yaw. D is the robot's
own gravity, Z = dz_h/dq the gradient of the person's CoM height [1 on the legs, m/rad on yaw], and w the
person's current weight [N], so the person's gravity load is w Z.
"""

from __future__ import annotations

import math

from fmu_support.kinematics import SQRT3, forward_kinematics

from .dynamics_generated import PARAMETER_ORDER, model_terms
from .parameters import PlatformParameters

Vector4 = tuple[float, float, float, float]
Matrix4 = tuple[Vector4, Vector4, Vector4, Vector4]

_PERSON_FIELDS = ("m_h", "x_h", "y_h", "h_h", "I_hx", "I_hy", "I_hz")
_PIVOT_TOLERANCE = 1e-12
"""Smallest accepted LDL^T pivot relative to its diagonal entry (below it M counts as not positive definite)."""


def pack_parameters(p: PlatformParameters) -> tuple[float, ...]:
    """Parameter tuple P for :func:`model_terms`, in the order PARAMETER_ORDER [SI units]."""
    return tuple(float(getattr(p, name)) for name in PARAMETER_ORDER)


def pack_robot_parameters(p: PlatformParameters) -> tuple[float, ...]:
    """Parameter tuple P of the robot alone (person's mass, CoM and inertia zeroed) [SI units]."""
    return tuple(0.0 if name in _PERSON_FIELDS else float(getattr(p, name)) for name in PARAMETER_ORDER)


def _tilt(p: PlatformParameters, q) -> tuple[float, float]:
    """Panel roll and pitch (alpha, beta) [rad] of the joint vector q; ValueError for impossible legs."""
    if len(q) != 4:
        raise ValueError(f"q must have 4 entries (l1, l2, l3, gamma), got {q!r}")
    _, alpha, beta = forward_kinematics(p.a, p.l0, q[0], q[1], q[2])
    return alpha, beta


def _terms(p: PlatformParameters, q, dq=(0.0, 0.0, 0.0, 0.0)) -> tuple[float, ...]:
    """All 22 generated model terms at (q, dq) with the person included."""
    if len(dq) != 4:
        raise ValueError(f"dq must have 4 entries (dl1, dl2, dl3, dgamma), got {dq!r}")
    alpha, beta = _tilt(p, q)
    return model_terms(pack_parameters(p), alpha, beta, dq[0], dq[1], dq[2], dq[3])


def _unpack_matrix(t) -> Matrix4:
    """Full symmetric 4x4 matrix from the 10 upper-triangle entries (M11, M12, ..., M44)."""
    m11, m12, m13, m14, m22, m23, m24, m33, m34, m44 = t[:10]
    return ((m11, m12, m13, m14), (m12, m22, m23, m24), (m13, m23, m33, m34), (m14, m24, m34, m44))


def mass_matrix(p: PlatformParameters, q) -> Matrix4:
    """Joint-space mass matrix M(q) of robot plus person (4x4, symmetric) [kg, kg*m, kg*m^2]."""
    return _unpack_matrix(_terms(p, q))


def coriolis_vector(p: PlatformParameters, q, dq) -> Vector4:
    """Coriolis/centrifugal/gyroscopic forces h = C(q, dq) dq of robot plus person [N, N, N, N*m]."""
    t = _terms(p, q, dq)
    return t[10], t[11], t[12], t[13]


def robot_gravity_vector(p: PlatformParameters, q) -> Vector4:
    """Gravity of the robot alone D = (m_2 + m_p/3) g [1, 1, 1, 0] [N]; m_dc is not lifted."""
    t = _terms(p, q)
    return t[14], t[15], t[16], t[17]


def com_height_gradient(p: PlatformParameters, q) -> Vector4:
    """Z = dz_h/dq, gradient of the person's CoM height [1, 1, 1, m/rad]; the person's load is w Z."""
    t = _terms(p, q)
    return t[18], t[19], t[20], t[21]


def gravity_vector(p: PlatformParameters, q) -> Vector4:
    """Total static gravity D_robot + m_h g Z of robot plus the person at its nominal weight [N, N*m]."""
    return _static_gravity(p, _terms(p, q))


def _static_gravity(p: PlatformParameters, t) -> Vector4:
    """D_robot + m_h g Z from the generated terms ``t`` [N, N*m]."""
    w = p.m_h * p.g
    return t[14] + w * t[18], t[15] + w * t[19], t[16] + w * t[20], t[17] + w * t[21]


def model(p: PlatformParameters, q, dq) -> tuple[Matrix4, Vector4, Vector4]:
    """M(q), h = C(q, dq) dq and the static gravity D(q) of :func:`gravity_vector`, from one evaluation."""
    t = _terms(p, q, dq)
    return _unpack_matrix(t), (t[10], t[11], t[12], t[13]), _static_gravity(p, t)


def person_com_height(p: PlatformParameters, q) -> float:
    """Height z_h of the person's CoM above the home panel centre (l0 dropped) [m]."""
    alpha, beta = _tilt(p, q)
    pz = (q[0] + q[1] + q[2]) / 3.0 - p.l0
    ca = math.cos(alpha)
    return pz + p.y_h * math.sin(alpha) - p.x_h * ca * math.sin(beta) + p.h_h * ca * math.cos(beta)


def kinetic_energy(p: PlatformParameters, q, dq) -> float:
    """Kinetic energy T = dq^T M(q) dq / 2 of robot plus person [J] (added left to right from 0.0)."""
    m = mass_matrix(p, q)
    total = 0.0
    for i in range(4):
        for j in range(4):
            total += dq[i] * m[i][j] * dq[j]
    return 0.5 * total


def potential_energy(p: PlatformParameters, q) -> float:
    """Potential energy g [m_2 (l1 + l2 + l3) + m_p p_z] + m_h g z_h, with p_z = mean(l) - l0 [J].

    Its gradient is :func:`gravity_vector`; the constant offset (l0 dropped from z_h) has no effect.
    """
    pz = (q[0] + q[1] + q[2]) / 3.0 - p.l0
    robot = p.g * (p.m_2 * (q[0] + q[1] + q[2]) + p.m_p * pz)
    return robot + p.m_h * p.g * person_com_height(p, q)


def _solve_ldl(m11, m12, m13, m14, m22, m23, m24, m33, m34, m44, b1, b2, b3, b4) -> Vector4:
    """Solve M x = b for symmetric positive definite M by unrolled LDL^T; ValueError otherwise."""
    d1 = m11
    if not d1 > _PIVOT_TOLERANCE * abs(m11) or not d1 < math.inf:
        raise ValueError(f"matrix is not positive definite: pivot d1 = M11 = {d1!r}")
    l21 = m12 / d1
    l31 = m13 / d1
    l41 = m14 / d1
    d2 = m22 - l21 * m12
    if not d2 > _PIVOT_TOLERANCE * abs(m22):
        raise ValueError(f"matrix is not positive definite: pivot d2 = {d2!r} (M22 = {m22!r})")
    u32 = m23 - l31 * m12
    u42 = m24 - l41 * m12
    l32 = u32 / d2
    l42 = u42 / d2
    d3 = m33 - l31 * m13 - l32 * u32
    if not d3 > _PIVOT_TOLERANCE * abs(m33):
        raise ValueError(f"matrix is not positive definite: pivot d3 = {d3!r} (M33 = {m33!r})")
    u43 = m34 - l41 * m13 - l42 * u32
    l43 = u43 / d3
    d4 = m44 - l41 * m14 - l42 * u42 - l43 * u43
    if not d4 > _PIVOT_TOLERANCE * abs(m44):
        raise ValueError(f"matrix is not positive definite: pivot d4 = {d4!r} (M44 = {m44!r})")
    y2 = b2 - l21 * b1
    y3 = b3 - l31 * b1 - l32 * y2
    y4 = b4 - l41 * b1 - l42 * y2 - l43 * y3
    x4 = y4 / d4
    x3 = y3 / d3 - l43 * x4
    x2 = y2 / d2 - l32 * x3 - l42 * x4
    x1 = b1 / d1 - l21 * x2 - l31 * x3 - l41 * x4
    return x1, x2, x3, x4


def solve_spd4(m_entries, rhs) -> Vector4:
    """Solve M x = rhs for the SPD 4x4 M given as (M11, M12, M13, M14, M22, M23, M24, M33, M34, M44).

    Unrolled LDL^T in plain Python (no square roots, no lists); raises ValueError naming the failing pivot
    when M is not positive definite.
    """
    if len(m_entries) != 10 or len(rhs) != 4:
        raise ValueError(
            f"need 10 upper-triangle entries and 4 right-hand sides, got {len(m_entries)} and {len(rhs)}"
        )
    return _solve_ldl(*m_entries, *rhs)


def accelerations(P, a, l0, q, dq, F, weight) -> Vector4:
    """Joint accelerations ddq = M^-1 (F - h - D_robot - weight Z) [m/s^2, rad/s^2]; the integrator hot path.

    P: :func:`pack_parameters` tuple; a, l0 [m]: geometry (only a matters, l0 is passed for the
    kinematics' checks); q [m, rad], dq [m/s, rad/s]; F = (F1, F2, F3, tau_gamma) [N, N*m] actuator plus
    external joint forces; weight [N]: the person's current weight (m_h g plus its variation and any
    extra vertical force at the CoM). One model evaluation per call. Raises ValueError for impossible legs.
    """
    l1, l2, l3 = q[0], q[1], q[2]
    s_alpha = (l2 - l3) / (2.0 * SQRT3 * a)
    if not -1.0 < s_alpha < 1.0:
        forward_kinematics(a, l0, l1, l2, l3)  # raises the ValueError naming the legs
    alpha = math.asin(s_alpha)
    s_beta = (0.5 * (l2 + l3) - l1) / (3.0 * a * math.cos(alpha))
    if not -1.0 < s_beta < 1.0:
        forward_kinematics(a, l0, l1, l2, l3)
    (m11, m12, m13, m14, m22, m23, m24, m33, m34, m44, h1, h2, h3, h4, d1, d2, d3, d4, z1, z2, z3, z4) = (
        model_terms(P, alpha, math.asin(s_beta), dq[0], dq[1], dq[2], dq[3])
    )
    return _solve_ldl(
        m11,
        m12,
        m13,
        m14,
        m22,
        m23,
        m24,
        m33,
        m34,
        m44,
        F[0] - h1 - d1 - weight * z1,
        F[1] - h2 - d2 - weight * z2,
        F[2] - h3 - d3 - weight * z3,
        F[3] - h4 - d4 - weight * z4,
    )
