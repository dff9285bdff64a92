"""Variable table of the ``VehicleManoeuvre`` FMU, shared by every back-end.

The order is the value-reference order: append new variables at the end.
"""

from __future__ import annotations

from dataclasses import fields

from fmu_support.preview import PREVIEW_POINTS, PREVIEW_SIGNALS, PREVIEW_SPACING, PREVIEW_UNITS, preview_name
from fmu_support.variables import FmuTable, Variable, real, variables

from .core import IntegrationSettings
from .parameters import DESCRIPTIONS, UNITS, DriverSettings, ManoeuvreSettings, VehicleParameters

_VEHICLE = VehicleParameters()
_DRIVER = DriverSettings()
_MANOEUVRE = ManoeuvreSettings()

HEAD = (
    real("f_x", "output", 0.0, "m/s2", "Specific force at the driver's head, vehicle x (forward), f = a - g"),
    real("f_y", "output", 0.0, "m/s2", "Specific force at the driver's head, vehicle y (left)"),
    real(
        "f_z", "output", _VEHICLE.g, "m/s2", "Specific force at the driver's head, vehicle z (up); g at rest"
    ),
    real("omega_x", "output", 0.0, "rad/s", "Angular velocity of the vehicle body about x (roll rate)"),
    real("omega_y", "output", 0.0, "rad/s", "Angular velocity of the vehicle body about y (pitch rate)"),
    real("omega_z", "output", 0.0, "rad/s", "Angular velocity of the vehicle body about z (yaw rate)"),
)
DIAGNOSTICS = (
    real("vehicle_speed", "output", _MANOEUVRE.speed, "m/s", "Speed of the centre of gravity"),
    real("yaw_rate", "output", 0.0, "rad/s", "Yaw rate of the single-track model"),
    real("x_position", "output", 0.0, "m", "Earth X position of the centre of gravity"),
    real("y_position", "output", 0.0, "m", "Earth Y position of the centre of gravity (left)"),
    real("yaw", "output", 0.0, "rad", "Yaw angle (heading)"),
    real("lateral_offset", "output", 0.0, "m", "Lateral offset from the lane centres (manoeuvre 0), else Y"),
    real("steering_angle", "output", 0.0, "rad", "Road-wheel steering angle"),
    real("a_x", "output", 0.0, "m/s2", "Longitudinal acceleration of the centre of gravity"),
    real("a_y", "output", 0.0, "m/s2", "Lateral acceleration of the centre of gravity"),
    real("roll", "output", 0.0, "rad", "Body roll angle (positive right side down)"),
    real("pitch", "output", 0.0, "rad", "Body pitch angle (positive nose down)"),
    real("sideslip", "output", 0.0, "rad", "Sideslip angle at the centre of gravity"),
)
PREVIEW = tuple(
    real(
        preview_name(name, k),
        "output",
        _VEHICLE.g if name == "f_z" else 0.0,
        PREVIEW_UNITS[name],
        f"Preview: {name} at t + {(k + 1) * PREVIEW_SPACING:g} s (the manoeuvre is deterministic)",
    )
    for name in PREVIEW_SIGNALS
    for k in range(PREVIEW_POINTS)
)
REAL_OUTPUTS = HEAD + DIAGNOSTICS + PREVIEW
"""Real outputs in the order the slave publishes them: head signals, diagnostics, preview."""

COUNTS = (
    Variable(
        "manoeuvre_phase",
        "Integer",
        "output",
        0,
        description="0 before the manoeuvre, 1 during it, 2 after it",
    ),
    Variable(
        "cone_hits",
        "Integer",
        "output",
        0,
        description="Number of times a body corner left the ISO 3888-1 cone lanes (manoeuvre 0)",
    ),
)

MANOEUVRE = (
    Variable(
        "manoeuvre",
        "Integer",
        "parameter",
        _MANOEUVRE.manoeuvre,
        description="0 ISO 3888-1 double lane change, 1 braking, 2 sine steer, 3 CSV table of head signals",
    ),
    *(
        real(f.name, "parameter", float(getattr(_MANOEUVRE, f.name)), UNITS[f.name], DESCRIPTIONS[f.name])
        for f in fields(ManoeuvreSettings)
        if f.name not in ("manoeuvre", "sine_periods", "table_file")
    ),
    Variable(
        "sine_periods",
        "Integer",
        "parameter",
        _MANOEUVRE.sine_periods,
        description="Sine steer: number of periods",
    ),
    Variable(
        "table_file",
        "String",
        "parameter",
        "",
        description="CSV with columns time,f_x,f_y,f_z,omega_x,omega_y,omega_z (manoeuvre 3); a bare file "
        "name is looked up in the FMU's resources first",
    ),
)
VEHICLE = tuple(
    real(f.name, "parameter", float(getattr(_VEHICLE, f.name)), UNITS[f.name], DESCRIPTIONS[f.name])
    for f in fields(VehicleParameters)
)
DRIVER = tuple(
    real(f.name, "parameter", float(getattr(_DRIVER, f.name)), UNITS[f.name], DESCRIPTIONS[f.name])
    for f in fields(DriverSettings)
)
INTEGRATION = (
    real(
        "internal_step",
        "parameter",
        IntegrationSettings().internal_step,
        "s",
        "Fixed Runge-Kutta 4 step of the vehicle simulation (outputs are interpolated between grid points)",
    ),
)

VEHICLE_MANOEUVRE = FmuTable(
    model_name="VehicleManoeuvre",
    description=(
        "Single-track car (Fiala tyres, body roll and pitch) with a path-following driver running a "
        "manoeuvre; specific force and angular velocity at the driver's head (ISO 8855) and their preview"
    ),
    variables=variables(REAL_OUTPUTS, COUNTS, MANOEUVRE, VEHICLE, DRIVER, INTEGRATION),
)
"""The VehicleManoeuvre FMU (no inputs)."""
