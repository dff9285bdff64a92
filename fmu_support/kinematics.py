"""Closed-form kinematics of the three vertical pistons on the yaw turntable (docs/model.md, section 2).

Joint coordinates q = [l1, l2, l3, gamma]; pose p = [p_z, alpha, beta] of the panel centre O'.
Joints on the turntable: b1 = (2a, 0), b2 = (-a, sqrt(3) a), b3 = (-a, -sqrt(3) a).
Plain Python on floats (runs inside the FMUs, no numpy).
"""

from __future__ import annotations

import math

SQRT3 = math.sqrt(3.0)


def joint_positions(a: float) -> tuple[tuple[float, float], ...]:
    """Positions (x_i, y_i) of the three piston joints on the turntable [m]."""
    return ((2.0 * a, 0.0), (-a, SQRT3 * a), (-a, -SQRT3 * a))


def inverse_kinematics(
    a: float, l0: float, pz: float, alpha: float, beta: float
) -> tuple[float, float, float]:
    """Leg lengths (l1, l2, l3) [m] for the panel pose (p_z [m], alpha, beta [rad])."""
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    sb = math.sin(beta)
    base = l0 + pz
    tilt = a * ca * sb
    roll = SQRT3 * a * sa
    return base - 2.0 * tilt, base + roll + tilt, base - roll + tilt


def inverse_rates(
    a: float, alpha: float, beta: float, dpz: float, dalpha: float, dbeta: float
) -> tuple[float, float, float]:
    """Leg rates (dl1, dl2, dl3) [m/s] for the pose rates (dp_z [m/s], dalpha, dbeta [rad/s])."""
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    sb = math.sin(beta)
    cb = math.cos(beta)
    out = []
    for x, y in joint_positions(a):
        out.append(dpz + (y * ca + x * sa * sb) * dalpha - x * ca * cb * dbeta)
    return out[0], out[1], out[2]


def forward_kinematics(a: float, l0: float, l1: float, l2: float, l3: float) -> tuple[float, float, float]:
    """Panel pose (p_z [m], alpha [rad], beta [rad]) from the leg lengths; exact inverse of the IK.

    Raises ``ValueError`` when the legs describe no pose (|l2 - l3| >= 2 sqrt(3) a or a too steep pitch).
    """
    pz = (l1 + l2 + l3) / 3.0 - l0
    s_alpha = (l2 - l3) / (2.0 * SQRT3 * a)
    if not -1.0 < s_alpha < 1.0:
        raise ValueError(f"legs l2={l2!r} m, l3={l3!r} m describe no roll angle for a={a!r} m")
    alpha = math.asin(s_alpha)
    s_beta = (0.5 * (l2 + l3) - l1) / (3.0 * a * math.cos(alpha))
    if not -1.0 < s_beta < 1.0:
        raise ValueError(f"legs l1={l1!r}, l2={l2!r}, l3={l3!r} m describe no pitch angle for a={a!r} m")
    return pz, alpha, math.asin(s_beta)


def pose_jacobian(
    a: float, alpha: float, beta: float
) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """Rows J_z, J_alpha, J_beta of J_p = dp/dq (eq. 5), each over q = [l1, l2, l3, gamma]."""
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    sb = math.sin(beta)
    cb = math.cos(beta)
    third = 1.0 / 3.0
    j_z = (third, third, third, 0.0)
    k_a = 1.0 / (2.0 * SQRT3 * a * ca)
    j_alpha = (0.0, k_a, -k_a, 0.0)
    k_b = 1.0 / (6.0 * a * ca * ca * cb)
    cross = SQRT3 * sa * sb
    j_beta = (-2.0 * ca * k_b, (ca + cross) * k_b, (ca - cross) * k_b, 0.0)
    return j_z, j_alpha, j_beta


def forward_rates(
    a: float, alpha: float, beta: float, dl1: float, dl2: float, dl3: float
) -> tuple[float, float, float]:
    """Pose rates (dp_z [m/s], dalpha, dbeta [rad/s]) from the leg rates at the pose (alpha, beta).

    Each row is added left to right from 0.0, as Python 3.11's float sum() does (3.12+ compensates it).
    """
    j_z, j_alpha, j_beta = pose_jacobian(a, alpha, beta)
    return (
        0.0 + j_z[0] * dl1 + j_z[1] * dl2 + j_z[2] * dl3,
        0.0 + j_alpha[0] * dl1 + j_alpha[1] * dl2 + j_alpha[2] * dl3,
        0.0 + j_beta[0] * dl1 + j_beta[1] * dl2 + j_beta[2] * dl3,
    )
