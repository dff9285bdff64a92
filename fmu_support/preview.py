"""The preview of the head signals: what the vehicle FMU publishes and the cueing FMU reads (their contract).

The vehicle (vehicle_fmu) outputs, per previewed signal, PREVIEW_POINTS samples at t + k PREVIEW_SPACING
(k = 1..PREVIEW_POINTS) named ``<signal>_preview_<k>``; the predictive cueing (cueing_fmu) takes them as
inputs of the same names.
"""

from __future__ import annotations

PREVIEW_POINTS = 10
"""Number of preview samples per previewed signal."""

PREVIEW_SPACING = 0.2
"""Time between two preview samples [s]."""

PREVIEW_SIGNALS = ("f_x", "f_y", "omega_x", "omega_y")
"""Head signals whose future is previewed (the inputs of the predictive cueing's tilt/roll/pitch plan)."""

PREVIEW_UNITS = {"f_x": "m/s2", "f_y": "m/s2", "omega_x": "rad/s", "omega_y": "rad/s"}
"""Unit of each previewed signal."""


def preview_name(signal: str, k: int) -> str:
    """The variable name of sample ``k`` (0-based) of ``signal``: ``<signal>_preview_<k + 1>``."""
    return f"{signal}_preview_{k + 1}"
