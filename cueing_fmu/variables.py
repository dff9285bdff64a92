"""Variable table of the ``MotionCueing`` FMU, shared by every back-end.

The order is the value-reference order: append new variables at the end.
"""

from __future__ import annotations

from dataclasses import fields

from fmu_support.preview import PREVIEW_POINTS, PREVIEW_SIGNALS, PREVIEW_SPACING, PREVIEW_UNITS, preview_name
from fmu_support.variables import FmuTable, Variable, real, variables

from .washout import FLAG_NAMES, UNITS, CueingSettings

_S = CueingSettings()

HEAD_INPUTS = (
    real("f_x", "input", 0.0, "m/s2", "Vehicle specific force at the driver's head, x (forward)"),
    real("f_y", "input", 0.0, "m/s2", "Vehicle specific force at the driver's head, y (left)"),
    real("f_z", "input", _S.g, "m/s2", "Vehicle specific force at the driver's head, z (up; g at rest)"),
    real("omega_x", "input", 0.0, "rad/s", "Vehicle angular velocity about x (roll rate)"),
    real("omega_y", "input", 0.0, "rad/s", "Vehicle angular velocity about y (pitch rate)"),
    real("omega_z", "input", 0.0, "rad/s", "Vehicle angular velocity about z (yaw rate)"),
)
PREVIEW_INPUTS = tuple(
    real(
        preview_name(name, k),
        "input",
        0.0,
        PREVIEW_UNITS[name],
        f"Preview of {name} at t + {(k + 1) * PREVIEW_SPACING:g} s (algorithm 1)",
    )
    for name in PREVIEW_SIGNALS
    for k in range(PREVIEW_POINTS)
)
REFERENCES = (
    real("pz_ref", "output", 0.0, "m", "Reference heave of the panel centre"),
    real("alpha_ref", "output", 0.0, "rad", "Reference roll"),
    real("beta_ref", "output", 0.0, "rad", "Reference pitch"),
    real("gamma_ref", "output", 0.0, "rad", "Reference yaw"),
    real("dpz_ref", "output", 0.0, "m/s", "Reference heave rate"),
    real("dalpha_ref", "output", 0.0, "rad/s", "Reference roll rate"),
    real("dbeta_ref", "output", 0.0, "rad/s", "Reference pitch rate"),
    real("dgamma_ref", "output", 0.0, "rad/s", "Reference yaw rate"),
)
"""Same names, units and descriptions as MotionReference's outputs, so the FMU can replace it."""

TILT = (
    real("theta_tilt", "output", 0.0, "rad", "Tilt-coordination part of the pitch (sustained f_x)"),
    real("phi_tilt", "output", 0.0, "rad", "Tilt-coordination part of the roll (sustained f_y)"),
    real("theta_tilt_rate", "output", 0.0, "rad/s", "Rate of the pitch tilt (never above tilt_rate_max)"),
    real("phi_tilt_rate", "output", 0.0, "rad/s", "Rate of the roll tilt (never above tilt_rate_max)"),
)
REAL_OUTPUTS = REFERENCES + TILT
_FLAG_TEXT = {
    "input_limited": "A scaled input was limited in the last step",
    "tilt_rate_limited": "The tilt-rate limit acted in the last step",
    "tilt_acceleration_limited": "The tilt-acceleration limit acted in the last step",
    "workspace_limited": "The workspace guard scaled the pose towards neutral in the last step",
    "yaw_limited": "The yaw reference was clipped to gamma_max in the last step",
}
FLAGS = tuple(Variable(name, "Boolean", "output", False, description=_FLAG_TEXT[name]) for name in FLAG_NAMES)

_TEXT = {
    "g": "Gravitational acceleration",
    "head_height": "Driver's head above the panel centre (the rotation centre): the lever arm",
    "scale_force": "Scaling of f_x and f_y (tilt channels)",
    "force_limit": "Limit of the scaled f_x and f_y",
    "scale_heave": "Scaling of f_z - g (heave channel)",
    "heave_limit": "Limit of the scaled f_z - g",
    "scale_rate": "Scaling of the angular rates",
    "rate_limit": "Limit of the scaled angular rates",
    "heave_frequency": "Second-order break frequency of the third-order heave high-pass",
    "heave_damping": "Damping ratio of the heave high-pass",
    "heave_break": "First-order break frequency of the heave high-pass",
    "rotation_frequency": "Break frequency of the roll and pitch rate high-pass (algorithm 0)",
    "rotation_damping": "Damping ratio of the roll and pitch rate high-pass (algorithm 0)",
    "yaw_frequency": "Break frequency of the yaw rate high-pass (turntable)",
    "yaw_damping": "Damping ratio of the yaw rate high-pass",
    "tilt_frequency": "Break frequency of the tilt-coordination low-pass (algorithm 0)",
    "tilt_damping": "Damping ratio of the tilt-coordination low-pass (algorithm 0)",
    "tilt_max": "Largest tilt-coordination angle",
    "tilt_rate_max": "Tilt rate limit (below the canal threshold)",
    "tilt_acceleration_max": "Tilt acceleration limit (its lever-arm cue at the head stays sub-threshold)",
    "tilt_gain": "Tilt tracker: rate command per rad of angle error (algorithm 0)",
    "mpc_w_force": "Predictive cueing: weight of the perceived specific-force error",
    "mpc_w_rate": "Predictive cueing: weight of the perceived angular-rate error",
    "mpc_w_angle": "Predictive cueing: weight of the platform angles",
    "rotation_acceleration_max": "Predictive cueing: bound of the planned rotation accelerations",
    "a": "Inradius of the equilateral joint triangle (workspace guard)",
    "l0": "Piston length at the home pose (workspace guard)",
    "l_min": "Lower stroke limit of each piston (workspace guard)",
    "l_max": "Upper stroke limit of each piston (workspace guard)",
    "stroke_reserve": "Share of the stroke the workspace guard keeps free at both ends",
    "gamma_max": "Largest turntable yaw reference",
}
SETTINGS = tuple(
    real(f.name, "parameter", float(getattr(_S, f.name)), UNITS[f.name], _TEXT[f.name])
    for f in fields(CueingSettings)
    if f.name not in ("algorithm", "mpc_iterations", "use_preview")
)

MOTION_CUEING = FmuTable(
    model_name="MotionCueing",
    description=(
        "Motion cueing for the 4-DOF platform: classical washout (Reid & Nahon), predictive MPC with the "
        "vehicle's preview, or none; vehicle head signals in, platform references out"
    ),
    variables=variables(
        HEAD_INPUTS,
        PREVIEW_INPUTS,
        REAL_OUTPUTS,
        FLAGS,
        (
            Variable(
                "algorithm",
                "Integer",
                "parameter",
                _S.algorithm,
                description="0 classical washout, 1 improved (predictive, MPC with preview), 2 none (neutral)",
            ),
            Variable(
                "mpc_iterations",
                "Integer",
                "parameter",
                _S.mpc_iterations,
                description="Predictive cueing: projected-gradient (FISTA) iterations per plan",
            ),
            Variable(
                "use_preview",
                "Boolean",
                "parameter",
                True,
                description="Predictive cueing: use the preview inputs (false: hold the present inputs)",
            ),
        ),
        SETTINGS,
    ),
)
"""The MotionCueing FMU (no direct feedthrough: outputs follow the inputs held over the last step)."""
