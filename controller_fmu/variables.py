"""Variable tables of the ``FuzzyDSCController`` and ``MotionReference`` FMUs, shared by every back-end.

The order is the value-reference order: append new variables at the end.
"""

from __future__ import annotations

from dataclasses import fields

from fmu_support.variables import FmuTable, Variable, real, variables
from plant_fmu.parameters import DESCRIPTIONS, ROBOT_FIELDS, UNITS, PlatformParameters

from .dsc import DSCGains
from .fuzzy import DELTA_GAMMA_DEFAULT, DELTA_L_DEFAULT, fuzzy_parameter_table
from .observer_dsc import LAW_PAPER, ObserverGains
from .reference import SETTING_UNITS, ReferenceSettings

_ROBOT = PlatformParameters()
_GAINS = DSCGains()
_OBSERVER = ObserverGains()

# ---------------------------------------------------------------------------------------------- controller
POSE_REF = (
    real("pz_ref", "input", 0.0, "m", "Reference heave of the panel centre"),
    real("alpha_ref", "input", 0.0, "rad", "Reference roll"),
    real("beta_ref", "input", 0.0, "rad", "Reference pitch"),
    real("gamma_ref", "input", 0.0, "rad", "Reference yaw"),
    real("dpz_ref", "input", 0.0, "m/s", "Reference heave rate"),
    real("dalpha_ref", "input", 0.0, "rad/s", "Reference roll rate"),
    real("dbeta_ref", "input", 0.0, "rad/s", "Reference pitch rate"),
    real("dgamma_ref", "input", 0.0, "rad/s", "Reference yaw rate"),
)
MEASURED = (
    real("l1", "input", _ROBOT.l0, "m", "Measured length of piston 1"),
    real("l2", "input", _ROBOT.l0, "m", "Measured length of piston 2"),
    real("l3", "input", _ROBOT.l0, "m", "Measured length of piston 3"),
    real("gamma", "input", 0.0, "rad", "Measured yaw angle"),
    real("dl1", "input", 0.0, "m/s", "Measured rate of piston 1"),
    real("dl2", "input", 0.0, "m/s", "Measured rate of piston 2"),
    real("dl3", "input", 0.0, "m/s", "Measured rate of piston 3"),
    real("dgamma", "input", 0.0, "rad/s", "Measured yaw rate"),
)
CONTROLLER_INPUTS = POSE_REF + MEASURED
_ALL_INPUTS = tuple(v.name for v in CONTROLLER_INPUTS)
_COMMANDS = (("F1", "N"), ("F2", "N"), ("F3", "N"), ("tau_gamma", "N.m"))
_POSE_INPUTS = ("pz_ref", "alpha_ref", "beta_ref")
_JOINT_INPUTS = tuple((*_POSE_INPUTS, f"l{i}") for i in (1, 2, 3)) + (("gamma_ref", "gamma"),)

COMMANDS = tuple(
    real(n, "output", 0.0, u, f"Command {n} after saturation to F_max/tau_max", depends_on=_ALL_INPUTS)
    for n, u in _COMMANDS
)
UNSATURATED = tuple(
    real(f"{n}_unsaturated", "output", 0.0, u, f"Command {n} before saturation", depends_on=_ALL_INPUTS)
    for n, u in _COMMANDS
)
ERRORS = tuple(
    real(n, "output", 0.0, u, "Tracking error e1 = q - q_ref", depends_on=deps)
    for (n, u), deps in zip((("e_l1", "m"), ("e_l2", "m"), ("e_l3", "m"), ("e_gamma", "rad")), _JOINT_INPUTS)
)
FEED_FORWARD = tuple(
    real(n, "output", 0.0, u, "Fuzzy feed-forward part of the command", depends_on=deps)
    for (n, u), deps in zip((("F_ff1", "N"), ("F_ff2", "N"), ("F_ff3", "N"), ("F_ff4", "N.m")), _JOINT_INPUTS)
)
CONTROLLER_OUTPUTS = COMMANDS + UNSATURATED + ERRORS + FEED_FORWARD
"""Real outputs, in the order the core publishes them."""

GAINS = (
    real("k1", "parameter", _GAINS.k1, "1/s", "DSC gain of the position error e1"),
    real("tau", "parameter", _GAINS.tau, "s", "DSC filter time constant"),
    real("k2", "parameter", _GAINS.k2, "1/s", "DSC gain of the velocity error e2"),
    real("rho", "parameter", _GAINS.rho, "1", "Bound of the unknown dynamics (robust term rho^2/(2 eps))"),
    real("eps", "parameter", _GAINS.eps, "1", "Young's-inequality constant of the robust term"),
)
FUZZY = tuple(
    real(name, "parameter", default, unit, text) for name, default, unit, text in fuzzy_parameter_table()
)
NOMINAL_ROBOT = tuple(
    real(
        name,
        "parameter",
        float(getattr(_ROBOT, name)),
        UNITS[name],
        f"Nominal model: {DESCRIPTIONS[name][0].lower()}{DESCRIPTIONS[name][1:]}",
    )
    for name in ROBOT_FIELDS
)

LOAD_ESTIMATE = tuple(
    real(
        n,
        "output",
        0.0,
        u,
        "Load estimate d_hat of the disturbance observer (control_law = 1; 0 otherwise)",
        depends_on=_ALL_INPUTS,
    )
    for n, u in (("d_hat1", "N"), ("d_hat2", "N"), ("d_hat3", "N"), ("d_hat4", "N.m"))
)
"""Outputs appended after the original ones: the observer's load estimate, in the order the core publishes."""

OBSERVER = (
    Variable(
        "control_law",
        "Integer",
        "parameter",
        LAW_PAPER,
        description="0: the paper's DSC (Fuzzy-DSC when use_fuzzy), 1: observer DSC (needs use_fuzzy = false)",
    ),
    real(
        "observer_bandwidth_l",
        "parameter",
        _OBSERVER.observer_bandwidth_l,
        "1/s",
        "Observer DSC: bandwidth L of the disturbance observer on the legs",
    ),
    real(
        "observer_bandwidth_gamma",
        "parameter",
        _OBSERVER.observer_bandwidth_gamma,
        "1/s",
        "Observer DSC: bandwidth L of the disturbance observer on yaw",
    ),
)
"""Parameters of the third control law (controller_fmu/observer_dsc.py)."""

CONTROLLER = FmuTable(
    model_name="FuzzyDSCController",
    description=(
        "DSC + Sugeno fuzzy feed-forward controller of the 4-DOF driving-simulator platform; "
        "reference pose in, piston forces and yaw torque out (direct feedthrough)"
    ),
    variables=variables(
        CONTROLLER_INPUTS,
        CONTROLLER_OUTPUTS,
        (
            Variable(
                "use_fuzzy", "Boolean", "parameter", True, description="true: Fuzzy-DSC, false: pure DSC"
            ),
        ),
        GAINS,
        (
            real(
                "delta_l",
                "parameter",
                DELTA_L_DEFAULT,
                "m",
                "Membership breakpoint of the leg channels F1..F3",
            ),
            real(
                "delta_gamma",
                "parameter",
                DELTA_GAMMA_DEFAULT,
                "rad",
                "Membership breakpoint of the yaw channel F4",
            ),
        ),
        FUZZY,
        (
            Variable(
                "nominal_model",
                "Integer",
                "parameter",
                0,
                description="Controller's nominal model: 0 reduced small-angle model, 1 exact robot model",
            ),
        ),
        NOMINAL_ROBOT,
        (
            real("F_max", "parameter", 2000.0, "N", "Saturation of each piston command"),
            real("tau_max", "parameter", 300.0, "N.m", "Saturation of the yaw command"),
        ),
        LOAD_ESTIMATE,
        OBSERVER,
    ),
)
"""The FuzzyDSCController FMU (direct feedthrough from the reference and the measurement)."""

# ---------------------------------------------------------------------------------------------- reference
_SETTINGS = ReferenceSettings()
_SETTING_TEXT = {
    "ramp_time": "Time constant t_r of the start-up factor 1 - exp(-(t/t_r)^2) (profile 0)",
    "step_period": "Time between two steps (profile 1)",
    "step_transition": "Duration of the smooth blend of each step (profile 1)",
}
REFERENCE_OUTPUTS = tuple(real(v.name, "output", 0.0, v.unit or "", v.description) for v in POSE_REF)
"""The eight reference outputs: the controller's reference inputs, same names, units and texts."""

SETTINGS = tuple(
    real(
        f.name,
        "parameter",
        float(getattr(_SETTINGS, f.name)),
        SETTING_UNITS[f.name],
        _SETTING_TEXT.get(f.name) or f"{f.name.replace('_', ' ').capitalize()} of the sinusoids/steps",
    )
    for f in fields(ReferenceSettings)
    if f.name not in ("profile", "table_file")
)
GEOMETRY = tuple(
    real(n, "parameter", float(getattr(_ROBOT, n)), UNITS[n], DESCRIPTIONS[n])
    for n in ("a", "l0", "l_min", "l_max")
)

REFERENCE = FmuTable(
    model_name="MotionReference",
    description="Reference pose (heave, roll, pitch, yaw) and its rates for the 4-DOF platform",
    variables=variables(
        REFERENCE_OUTPUTS,
        (
            Variable(
                "workspace_violations",
                "Integer",
                "output",
                0,
                description="Number of output samples whose legs fall outside [l_min, l_max]",
            ),
            Variable(
                "profile",
                "Integer",
                "parameter",
                _SETTINGS.profile,
                description="0 sinusoids (paper-like), 1 smoothed steps, 2 CSV time table",
            ),
        ),
        SETTINGS,
        (
            Variable(
                "table_file",
                "String",
                "parameter",
                "",
                description="CSV file with columns time,pz,alpha,beta,gamma (profile 2); a bare file "
                "name is looked up in the FMU's resources first, other relative paths are taken from the "
                "working directory",
            ),
        ),
        GEOMETRY,
    ),
)
"""The MotionReference FMU (no inputs)."""
