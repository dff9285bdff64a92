"""Closed-form kinematics of the three vertical pistons (docs/model.md section 2): round trips and Jacobians."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_support.kinematics import (
    SQRT3,
    forward_kinematics,
    forward_rates,
    inverse_kinematics,
    inverse_rates,
    joint_positions,
    pose_jacobian,
)
from plant_fmu.parameters import PlatformParameters

P = PlatformParameters()
MAX_TILT = math.radians(15.0)


def workspace_poses(n: int, seed: int = 1, a: float = P.a):
    """Random panel poses (p_z [m], alpha, beta [rad]) with |alpha|, |beta| <= 15 deg and legs in the stroke."""
    rng = np.random.default_rng(seed)
    poses = []
    while len(poses) < n:
        pz = rng.uniform(-0.2, 0.2)
        alpha, beta = rng.uniform(-MAX_TILT, MAX_TILT, size=2)
        legs = inverse_kinematics(a, P.l0, pz, alpha, beta)
        if all(P.l_min <= leg <= P.l_max for leg in legs):
            poses.append((pz, float(alpha), float(beta)))
    return poses


def test_joint_triangle_has_inradius_a_and_centroid_at_origin():
    joints = np.array(joint_positions(0.5))
    assert np.allclose(joints.sum(axis=0), 0.0, atol=1e-15)
    assert np.allclose(np.linalg.norm(joints, axis=1), 1.0, atol=1e-15)  # circumradius 2a
    sides = [np.linalg.norm(joints[i] - joints[(i + 1) % 3]) for i in range(3)]
    assert np.allclose(sides, 2.0 * SQRT3 * 0.5, atol=1e-15)


def test_home_pose_gives_equal_legs_l0():
    assert inverse_kinematics(P.a, P.l0, 0.0, 0.0, 0.0) == (P.l0, P.l0, P.l0)
    assert forward_kinematics(P.a, P.l0, P.l0, P.l0, P.l0) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("a", [0.5, 0.35])
def test_inverse_then_forward_kinematics_round_trip(a):
    for pose in workspace_poses(300, seed=2, a=a):
        legs = inverse_kinematics(a, P.l0, *pose)
        back = forward_kinematics(a, P.l0, *legs)
        assert np.max(np.abs(np.subtract(back, pose))) < 1e-12, (pose, back)


def test_forward_then_inverse_kinematics_round_trip():
    rng = np.random.default_rng(3)
    checked = 0
    for legs in rng.uniform(P.l_min, P.l_max, size=(500, 3)):
        try:
            pose = forward_kinematics(P.a, P.l0, *legs)
        except ValueError:
            continue
        back = inverse_kinematics(P.a, P.l0, *pose)
        assert np.max(np.abs(np.subtract(back, legs))) < 1e-12
        checked += 1
    assert checked > 400


def test_inverse_rates_match_finite_differences_of_inverse_kinematics():
    rng = np.random.default_rng(4)
    step = 1e-6
    for pose in workspace_poses(50, seed=5):
        rates = rng.normal(size=3)
        plus = inverse_kinematics(P.a, P.l0, *(np.add(pose, step * rates)))
        minus = inverse_kinematics(P.a, P.l0, *(np.subtract(pose, step * rates)))
        numeric = (np.array(plus) - np.array(minus)) / (2.0 * step)
        analytic = inverse_rates(P.a, pose[1], pose[2], *rates)
        assert np.max(np.abs(numeric - analytic)) < 1e-8


def test_forward_rates_invert_inverse_rates():
    rng = np.random.default_rng(6)
    for _, alpha, beta in workspace_poses(100, seed=7):
        pose_rates = rng.normal(size=3)
        leg_rates = inverse_rates(P.a, alpha, beta, *pose_rates)
        back = forward_rates(P.a, alpha, beta, *leg_rates)
        assert np.max(np.abs(np.subtract(back, pose_rates))) < 1e-12
        leg_rates = rng.normal(size=3)
        again = inverse_rates(P.a, alpha, beta, *forward_rates(P.a, alpha, beta, *leg_rates))
        assert np.max(np.abs(np.subtract(again, leg_rates))) < 1e-12


def test_pose_jacobian_matches_finite_differences_of_forward_kinematics():
    step = 1e-6
    for pose in workspace_poses(50, seed=8):
        legs = np.array(inverse_kinematics(P.a, P.l0, *pose))
        jac = np.array(pose_jacobian(P.a, pose[1], pose[2]))
        assert jac.shape == (3, 4)
        assert np.all(jac[:, 3] == 0.0)  # gamma does not move the panel relative to the turntable
        for i in range(3):
            e = np.zeros(3)
            e[i] = step
            numeric = (
                np.array(forward_kinematics(P.a, P.l0, *(legs + e)))
                - np.array(forward_kinematics(P.a, P.l0, *(legs - e)))
            ) / (2.0 * step)
            assert np.max(np.abs(numeric - jac[:, i])) < 1e-8, (pose, i)


def test_pose_jacobian_at_home_is_the_small_angle_map():
    j_z, j_alpha, j_beta = pose_jacobian(P.a, 0.0, 0.0)
    assert j_z == (1 / 3, 1 / 3, 1 / 3, 0.0)
    assert np.allclose(j_alpha, [0.0, 1.0 / (2.0 * SQRT3 * P.a), -1.0 / (2.0 * SQRT3 * P.a), 0.0], rtol=1e-15)
    assert np.allclose(j_beta, [-1.0 / (3.0 * P.a), 1.0 / (6.0 * P.a), 1.0 / (6.0 * P.a), 0.0], rtol=1e-15)


def test_forward_kinematics_rejects_impossible_roll_naming_the_legs():
    l2, l3 = 0.5 + SQRT3 * P.a, 0.5 - SQRT3 * P.a - 0.01
    with pytest.raises(ValueError, match="roll") as info:
        forward_kinematics(P.a, P.l0, 0.5, l2, l3)
    assert repr(l2) in str(info.value) and repr(l3) in str(info.value)


def test_forward_kinematics_rejects_impossible_pitch_naming_the_legs():
    l1 = 0.5 + 3.0 * P.a + 0.01
    with pytest.raises(ValueError, match="pitch") as info:
        forward_kinematics(P.a, P.l0, l1, 0.5, 0.5)
    assert repr(l1) in str(info.value)


def test_forward_kinematics_rejects_nan_legs():
    with pytest.raises(ValueError):
        forward_kinematics(P.a, P.l0, 0.5, math.nan, 0.5)
