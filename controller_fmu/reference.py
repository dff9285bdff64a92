"""Motion reference of the panel pose (p_z, alpha, beta, gamma) and its exact rates.

Profiles: 0 = the ramped sinusoids of MODEL.md section 1, 1 = smoothed steps (quintic blends, so values,
rates and accelerations are continuous), 2 = a CSV time table interpolated by a natural cubic spline.
Plain Python (runs inside the FMU, no numpy).
"""

from __future__ import annotations

import bisect
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

from fmu_support import table as shared_table
from fmu_support.checks import check_finite_fields, check_signs, is_finite_number
from fmu_support.kinematics import inverse_kinematics
from fmu_support.table import (  # noqa: F401 (the shared reader's names, as the reference's)
    MAX_LINE_LENGTH,
    MAX_TABLE_BYTES,
    MAX_TABLE_ROWS,
    TableError,
    TableFormat,
    resolve_table_file,
)
from plant_fmu.parameters import PlatformParameters

PROFILE_SINUSOIDS = 0
"""``profile`` value: ramped sinusoids (MODEL.md section 1)."""

PROFILE_STEPS = 1
"""``profile`` value: smoothed steps 0 -> +A -> 0 -> -A -> 0 ... every step_period."""

PROFILE_TABLE = 2
"""``profile`` value: CSV time table, natural cubic spline."""

TABLE_HEADER: tuple[str, ...] = ("time", "pz", "alpha", "beta", "gamma")
"""Required header of the CSV table (SI units: s, m, rad, rad, rad)."""

Pose8 = tuple[float, float, float, float, float, float, float, float]

_NUMBER_FIELDS_ANY = ("pz_amplitude", "alpha_amplitude", "beta_amplitude", "gamma_amplitude")
_NUMBER_FIELDS_NON_NEGATIVE = (
    "pz_frequency",
    "alpha_frequency",
    "beta_frequency",
    "gamma_frequency",
    "ramp_time",
)
SETTING_UNITS = {
    "pz_amplitude": "m",
    "alpha_amplitude": "rad",
    "beta_amplitude": "rad",
    "gamma_amplitude": "rad",
    "pz_frequency": "Hz",
    "alpha_frequency": "Hz",
    "beta_frequency": "Hz",
    "gamma_frequency": "Hz",
    "ramp_time": "s",
    "step_period": "s",
    "step_transition": "s",
}


@dataclass(frozen=True)
class ReferenceSettings:
    """Profile choice, amplitudes [m, rad], frequencies [Hz], ramp time t_r [s], step timing [s], table file."""

    profile: int = PROFILE_SINUSOIDS
    pz_amplitude: float = 0.05
    alpha_amplitude: float = math.radians(5.0)
    beta_amplitude: float = math.radians(5.0)
    gamma_amplitude: float = math.radians(20.0)
    pz_frequency: float = 0.2
    alpha_frequency: float = 0.25
    beta_frequency: float = 0.15
    gamma_frequency: float = 0.1
    ramp_time: float = 1.0  # start-up factor 1 - exp(-(t/t_r)^2) of profile 0; 0 = no ramp
    step_period: float = 4.0  # time between two steps of profile 1 (first step at t = step_period)
    step_transition: float = 1.0  # duration of the quintic blend of each step, <= step_period
    table_file: str = ""  # CSV file of profile 2

    def __post_init__(self) -> None:
        if isinstance(self.profile, bool) or self.profile not in (
            PROFILE_SINUSOIDS,
            PROFILE_STEPS,
            PROFILE_TABLE,
        ):
            raise ValueError(f"profile must be 0 (sinusoids), 1 (steps) or 2 (table), got {self.profile!r}")
        check_finite_fields(self, skip=("profile", "table_file"))
        check_signs(self, (), _NUMBER_FIELDS_NON_NEGATIVE, SETTING_UNITS)
        check_signs(self, ("step_period", "step_transition"), (), SETTING_UNITS)
        if self.step_transition > self.step_period:
            raise ValueError(
                f"step_transition must be <= step_period = {self.step_period!r} s, "
                f"got {self.step_transition!r}"
            )
        if not isinstance(self.table_file, str):
            raise TypeError(f"table_file must be a string, got {self.table_file!r}")
        if self.profile == PROFILE_TABLE and not self.table_file.strip():
            raise ValueError("table_file must name a CSV file when profile = 2, got ''")

    def amplitudes(self) -> tuple[float, float, float, float]:
        """Amplitudes of (p_z [m], alpha, beta, gamma [rad])."""
        return self.pz_amplitude, self.alpha_amplitude, self.beta_amplitude, self.gamma_amplitude

    def frequencies(self) -> tuple[float, float, float, float]:
        """Frequencies of (p_z, alpha, beta, gamma) [Hz]."""
        return self.pz_frequency, self.alpha_frequency, self.beta_frequency, self.gamma_frequency


# ---------------------------------------------------------------------------------------------- profile 0


def _ramp(t: float, ramp_time: float) -> tuple[float, float]:
    """Start-up factor r = 1 - exp(-(t/t_r)^2) and its derivative [1/s]; (1, 0) when t_r = 0."""
    if ramp_time == 0.0:
        return 1.0, 0.0
    s = t / ramp_time
    e = math.exp(-s * s)
    return 1.0 - e, 2.0 * s * e / ramp_time


def _sinusoids(settings: ReferenceSettings, t: float) -> Pose8:
    """Profile 0: A sin(2 pi f t) (1 - exp(-(t/t_r)^2)) per channel, and the exact rates."""
    r, dr = _ramp(t, settings.ramp_time)
    values = []
    rates = []
    for amplitude, frequency in zip(settings.amplitudes(), settings.frequencies()):
        w = 2.0 * math.pi * frequency
        s = math.sin(w * t)
        c = math.cos(w * t)
        values.append(amplitude * s * r)
        rates.append(amplitude * (w * c * r + s * dr))
    return (values[0], values[1], values[2], values[3], rates[0], rates[1], rates[2], rates[3])


# ---------------------------------------------------------------------------------------------- profile 1

_STEP_LEVELS = (0.0, 1.0, 0.0, -1.0)


def _smoothstep(u: float) -> tuple[float, float]:
    """Quintic blend s(u) = 10u^3 - 15u^4 + 6u^5 on [0, 1] and ds/du (zero slope and curvature at both ends)."""
    if u <= 0.0:
        return 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0
    u2 = u * u
    return u2 * u * (10.0 + u * (-15.0 + 6.0 * u)), 30.0 * u2 * (1.0 - u) * (1.0 - u)


def _steps(settings: ReferenceSettings, t: float) -> Pose8:
    """Profile 1: level pattern 0, +A, 0, -A repeating, switching every step_period with quintic blends."""
    period = settings.step_period
    k = math.floor(t / period)
    if k < 1:
        level, dlevel = 0.0, 0.0
    else:
        before = _STEP_LEVELS[(k - 1) % 4]
        after = _STEP_LEVELS[k % 4]
        s, ds = _smoothstep((t - k * period) / settings.step_transition)
        level = before + (after - before) * s
        dlevel = (after - before) * ds / settings.step_transition
    a = settings.amplitudes()
    return (
        a[0] * level,
        a[1] * level,
        a[2] * level,
        a[3] * level,
        a[0] * dlevel,
        a[1] * dlevel,
        a[2] * dlevel,
        a[3] * dlevel,
    )


# ---------------------------------------------------------------------------------------------- profile 2


@dataclass(frozen=True)
class ReferenceTable:
    """Natural cubic spline through a CSV time table: knots [s], values [m, rad] and second derivatives."""

    file: str
    times: tuple[float, ...]
    values: tuple[tuple[float, ...], ...]  # one tuple per column pz, alpha, beta, gamma
    second_derivatives: tuple[tuple[float, ...], ...]  # spline curvature at the knots, per column


def _natural_spline_curvatures(t: Sequence[float], y: Sequence[float]) -> tuple[float, ...]:
    """Second derivatives at the knots of the natural cubic spline (zero at both ends), Thomas algorithm."""
    n = len(t)
    m = [0.0] * n
    if n < 3:
        return tuple(m)
    h = [t[i + 1] - t[i] for i in range(n - 1)]
    # tridiagonal system for m[1..n-2]: h[i-1] m[i-1] + 2 (h[i-1] + h[i]) m[i] + h[i] m[i+1] = rhs[i]
    diag = [0.0] * n
    rhs = [0.0] * n
    for i in range(1, n - 1):
        diag[i] = 2.0 * (h[i - 1] + h[i])
        rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1])
    for i in range(2, n - 1):  # forward elimination (sub-diagonal h[i-1], super-diagonal h[i-1])
        w = h[i - 1] / diag[i - 1]
        diag[i] -= w * h[i - 1]
        rhs[i] -= w * rhs[i - 1]
    m[n - 2] = rhs[n - 2] / diag[n - 2]
    for i in range(n - 3, 0, -1):
        m[i] = (rhs[i] - h[i] * m[i + 1]) / diag[i]
    return tuple(m)


REFERENCE_TABLE = TableFormat("reference table", TABLE_HEADER)
"""How a reference table looks to the shared reader (fmu_support/table.py): its word and its header."""


def read_table_bytes(path: str, max_bytes: int = MAX_TABLE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; never blocks on a FIFO or a device."""
    return shared_table.read_table_bytes(REFERENCE_TABLE, path, max_bytes)


def parse_table(path: str, data: bytes) -> ReferenceTable:
    """Parse the CSV ``data`` of the file ``path`` (used in messages only) and fit the splines.

    The rules and messages are the shared reader's (:func:`fmu_support.table.parse_columns`, with the
    header time,pz,alpha,beta,gamma; at most MAX_TABLE_ROWS rows); the native reader implements the same.
    """
    times, columns = shared_table.parse_columns(REFERENCE_TABLE, path, data, MAX_TABLE_ROWS)
    curvatures = tuple(_natural_spline_curvatures(times, column) for column in columns)
    return ReferenceTable(
        file=path, times=tuple(times), values=tuple(tuple(c) for c in columns), second_derivatives=curvatures
    )


def load_table(path: str) -> ReferenceTable:
    """Read and parse the CSV table ``path`` (see :func:`parse_table`); :class:`TableError` names file and line."""
    return parse_table(path, read_table_bytes(path))


def table_pose(table: ReferenceTable, t: float) -> Pose8:
    """Spline values and derivatives at t [s]; outside the table the end values are held with zero rate."""
    times = table.times
    if t <= times[0] or t >= times[-1]:
        end = 0 if t <= times[0] else -1
        v = [column[end] for column in table.values]
        return (v[0], v[1], v[2], v[3], 0.0, 0.0, 0.0, 0.0)
    i = bisect.bisect_right(times, t) - 1
    h = times[i + 1] - times[i]
    a = (times[i + 1] - t) / h
    b = (t - times[i]) / h
    values = []
    rates = []
    for y, m in zip(table.values, table.second_derivatives):
        values.append(
            a * y[i] + b * y[i + 1] + ((a * a * a - a) * m[i] + (b * b * b - b) * m[i + 1]) * h * h / 6.0
        )
        rates.append(
            (y[i + 1] - y[i]) / h + ((1.0 - 3.0 * a * a) * m[i] + (3.0 * b * b - 1.0) * m[i + 1]) * h / 6.0
        )
    return (values[0], values[1], values[2], values[3], rates[0], rates[1], rates[2], rates[3])


_TABLE_CACHE: dict[tuple[str, int, int], ReferenceTable] = {}


def cached_table(path: str) -> ReferenceTable:
    """:func:`load_table`, cached by absolute path, modification time and size."""
    try:
        info = os.stat(path)
    except OSError:
        return load_table(path)  # raises the error naming the file
    key = (os.path.abspath(path), info.st_mtime_ns, info.st_size)
    table = _TABLE_CACHE.get(key)
    if table is None:
        table = load_table(path)
        if len(_TABLE_CACHE) > 16:
            _TABLE_CACHE.clear()
        _TABLE_CACHE[key] = table
    return table


# ---------------------------------------------------------------------------------------------- public


def reference_pose(settings: ReferenceSettings, t: float, table: ReferenceTable | None = None) -> Pose8:
    """(pz [m], alpha, beta, gamma [rad], dpz [m/s], dalpha, dbeta, dgamma [rad/s]) at time t [s].

    For profile 2 pass the table from :func:`load_table` (loaded once at initialization); without it the
    file ``settings.table_file`` is read through :func:`cached_table`.
    """
    if not is_finite_number(t):
        raise ValueError(f"t must be a finite time in s, got {t!r}")
    if settings.profile == PROFILE_SINUSOIDS:
        return _sinusoids(settings, float(t))
    if settings.profile == PROFILE_STEPS:
        return _steps(settings, float(t))
    return table_pose(cached_table(settings.table_file) if table is None else table, float(t))


def legs_outside_stroke(params: PlatformParameters, pose: Sequence[float]) -> bool:
    """True when the IK leg lengths of the pose (pz [m], alpha, beta [rad][, gamma]) leave [l_min, l_max]."""
    if len(pose) < 3:
        raise ValueError(f"pose must hold at least (pz, alpha, beta), got {len(pose)} entries")
    pz, alpha, beta = float(pose[0]), float(pose[1]), float(pose[2])
    for name, value in (("pz", pz), ("alpha", alpha), ("beta", beta)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    legs = inverse_kinematics(params.a, params.l0, pz, alpha, beta)
    return any(length < params.l_min or length > params.l_max for length in legs)
