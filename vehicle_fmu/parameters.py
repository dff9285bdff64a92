"""Vehicle, driver and manoeuvre parameters in SI units, validated in one place.

Vehicle: a mid-size saloon, the BMW 320i of the CommonRoad vehicle models (Althoff & Wuersching,
"CommonRoad: Vehicle Models", 2020, vehicle 2: mass, yaw inertia, axle distances, CG height, width,
length, tyre friction p_dy1). Its axle cornering stiffnesses follow CommonRoad's tyre (C = p_ky1 F_z,
p_ky1 = 21.92 1/rad) at the static axle loads; CommonRoad's set is exactly neutral-steer, so the front
axle is softened to 0.7 x that value for steering-system compliance (our assumption), giving an
understeer gradient of 1.1 deg/g (passenger cars: 0.5-4 deg/g, Gillespie, "Fundamentals of Vehicle
Dynamics", 1992, ch. 6). Body roll and pitch: typical passenger-car roll gradient 5 deg/g and pitch
gradient 2 deg/g (Gillespie ch. 8 quotes 3-7 deg/g roll), body-mode frequencies 1.7 Hz (roll; CommonRoad's
roll inertia with the 5 deg/g roll stiffness) and 1.5 Hz (pitch), damping ratio 0.5 (assumed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from fmu_support.checks import check_finite_fields, check_signs

G_STANDARD = 9.81
"""Gravity of the vehicle world [m/s2] (CommonRoad's value)."""

MANOEUVRE_LANE_CHANGE = 0
MANOEUVRE_BRAKING = 1
MANOEUVRE_SINE_STEER = 2
MANOEUVRE_TABLE = 3
MANOEUVRE_NAMES = {0: "ISO 3888-1 double lane change", 1: "braking", 2: "sine steer", 3: "CSV table"}

_STATIC_FRONT_LOAD = 1093.2952 * G_STANDARD * 1.4227171 / (1.1561957 + 1.4227171)
_STATIC_REAR_LOAD = 1093.2952 * G_STANDARD * 1.1561957 / (1.1561957 + 1.4227171)


def _check_fields(obj: Any, positive: tuple[str, ...], non_negative: tuple[str, ...], units: dict) -> None:
    check_finite_fields(obj, skip=[f.name for f in fields(obj) if f.type in ("int", "str")])
    check_signs(obj, positive, non_negative, units)


@dataclass(frozen=True)
class VehicleParameters:
    """Single-track vehicle with body roll and pitch, and the driver's head position [SI units]."""

    m: float = 1093.2952  # total mass [kg] (CommonRoad vehicle 2)
    I_z: float = 1791.5995  # yaw moment of inertia [kg m2] (CommonRoad vehicle 2)
    l_f: float = 1.1561957  # CG to front axle [m] (CommonRoad vehicle 2)
    l_r: float = 1.4227171  # CG to rear axle [m] (CommonRoad vehicle 2)
    h_cg: float = 0.5748690  # CG height [m] (CommonRoad vehicle 2), longitudinal load transfer
    width: float = 1.61  # body width [m] (CommonRoad vehicle 2), ISO 3888-1 lane widths
    length: float = 4.508  # body length [m] (CommonRoad vehicle 2), cone test of the corners
    C_f: float = 0.7 * 21.92 * _STATIC_FRONT_LOAD  # front axle cornering stiffness [N/rad]
    C_r: float = 21.92 * _STATIC_REAR_LOAD  # rear axle cornering stiffness [N/rad]
    mu: float = 1.0489  # tyre-road friction coefficient (CommonRoad p_dy1)
    roll_at_1g: float = math.radians(5.0)  # steady body roll per g of lateral acceleration [rad]
    roll_frequency: float = 1.7  # body roll natural frequency [Hz]
    roll_damping: float = 0.5  # body roll damping ratio [-]
    pitch_at_1g: float = math.radians(2.0)  # steady body pitch per g of longitudinal acceleration [rad]
    pitch_frequency: float = 1.5  # body pitch natural frequency [Hz]
    pitch_damping: float = 0.5  # body pitch damping ratio [-]
    head_x: float = -0.2  # driver's head ahead of the CG, body x [m] (assumed)
    head_y: float = 0.35  # driver's head left of the CG, body y [m] (left-hand drive, assumed)
    head_z: float = 0.55  # driver's head above the CG, body z [m] (assumed)
    g: float = G_STANDARD  # gravity [m/s2]

    def __post_init__(self) -> None:
        _check_fields(
            self,
            (
                "m",
                "I_z",
                "l_f",
                "l_r",
                "width",
                "length",
                "C_f",
                "C_r",
                "mu",
                "roll_frequency",
                "pitch_frequency",
                "roll_damping",
                "pitch_damping",
                "g",
            ),
            ("h_cg", "roll_at_1g", "pitch_at_1g"),
            UNITS,
        )
        for name in ("head_x", "head_y", "head_z"):
            if abs(getattr(self, name)) > 5.0:
                raise ValueError(f"{name} must lie within 5 m of the CG, got {getattr(self, name)!r}")

    @property
    def wheelbase(self) -> float:
        """Wheelbase L = l_f + l_r [m]."""
        return self.l_f + self.l_r


@dataclass(frozen=True)
class DriverSettings:
    """Path-following driver (Kapania & Gerdes 2015 feedforward-feedback steering) and speed keeping."""

    lookahead_distance: float = 14.2  # look-ahead distance x_LA of the lateral error [m] (Kapania & Gerdes)
    lookahead_gain: float = 0.053  # feedback gain k_LA [rad/m] (Kapania & Gerdes)
    feedforward_lead: float = 0.15  # the curvature feedforward looks this far ahead [s] (our tuning)
    lane_margin: float = 0.1  # distance the driver's line keeps from the inside cone line [m]
    steering_lag: float = 0.1  # first-order neuromuscular / steering lag [s] (MacAdam 1981: 0.1-0.2 s)
    steering_max: float = 0.5  # largest road-wheel angle [rad]
    speed_gain: float = 1.0  # proportional speed keeping: a_x = k (v_ref - v) [1/s]

    def __post_init__(self) -> None:
        _check_fields(
            self,
            ("lookahead_distance", "steering_lag", "steering_max", "speed_gain"),
            ("lookahead_gain", "feedforward_lead", "lane_margin"),
            UNITS,
        )
        if self.lane_margin > 1.0:
            raise ValueError(f"lane_margin must be <= 1 m, got {self.lane_margin!r}")


@dataclass(frozen=True)
class ManoeuvreSettings:
    """Which manoeuvre, its speed and timing, and the parameters of each manoeuvre."""

    manoeuvre: int = MANOEUVRE_LANE_CHANGE
    speed: float = 80.0 / 3.6  # initial and kept speed [m/s] (ISO 3888-1: 80 km/h)
    start_time: float = 2.0  # straight driving before the manoeuvre starts [s]
    lane_offset: float = 3.5  # ISO 3888-1 lateral offset of section 3 (right cone lines) [m]
    brake_deceleration: float = 6.0  # braking plateau [m/s2]
    brake_ramp_time: float = 0.5  # duration of the smooth ramps into and out of the plateau [s]
    sine_amplitude: float = math.radians(1.5)  # road-wheel steering amplitude [rad]
    sine_frequency: float = 0.5  # steering frequency [Hz]
    sine_periods: int = 3  # number of full steering periods
    table_file: str = ""  # CSV of recorded head signals (manoeuvre 3)

    def __post_init__(self) -> None:
        if isinstance(self.manoeuvre, bool) or self.manoeuvre not in MANOEUVRE_NAMES:
            raise ValueError(
                "manoeuvre must be 0 (ISO 3888-1 lane change), 1 (braking), 2 (sine steer) or 3 (CSV table), "
                f"got {self.manoeuvre!r}"
            )
        _check_fields(
            self,
            ("speed", "brake_deceleration", "brake_ramp_time", "sine_frequency"),
            ("start_time", "lane_offset", "sine_amplitude"),
            UNITS,
        )
        if (
            isinstance(self.sine_periods, bool)
            or not isinstance(self.sine_periods, int)
            or not (1 <= self.sine_periods <= 1000)
        ):
            raise ValueError(f"sine_periods must be an integer in [1, 1000], got {self.sine_periods!r}")
        if self.speed > 70.0:
            raise ValueError(f"speed must be <= 70 m/s, got {self.speed!r}")
        if self.sine_amplitude > 0.5:
            raise ValueError(f"sine_amplitude must be <= 0.5 rad, got {self.sine_amplitude!r}")
        if (
            self.manoeuvre == MANOEUVRE_BRAKING
            and self.speed / self.brake_deceleration < self.brake_ramp_time
        ):
            raise ValueError(
                f"brake_ramp_time = {self.brake_ramp_time!r} s is longer than the stop takes "
                f"(speed / brake_deceleration = {self.speed / self.brake_deceleration:g} s)"
            )
        if not isinstance(self.table_file, str):
            raise TypeError(f"table_file must be a string, got {self.table_file!r}")
        if self.manoeuvre == MANOEUVRE_TABLE and not self.table_file.strip():
            raise ValueError("table_file must name a CSV file when manoeuvre = 3, got ''")


UNITS: dict[str, str] = {
    "m": "kg",
    "I_z": "kg.m2",
    "l_f": "m",
    "l_r": "m",
    "h_cg": "m",
    "width": "m",
    "length": "m",
    "C_f": "N/rad",
    "C_r": "N/rad",
    "mu": "1",
    "roll_at_1g": "rad",
    "roll_frequency": "Hz",
    "roll_damping": "1",
    "pitch_at_1g": "rad",
    "pitch_frequency": "Hz",
    "pitch_damping": "1",
    "head_x": "m",
    "head_y": "m",
    "head_z": "m",
    "g": "m/s2",
    "lookahead_distance": "m",
    "lookahead_gain": "rad/m",
    "feedforward_lead": "s",
    "lane_margin": "m",
    "steering_lag": "s",
    "steering_max": "rad",
    "speed_gain": "1/s",
    "speed": "m/s",
    "start_time": "s",
    "lane_offset": "m",
    "brake_deceleration": "m/s2",
    "brake_ramp_time": "s",
    "sine_amplitude": "rad",
    "sine_frequency": "Hz",
}
"""SI unit of every Real parameter field, as written into the modelDescription."""

DESCRIPTIONS: dict[str, str] = {
    "m": "Vehicle mass (CommonRoad vehicle 2, BMW 320i)",
    "I_z": "Yaw moment of inertia (CommonRoad vehicle 2)",
    "l_f": "Distance from the centre of gravity to the front axle (CommonRoad vehicle 2)",
    "l_r": "Distance from the centre of gravity to the rear axle (CommonRoad vehicle 2)",
    "h_cg": "Height of the centre of gravity (longitudinal load transfer)",
    "width": "Vehicle width (sets the ISO 3888-1 lane widths)",
    "length": "Vehicle length (cone test of the body corners)",
    "C_f": "Front axle cornering stiffness (Fiala tyre, small-slip slope)",
    "C_r": "Rear axle cornering stiffness (Fiala tyre, small-slip slope)",
    "mu": "Tyre-road friction coefficient",
    "roll_at_1g": "Steady body roll angle per g of lateral acceleration (roll gradient)",
    "roll_frequency": "Natural frequency of the body roll mode",
    "roll_damping": "Damping ratio of the body roll mode",
    "pitch_at_1g": "Steady body pitch angle per g of longitudinal acceleration (pitch gradient)",
    "pitch_frequency": "Natural frequency of the body pitch mode",
    "pitch_damping": "Damping ratio of the body pitch mode",
    "head_x": "Driver's head position ahead of the centre of gravity, body x axis",
    "head_y": "Driver's head position left of the centre of gravity, body y axis",
    "head_z": "Driver's head position above the centre of gravity, body z axis",
    "g": "Gravitational acceleration of the vehicle world",
    "lookahead_distance": "Driver: look-ahead distance of the lateral-error feedback (Kapania & Gerdes 2015)",
    "lookahead_gain": "Driver: gain of the look-ahead lateral-error feedback",
    "feedforward_lead": "Driver: the curvature feedforward looks this far ahead",
    "lane_margin": "Driver: distance the driving line keeps from the inside cone line",
    "steering_lag": "Driver: first-order neuromuscular and steering-system lag",
    "steering_max": "Driver: largest road-wheel steering angle",
    "speed_gain": "Driver: gain of the proportional speed keeping",
    "speed": "Initial and kept speed (ISO 3888-1: 80 km/h)",
    "start_time": "Straight driving before the manoeuvre starts",
    "lane_offset": "ISO 3888-1 lateral offset of section 3 (between the right cone lines)",
    "brake_deceleration": "Braking: deceleration plateau",
    "brake_ramp_time": "Braking: duration of the smooth ramps into and out of the plateau",
    "sine_amplitude": "Sine steer: road-wheel steering amplitude",
    "sine_frequency": "Sine steer: steering frequency",
}
