"""Sugeno fuzzy feed-forward of the Fuzzy-DSC law, one channel per joint (MODEL.md section 6).

Input per channel: x = q - q_ref (l_i - l_i,ref [m] for F1..F3, gamma - gamma_ref [rad] for F4).
Membership functions: Z = triangle (-delta, 0, +delta), N = left shoulder (1 for x <= -delta, 0 for x >= 0),
P = its mirror; they form a partition of unity, so F = mu_N*kappa_N + mu_Z*kappa_Z + mu_P*kappa_P.
Each consequent is linear, kappa(x) = offset + slope*x. The defaults are Table 2 of the paper read with
restoring signs (reading (i) of MODEL.md: row labels are output labels, the F4 row negated).

Near zero the map is NOT just the Z rule: its slope at 0+ is Z_slope + (P_offset - Z_offset)/delta, e.g.
F1 = -(550/delta + 2000) x + 2020 x^2/delta for 0 <= x <= delta (57 000 N/m at x = 0 for delta = 0.01 m).
Plain Python (runs inside the FMU, no numpy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fmu_support.checks import check_finite_fields, is_finite_number, require_finite_number

DELTA_L_DEFAULT = 0.01
"""Membership breakpoint of the leg channels F1..F3 [m] (MODEL.md section 6, proposed)."""

DELTA_GAMMA_DEFAULT = 0.02
"""Membership breakpoint of the yaw channel F4 [rad] (MODEL.md section 6, proposed)."""

RULE_LABELS: tuple[str, ...] = ("N", "Z", "P")
"""Labels of the three rules, in the order of :func:`memberships`."""


@dataclass(frozen=True)
class FuzzyChannel:
    """One Sugeno channel: breakpoint delta [m or rad] and consequents offset [N or N.m] + slope*x."""

    delta: float
    N_offset: float
    N_slope: float
    Z_offset: float
    Z_slope: float
    P_offset: float
    P_slope: float

    def __post_init__(self) -> None:
        check_finite_fields(self)
        if self.delta <= 0.0:
            raise ValueError(f"delta must be > 0, got {self.delta!r}")


def memberships(x: float, delta: float) -> tuple[float, float, float]:
    """Membership degrees (mu_N, mu_Z, mu_P) [-] of x for the breakpoint delta; they sum to 1."""
    if not math.isfinite(delta) or delta <= 0.0:
        raise ValueError(f"delta must be finite and > 0, got {delta!r}")
    if math.isnan(x):
        raise ValueError(f"x must not be NaN, got {x!r}")
    if x <= -delta:
        return 1.0, 0.0, 0.0
    if x >= delta:
        return 0.0, 0.0, 1.0
    r = x / delta
    if x < 0.0:
        return -r, 1.0 + r, 0.0
    return 0.0, 1.0 - r, r


def fuzzy_output(channel: FuzzyChannel, x: float) -> float:
    """Sugeno output F(x) = sum_j mu_j(x) (offset_j + slope_j x) [N or N.m] for x = q - q_ref [m or rad]."""
    mu_n, mu_z, mu_p = memberships(x, channel.delta)
    out = 0.0
    if mu_n:
        out += mu_n * (channel.N_offset + channel.N_slope * x)
    if mu_z:
        out += mu_z * (channel.Z_offset + channel.Z_slope * x)
    if mu_p:
        out += mu_p * (channel.P_offset + channel.P_slope * x)
    return out


# (offset, slope) of the N, Z and P consequents of each channel, restoring signs (reading (i)).
_DEFAULT_CONSEQUENTS: tuple[tuple[tuple[float, float], ...], ...] = (
    # P rules are the exact mirror of the N rules (slope -20, not the printed +20): the map is then odd and
    # monotone, the "safe" form of MODEL.md section 6; the printed +20 differs by 40|x| N at most (0.4 N at delta)
    ((550.0, -20.0), (0.0, -2000.0), (-550.0, -20.0)),  # F1
    ((500.0, -20.0), (0.0, -1000.0), (-500.0, -20.0)),  # F2
    ((500.0, -20.0), (0.0, -1000.0), (-500.0, -20.0)),  # F3
    ((0.0, -20.0), (0.0, -0.1), (0.0, -20.0)),  # F4 (printed row negated)
)


def _channel(delta: float, consequents: tuple[tuple[float, float], ...]) -> FuzzyChannel:
    (n_o, n_s), (z_o, z_s), (p_o, p_s) = consequents
    return FuzzyChannel(delta, n_o, n_s, z_o, z_s, p_o, p_s)


def default_channels(
    delta_l: float = DELTA_L_DEFAULT, delta_gamma: float = DELTA_GAMMA_DEFAULT
) -> tuple[FuzzyChannel, FuzzyChannel, FuzzyChannel, FuzzyChannel]:
    """The four channels F1..F4 with the paper's consequents and breakpoints delta_l [m], delta_gamma [rad]."""
    c = _DEFAULT_CONSEQUENTS
    return (
        _channel(delta_l, c[0]),
        _channel(delta_l, c[1]),
        _channel(delta_l, c[2]),
        _channel(delta_gamma, c[3]),
    )


def parameter_name(channel_index: int, label: str, kind: str) -> str:
    """FMU parameter name ff{i}_{N|Z|P}_{offset|slope} of channel i in 1..4."""
    if channel_index not in (1, 2, 3, 4):
        raise ValueError(f"channel_index must be in 1..4, got {channel_index!r}")
    if label not in RULE_LABELS:
        raise ValueError(f"label must be one of N, Z, P, got {label!r}")
    if kind not in ("offset", "slope"):
        raise ValueError(f"kind must be 'offset' or 'slope', got {kind!r}")
    return f"ff{channel_index}_{label}_{kind}"


_LABEL_WORDS = {"N": "negative", "Z": "zero", "P": "positive"}


def fuzzy_parameter_table() -> list[tuple[str, float, str, str]]:
    """All consequent coefficients as FMU parameters: (name, default, unit, description)."""
    rows: list[tuple[str, float, str, str]] = []
    for i, consequents in enumerate(_DEFAULT_CONSEQUENTS, start=1):
        leg = i <= 3
        offset_unit, slope_unit = ("N", "N/m") if leg else ("N.m", "N.m/rad")
        error = f"l{i} - l{i}_ref" if leg else "gamma - gamma_ref"
        for label, (offset, slope) in zip(RULE_LABELS, consequents):
            word = _LABEL_WORDS[label]
            rows.append(
                (
                    parameter_name(i, label, "offset"),
                    offset,
                    offset_unit,
                    f"Fuzzy feed-forward F{i}: offset of the consequent when {error} is {word}",
                )
            )
            rows.append(
                (
                    parameter_name(i, label, "slope"),
                    slope,
                    slope_unit,
                    f"Fuzzy feed-forward F{i}: slope of the consequent when {error} is {word}",
                )
            )
    return rows


def channels_from_values(
    values: dict[str, float], delta_l: float = DELTA_L_DEFAULT, delta_gamma: float = DELTA_GAMMA_DEFAULT
) -> tuple[FuzzyChannel, FuzzyChannel, FuzzyChannel, FuzzyChannel]:
    """Channels F1..F4 from FMU parameter values by name; names absent from ``values`` take their defaults.

    Other keys are ignored (a whole parameter dictionary can be passed), except ``ff<digit>...`` names that
    are not in :func:`fuzzy_parameter_table`, which raise ``ValueError`` (a misspelt coefficient).
    """
    defaults = {name: default for name, default, _, _ in fuzzy_parameter_table()}
    for name, value in values.items():
        if len(name) > 2 and name.startswith("ff") and name[2].isdigit() and name not in defaults:
            raise ValueError(f"unknown fuzzy parameter {name!r}")
    channels = []
    for i in range(1, 5):
        coefficients = []
        for label in RULE_LABELS:
            for kind in ("offset", "slope"):
                name = parameter_name(i, label, kind)
                value = values.get(name, defaults[name])
                require_finite_number(name, value)
                coefficients.append(float(value))
        delta = delta_l if i <= 3 else delta_gamma
        name = "delta_l" if i <= 3 else "delta_gamma"
        if not is_finite_number(delta) or delta <= 0.0:
            raise ValueError(f"{name} must be > 0 {'m' if i <= 3 else 'rad'}, got {delta!r}")
        channels.append(FuzzyChannel(float(delta), *coefficients))
    return channels[0], channels[1], channels[2], channels[3]
