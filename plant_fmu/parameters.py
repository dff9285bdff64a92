"""Physical parameters of the 4-DOF platform and the seated person, in SI units, validated in one place.

Defaults are the paper's values where it gives them and our assumptions otherwise (see docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

G_DEFAULT = 9.8
"""Gravity used by the paper [m/s^2]."""

PERSON_WEIGHT_DEFAULT = 900.0
"""Weight of the seated driver in the paper [N]."""


@dataclass(frozen=True)
class PlatformParameters:
    """Geometry, masses, inertias, person and actuator limits of the platform [SI units].

    Raises ``ValueError`` naming the field and the value when a value is not finite or not physical.
    """

    # geometry
    a: float = 0.5  # inradius of the joint triangle [m] (assumed)
    l0: float = 0.5  # piston length at home [m] (assumed)
    l_min: float = 0.25  # lower stroke limit [m]
    l_max: float = 0.75  # upper stroke limit [m]
    # robot masses and inertias
    m_p: float = 30.0  # mobile panel [kg] (paper)
    m_2: float = 10.0  # moving piston [kg] (paper)
    m_dc: float = 3.0  # motor, kinetic energy only [kg] (paper)
    I_px: float = 3.6  # panel inertia about x [kg*m^2] (assumed)
    I_py: float = 3.6  # panel inertia about y [kg*m^2] (assumed)
    I_pz: float = 7.2  # panel inertia about z [kg*m^2] (assumed)
    I_gamma0: float = 50.0  # turntable, cylinders, pistons and motors about OZ [kg*m^2] (assumed)
    g: float = G_DEFAULT  # gravity [m/s^2] (paper)
    # the seated person as a rigid body fixed to the panel
    m_h: float = PERSON_WEIGHT_DEFAULT / G_DEFAULT  # person mass [kg] (paper: about 900 N)
    x_h: float = 0.0  # person CoM in panel axes, x [m] (assumed)
    y_h: float = 0.0  # person CoM in panel axes, y [m] (assumed)
    h_h: float = 0.4  # person CoM height above the panel centre [m] (assumed)
    I_hx: float = 8.0  # person inertia about its CoM, x [kg*m^2] (assumed)
    I_hy: float = 8.0  # person inertia about its CoM, y [kg*m^2] (assumed)
    I_hz: float = 3.0  # person inertia about its CoM, z [kg*m^2] (assumed)
    weight_amplitude: float = 0.0  # amplitude of the person's weight variation [N]
    weight_frequency: float = 0.5  # frequency of the person's weight variation [Hz]
    # actuators and end stops
    F_max: float = 2000.0  # per-piston force limit [N]
    tau_max: float = 300.0  # yaw torque limit [N*m]
    k_stop: float = 1.0e6  # end-stop stiffness [N/m] (assumed)
    c_stop: float = 1.0e4  # end-stop damping [N*s/m] (assumed)

    def __post_init__(self) -> None:
        validate_parameters(self)

    def without_person(self) -> PlatformParameters:
        """The same robot with no person on it (what the controller's nominal model knows)."""
        return replace(
            self, m_h=0.0, x_h=0.0, y_h=0.0, h_h=0.0, I_hx=0.0, I_hy=0.0, I_hz=0.0, weight_amplitude=0.0
        )


UNITS: dict[str, str] = {
    "a": "m",
    "l0": "m",
    "l_min": "m",
    "l_max": "m",
    "m_p": "kg",
    "m_2": "kg",
    "m_dc": "kg",
    "I_px": "kg.m2",
    "I_py": "kg.m2",
    "I_pz": "kg.m2",
    "I_gamma0": "kg.m2",
    "g": "m/s2",
    "m_h": "kg",
    "x_h": "m",
    "y_h": "m",
    "h_h": "m",
    "I_hx": "kg.m2",
    "I_hy": "kg.m2",
    "I_hz": "kg.m2",
    "weight_amplitude": "N",
    "weight_frequency": "Hz",
    "F_max": "N",
    "tau_max": "N.m",
    "k_stop": "N/m",
    "c_stop": "N.s/m",
}
"""SI unit of every parameter field, as written into the modelDescription."""

DESCRIPTIONS: dict[str, str] = {
    "a": "Inradius of the equilateral joint triangle (circumradius 2a)",
    "l0": "Piston length at the home pose",
    "l_min": "Lower stroke limit of each piston",
    "l_max": "Upper stroke limit of each piston",
    "m_p": "Mass of the mobile panel",
    "m_2": "Mass of one moving piston",
    "m_dc": "Motor mass reflected to one piston (kinetic energy only, not lifted)",
    "I_px": "Panel moment of inertia about its x axis",
    "I_py": "Panel moment of inertia about its y axis",
    "I_pz": "Panel moment of inertia about its z axis",
    "I_gamma0": "Turntable, cylinders, pistons and motors moment of inertia about OZ",
    "g": "Gravitational acceleration",
    "m_h": "Mass of the seated person (0 = empty platform)",
    "x_h": "Person centre of mass, x in panel axes",
    "y_h": "Person centre of mass, y in panel axes",
    "h_h": "Person centre of mass height above the panel centre",
    "I_hx": "Person moment of inertia about its centre of mass, x",
    "I_hy": "Person moment of inertia about its centre of mass, y",
    "I_hz": "Person moment of inertia about its centre of mass, z",
    "weight_amplitude": "Amplitude of the sinusoidal variation of the person's weight",
    "weight_frequency": "Frequency of the sinusoidal variation of the person's weight",
    "F_max": "Force limit of each piston actuator",
    "tau_max": "Torque limit of the yaw actuator",
    "k_stop": "Stiffness of the stroke end stops",
    "c_stop": "Damping of the stroke end stops",
}

ROBOT_FIELDS: tuple[str, ...] = (
    "a",
    "l0",
    "l_min",
    "l_max",
    "m_p",
    "m_2",
    "m_dc",
    "I_px",
    "I_py",
    "I_pz",
    "I_gamma0",
    "g",
)
"""Fields that describe the robot alone (the controller's nominal model uses these)."""

STROKE_FIELDS: tuple[str, ...] = ("l0", "l_min", "l_max")
"""The robot fields of the pistons' stroke (kinematics and limits, not the dynamics)."""

PERSON_FIELDS: tuple[str, ...] = ("m_h", "x_h", "y_h", "h_h", "I_hx", "I_hy", "I_hz")
"""Fields of the seated person's body (mass, centre of mass, inertia)."""

_POSITIVE = ("a", "m_p", "m_2", "I_px", "I_py", "I_pz", "I_gamma0", "F_max", "tau_max", "k_stop", "l_max")
_NON_NEGATIVE = (
    "m_dc",
    "g",
    "m_h",
    "I_hx",
    "I_hy",
    "I_hz",
    "c_stop",
    "weight_amplitude",
    "weight_frequency",
    "l_min",
    "l0",
)


MAX_MAGNITUDE = 1e12
"""Largest magnitude of a mass or inertia (:data:`BOUNDED`): beyond it the dynamics overflow (m_h = 1e308
gave legs = nan), so the parameter is refused by name instead (platform.c has the same bound and message)."""
BOUNDED = ("m_p", "m_2", "m_dc", "I_px", "I_py", "I_pz", "I_gamma0", "m_h", "I_hx", "I_hy", "I_hz")


def validate_parameters(p: PlatformParameters) -> None:
    """Raise ``ValueError`` naming the first non-finite or non-physical field of ``p`` and its value."""
    for f in fields(p):
        value = getattr(p, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{f.name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{f.name} must be finite, got {value!r}")
        if f.name in BOUNDED and abs(value) > MAX_MAGNITUDE:
            raise ValueError(f"{f.name} must be at most 1e+12 in magnitude, got {value!r}")
    for name in _POSITIVE:
        if getattr(p, name) <= 0.0:
            raise ValueError(f"{name} must be > 0 {UNITS[name]}, got {getattr(p, name)!r}")
    for name in _NON_NEGATIVE:
        if getattr(p, name) < 0.0:
            raise ValueError(f"{name} must be >= 0 {UNITS[name]}, got {getattr(p, name)!r}")
    if p.l_min >= p.l_max:
        raise ValueError(f"l_min must be < l_max, got l_min={p.l_min!r} m, l_max={p.l_max!r} m")
    if not p.l_min <= p.l0 <= p.l_max:
        raise ValueError(f"l0 must lie in [l_min, l_max] = [{p.l_min}, {p.l_max}] m, got {p.l0!r}")
    # the forward kinematics needs |l2 - l3| < 2*sqrt(3)*a over the whole stroke
    if p.l_max - p.l_min >= 2.0 * math.sqrt(3.0) * p.a:
        raise ValueError(
            f"a = {p.a!r} m is too small for the stroke l_max - l_min = {p.l_max - p.l_min!r} m "
            f"(needs l_max - l_min < 2*sqrt(3)*a)"
        )
    if p.h_h < -1.0 or p.h_h > 3.0 or abs(p.x_h) > 3.0 * p.a or abs(p.y_h) > 3.0 * p.a:
        raise ValueError(
            f"person centre of mass ({p.x_h!r}, {p.y_h!r}, {p.h_h!r}) m lies outside the platform"
        )
    if p.m_h > 0.0 and p.weight_amplitude > p.m_h * p.g:
        raise ValueError(
            f"weight_amplitude must not exceed the person's weight m_h*g = {p.m_h * p.g:.6g} N, "
            f"got {p.weight_amplitude!r}"
        )


def parameter_names() -> tuple[str, ...]:
    """Names of all fields of :class:`PlatformParameters`, in declaration order."""
    return tuple(f.name for f in fields(PlatformParameters))
