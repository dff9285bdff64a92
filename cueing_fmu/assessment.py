"""The figures of a driving-simulator run, from a result table with ``instance.variable`` columns.

Workspace (end-stop hits, smallest stroke reserve of the legs), the tilt channel's largest rate, the
return to neutral a given time after the manoeuvre (the cueing's references against zero, the plant's
pose against its rest pose before the manoeuvre), and the perception metrics of
:func:`cueing_fmu.metrics.cueing_metrics`. Plain Python on sequences.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from .metrics import cueing_metrics


def _column(table: Mapping[str, Sequence[float]], name: str) -> list[float]:
    try:
        return [float(v) for v in table[name]]
    except KeyError:
        raise KeyError(f"the result has no column {name!r}") from None


def _index_at(time: list[float], t: float) -> int:
    """Index of the first sample at or after t [s] (the last sample when t is beyond the run)."""
    for k, tk in enumerate(time):
        if tk >= t - 1e-9:
            return k
    return len(time) - 1


def _phase_reached(table: Mapping[str, Sequence[float]], phase: float) -> float | None:
    """First time [s] the vehicle reports a manoeuvre_phase >= phase; None when it never does."""
    for tk, p in zip(_column(table, "time"), _column(table, "vehicle.manoeuvre_phase")):
        if p >= phase:
            return tk
    return None


def manoeuvre_end(table: Mapping[str, Sequence[float]]) -> float:
    """First time the vehicle reports manoeuvre_phase 2 [s] (the end of the run when it never does)."""
    reached = _phase_reached(table, 2.0)
    return _column(table, "time")[-1] if reached is None else reached


def manoeuvre_start(table: Mapping[str, Sequence[float]]) -> float:
    """First time the vehicle reports manoeuvre_phase 1 [s] (0 when it never does)."""
    reached = _phase_reached(table, 1.0)
    return 0.0 if reached is None else reached


POSE_COLUMNS = (
    ("pz_m", "plant.pz"),
    ("alpha_rad", "plant.alpha"),
    ("beta_rad", "plant.beta"),
    ("gamma_rad", "plant.gamma"),
)


def rest_pose(table: Mapping[str, Sequence[float]]) -> dict[str, float]:
    """The plant's pose at the end of a run (of a run without motion: its rest pose under the controller)."""
    return {key: _column(table, name)[-1] for key, name in POSE_COLUMNS}


def assess(
    table: Mapping[str, Sequence[float]],
    l_min: float = 0.25,
    l_max: float = 0.75,
    settle: float = 10.0,
    every: int = 10,
    head: tuple[float, float, float] = (0.0, 0.0, 0.8),
    a: float = 0.5,
    max_lag: float = 2.0,
    rest: dict[str, float] | None = None,
) -> dict:
    """All figures of a run: workspace, tilt rate, neutral return ``settle`` s after the manoeuvre, metrics.

    ``rest``: the plant's rest pose {"pz_m", "alpha_rad", "beta_rad", "gamma_rad"} under the controller with
    a neutral reference (e.g. :func:`rest_pose` of a run without motion); by default the pose 0.5 s before
    the manoeuvre, which a predictive cueing may already have left.
    """
    time = _column(table, "time")
    stroke = l_max - l_min
    reserve = math.inf
    for name in ("plant.l1", "plant.l2", "plant.l3"):
        for length in _column(table, name):
            r = min(length - l_min, l_max - length) / stroke
            if r < reserve:
                reserve = r
    tilt_rate = 0.0
    for name in ("cueing.theta_tilt_rate", "cueing.phi_tilt_rate"):
        for v in _column(table, name):
            if abs(v) > tilt_rate:
                tilt_rate = abs(v)
    start = manoeuvre_start(table)
    end = manoeuvre_end(table)
    check = _index_at(time, end + settle)
    rest_pose = rest
    rest = _index_at(time, start - 0.5) if start > 0.5 else 0
    reference = {
        "pz_m": abs(_column(table, "cueing.pz_ref")[check]),
        "alpha_rad": abs(_column(table, "cueing.alpha_ref")[check]),
        "beta_rad": abs(_column(table, "cueing.beta_ref")[check]),
        "gamma_rad": abs(_column(table, "cueing.gamma_ref")[check]),
    }
    plant = {}
    for key, name in POSE_COLUMNS:
        column = _column(table, name)
        at_rest = column[rest] if rest_pose is None else rest_pose[key]
        plant[key] = abs(column[check] - at_rest)
    return {
        "end_stop_hits": int(_column(table, "plant.end_stop_hits")[-1]),
        "stroke_reserve": reserve,
        "tilt_rate_max_rad_s": tilt_rate,
        "manoeuvre_start_s": start,
        "manoeuvre_end_s": end,
        "neutral_check_s": time[check],
        "settled_within_run": time[check] >= end + settle - 1e-9,
        "reference_offset": reference,
        "plant_offset_from_rest": plant,
        "metrics": cueing_metrics(table, (max(start - 0.5, 0.0), time[-1]), every, head, a, max_lag),
    }
