"""The manoeuvre simulation the FMU steps: vehicle + driver on a fixed internal grid, run ahead by the preview.

The vehicle and its driver form a closed, deterministic system, so the simulation runs PREVIEW_HORIZON
seconds ahead of the FMU's time and keeps the samples of that stretch: the outputs at time t and their
preview at t + k PREVIEW_SPACING (k = 1..PREVIEW_POINTS, what a predictive motion cueing needs) come from
the same samples, interpolated linearly between grid points (exact at grid points). Fixed-step classic
Runge-Kutta 4 on the grid ``internal_step``; the driver law is evaluated at every stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fmu_support.preview import PREVIEW_POINTS, PREVIEW_SIGNALS, PREVIEW_SPACING

from . import manoeuvres as mv
from .parameters import (
    MANOEUVRE_LANE_CHANGE,
    MANOEUVRE_SINE_STEER,
    MANOEUVRE_TABLE,
    DriverSettings,
    ManoeuvreSettings,
    VehicleParameters,
)
from .single_track import axle_forces, derivative, head_signals, understeer_gradient
from .table import SignalTable, table_signals

PREVIEW_HORIZON = PREVIEW_POINTS * PREVIEW_SPACING
"""How far ahead the preview reaches [s]."""

SAMPLE_NAMES = (
    "f_x",
    "f_y",
    "f_z",
    "omega_x",
    "omega_y",
    "omega_z",
    "vehicle_speed",
    "yaw_rate",
    "x_position",
    "y_position",
    "yaw",
    "lateral_offset",
    "steering_angle",
    "a_x",
    "a_y",
    "roll",
    "pitch",
    "sideslip",
    "manoeuvre_phase",
    "cone_hits",
)
"""Values of one sample, in order (the last two are counts stored as floats)."""

_PREVIEW_INDEX = tuple(SAMPLE_NAMES.index(n) for n in PREVIEW_SIGNALS)
_GRID_TOLERANCE = 1e-9

MIN_INTERNAL_STEP = 5e-4
"""Smallest internal step [s]: the native core keeps the run-ahead (PREVIEW_HORIZON / internal_step + 5
samples) in a fixed buffer of 4096 samples (vehicle_fmu/native/vehicle_core.h), so both flavours refuse
a finer grid."""

MAX_INTERNAL_STEP = 0.01
"""Largest internal step [s]."""


@dataclass(frozen=True)
class IntegrationSettings:
    """Internal fixed step of the vehicle simulation [s]."""

    internal_step: float = 1e-3

    def __post_init__(self) -> None:
        h = self.internal_step
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not math.isfinite(h):
            raise ValueError(f"internal_step must be a finite number, got {h!r}")
        if not MIN_INTERNAL_STEP <= h <= MAX_INTERNAL_STEP:
            raise ValueError(
                f"internal_step must lie in [{MIN_INTERNAL_STEP!r}, {MAX_INTERNAL_STEP!r}] s, got {h!r}"
            )


class VehicleManoeuvreCore:
    """Vehicle, driver and manoeuvre; ``signals(t)`` and ``preview(t)`` for t within [now, now + horizon]."""

    def __init__(
        self,
        vehicle: VehicleParameters,
        driver: DriverSettings,
        settings: ManoeuvreSettings,
        integration: IntegrationSettings | None = None,
        table: SignalTable | None = None,
    ) -> None:
        if settings.manoeuvre == MANOEUVRE_TABLE and table is None:
            raise ValueError("manoeuvre 3 needs the loaded vehicle table")
        self.vehicle = vehicle
        self.driver = driver
        self.settings = settings
        self.h = (integration or IntegrationSettings()).internal_step
        self.table = table
        self.course = mv.lane_change_course(
            vehicle.width, settings.speed * settings.start_time, settings.lane_offset
        )
        self.targets = mv.lane_change_path(self.course, vehicle.width, driver.lane_margin)
        self.understeer = understeer_gradient(vehicle)
        self.end_time = mv.manoeuvre_end_time(settings, table.times[-1] if table is not None else 0.0)
        self.reset()

    # ------------------------------------------------------------------ simulation
    def reset(self) -> None:
        """Back to t = 0: straight driving at the kept speed, then simulate the first preview horizon."""
        self.y = [0.0, 0.0, 0.0, self.settings.speed, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self.k = 0  # grid index of self.y
        self.cone_hits = 0
        self.outside = False
        self.first = 0  # grid index of samples[0]
        self.samples = [self._sample(0.0, self.y)]
        self.now = 0.0
        self._fill(PREVIEW_HORIZON)

    def _controls(self, t: float, y: list) -> tuple[float, float]:
        """(road-wheel angle command [rad], longitudinal acceleration demand [m/s2]) at t for the state y."""
        s = self.settings
        keep = self.driver.speed_gain * (s.speed - y[3])
        if s.manoeuvre == MANOEUVRE_SINE_STEER:
            return mv.sine_steer(s, t), keep
        if s.manoeuvre == MANOEUVRE_LANE_CHANGE:
            lead = self.driver.feedforward_lead * (y[3] if y[3] > 0.0 else 0.0)
            ahead = mv.path_point(self.course, self.targets, y[0] + lead)
            here = mv.path_point(self.course, self.targets, y[0])
            demand = keep
        else:
            ahead = here = (0.0, 0.0, 0.0)
            braking = mv.braking_demand(s, t)
            demand = keep if braking is None else braking
        return mv.path_steering(self.vehicle, self.driver, y, self.understeer, ahead, here), demand

    def _rhs(self, t: float, y: list) -> list:
        delta_command, demand = self._controls(t, y)
        return derivative(self.vehicle, y, delta_command, demand, self.driver.steering_lag)

    def _rk4(self, t: float, y: list, h: float) -> list:
        k1 = self._rhs(t, y)
        y2 = [a + 0.5 * h * b for a, b in zip(y, k1)]
        k2 = self._rhs(t + 0.5 * h, y2)
        y3 = [a + 0.5 * h * b for a, b in zip(y, k2)]
        k3 = self._rhs(t + 0.5 * h, y3)
        y4 = [a + h * b for a, b in zip(y, k3)]
        k4 = self._rhs(t + h, y4)
        return [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]

    def _phase(self, t: float) -> float:
        if t < self.settings.start_time:
            return 0.0
        return 1.0 if t < self.end_time else 2.0

    def _sample(self, t: float, y: list) -> list[float]:
        """One output sample at t for the state y (head signals, diagnostics, phase, cone hits)."""
        if self.settings.manoeuvre == MANOEUVRE_TABLE:
            assert self.table is not None
            head = table_signals(self.table, t)
            zeros = [0.0] * (len(SAMPLE_NAMES) - 8)
            return [*head, *zeros, self._phase(t), 0.0]
        p = self.vehicle
        delta_command, demand = self._controls(t, y)
        dy = derivative(p, y, delta_command, demand, self.driver.steering_lag)
        forces = axle_forces(p, y, demand)
        a_x = forces.a_x
        if y[3] <= 0.0 and a_x <= 0.0:
            a_x = 0.0
        head = head_signals(p, y, dy, a_x, forces.a_y)
        if self.settings.manoeuvre == MANOEUVRE_LANE_CHANGE:
            offset = y[1] - mv.centre_line(self.course, y[0])
            outside = mv.outside_lanes(self.course, mv.body_corners(p, y[0], y[1], y[2]))
            if outside and not self.outside:
                self.cone_hits += 1
            self.outside = outside
        else:
            offset = y[1]
        speed = math.sqrt(y[3] * y[3] + y[4] * y[4])
        sideslip = math.atan2(y[4], y[3]) if y[3] > mv_low_speed() else 0.0
        return [
            *head,
            speed,
            y[5],
            y[0],
            y[1],
            y[2],
            offset,
            y[6],
            a_x,
            forces.a_y,
            y[7],
            y[9],
            sideslip,
            self._phase(t),
            float(self.cone_hits),
        ]

    def _fill(self, t_end: float) -> None:
        """Simulate the grid up to t_end [s] (inclusive within a tolerance), appending one sample per step."""
        h = self.h
        while self.k * h < t_end - _GRID_TOLERANCE * h:
            t = self.k * h
            if self.settings.manoeuvre != MANOEUVRE_TABLE:
                y = self._rk4(t, self.y, h)
                bad = [v for v in y if not math.isfinite(v)]
                if bad:
                    raise ArithmeticError(f"the vehicle state became {bad[0]!r} at t = {t:g} s")
                self.y = y
            self.k += 1
            self.samples.append(self._sample(self.k * h, self.y))

    def advance(self, t_new: float) -> None:
        """Move the FMU's time to t_new [s] (>= now): simulate ahead and drop samples no longer needed."""
        if t_new < self.now:
            raise ValueError(f"time must not go back: {t_new!r} s < {self.now!r} s")
        self._fill(t_new + PREVIEW_HORIZON)
        self.now = t_new
        keep_from = math.floor(t_new / self.h + _GRID_TOLERANCE) - 1
        drop = keep_from - self.first
        if drop > 0:
            del self.samples[:drop]
            self.first += drop

    # ------------------------------------------------------------------ outputs
    def sample_at(self, t: float) -> list[float]:
        """The sample at t [s] (now <= t <= now + horizon), linear between grid points."""
        u = t / self.h
        i = round(u)
        if abs(u - i) <= _GRID_TOLERANCE * (1.0 if u < 1.0 else u):
            return list(self.samples[i - self.first])
        i = math.floor(u)
        w = u - i
        a = self.samples[i - self.first]
        b = self.samples[i + 1 - self.first]
        out = [x + (z - x) * w for x, z in zip(a, b)]
        out[-2] = a[-2]
        out[-1] = a[-1]
        return out

    def signals(self) -> list[float]:
        """The sample at the FMU's current time."""
        return self.sample_at(self.now)

    def preview(self) -> list[float]:
        """PREVIEW_SIGNALS at now + k PREVIEW_SPACING, k = 1..PREVIEW_POINTS, signal by signal."""
        rows = [self.sample_at(self.now + (k + 1) * PREVIEW_SPACING) for k in range(PREVIEW_POINTS)]
        out = []
        for index in _PREVIEW_INDEX:
            for row in rows:
                out.append(row[index])
        return out

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        return {
            "y": list(self.y),
            "k": self.k,
            "first": self.first,
            "now": self.now,
            "cone_hits": self.cone_hits,
            "outside": self.outside,
            "samples": [list(s) for s in self.samples],
        }

    def set_state(self, state: dict) -> None:
        self.y = [float(v) for v in state["y"]]
        self.k = int(state["k"])
        self.first = int(state["first"])
        self.now = float(state["now"])
        self.cone_hits = int(state["cone_hits"])
        self.outside = bool(state["outside"])
        self.samples = [[float(v) for v in s] for s in state["samples"]]


def mv_low_speed() -> float:
    """Speed below which the sideslip diagnostic reads 0 [m/s]."""
    return 0.5
