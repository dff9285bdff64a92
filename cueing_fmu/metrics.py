"""Cueing-fidelity metrics between the perceived vehicle motion and the perceived simulator motion.

Per channel (f_x, f_y, f_z - g, omega_x, omega_y, omega_z), over a time window:

* ``rmse``: root-mean-square difference of the perceived signals;
* ``npc``: normalised Pearson correlation (covariance over the product of standard deviations; 0 when a
  signal is constant), the shape agreement used by e.g. Fang & Kemeny (2012) and Asadi et al. (2016);
* ``delay_s``: the lag of the maximum of the normalised cross-correlation (the correlation coefficient
  over the overlap of the mean-free signals), searched over +-max_lag (positive: the simulator lags);
* ``false_cue_fraction``: the share of samples in which the simulator's cue is perceptible (above the
  perception threshold) while it should not be: either the vehicle's cue is below threshold (a cue where
  none should be) or the two cues have opposite signs (a cue in the wrong direction). These are the
  false-cue categories of Grant & Reid, "Motion washout filter tuning: rules and requirements", Journal of
  Aircraft 34(2), 1997, counted sample by sample with the thresholds of perception.THRESHOLDS.

Plain Python on sequences (lists, numpy arrays); :func:`cueing_metrics` works on a result table whose columns
are named ``instance.variable``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from .perception import CHANNELS, THRESHOLDS, perceive_all, simulator_head_signals


def rmse(a: Sequence[float], b: Sequence[float]) -> float:
    """Root-mean-square of a - b."""
    total = 0.0
    for x, y in zip(a, b):
        d = x - y
        total = total + d * d
    return math.sqrt(total / len(a)) if len(a) else 0.0


def _mean(a: Sequence[float]) -> float:
    total = 0.0
    for x in a:
        total = total + x
    return total / len(a)


def npc(a: Sequence[float], b: Sequence[float]) -> float:
    """Normalised Pearson correlation of a and b; 0 when either is constant."""
    ma = _mean(a)
    mb = _mean(b)
    sab = 0.0
    saa = 0.0
    sbb = 0.0
    for x, y in zip(a, b):
        dx = x - ma
        dy = y - mb
        sab = sab + dx * dy
        saa = saa + dx * dx
        sbb = sbb + dy * dy
    if saa <= 0.0 or sbb <= 0.0:
        return 0.0
    return sab / math.sqrt(saa * sbb)


def delay(a: Sequence[float], b: Sequence[float], period: float, max_lag: float = 1.0) -> float:
    """Lag [s] maximising the normalised cross-correlation of b against a (b(t + lag) ~ a(t)); 0 if flat."""
    n = len(a)
    ma = _mean(a)
    mb = _mean(b)
    da = [x - ma for x in a]
    db = [y - mb for y in b]
    flat_a = all(x == 0.0 for x in da)
    flat_b = all(y == 0.0 for y in db)
    if flat_a or flat_b:
        return 0.0
    lags = int(round(max_lag / period))
    best = -math.inf
    best_lag = 0
    for lag in range(-lags, lags + 1):
        start = -lag if lag < 0 else 0
        stop = n - lag if lag > 0 else n
        sab = 0.0
        saa = 0.0
        sbb = 0.0
        for k in range(start, stop):
            x = da[k]
            y = db[k + lag]
            sab = sab + x * y
            saa = saa + x * x
            sbb = sbb + y * y
        if saa <= 0.0 or sbb <= 0.0:
            continue
        total = sab / math.sqrt(saa * sbb)  # correlation over the overlap: no bias towards any lag
        if total > best:
            best = total
            best_lag = lag
    return best_lag * period


def false_cue_fraction(vehicle: Sequence[float], simulator: Sequence[float], threshold: float) -> float:
    """Share of samples with a perceptible simulator cue that is absent from, or opposite to, the vehicle's."""
    count = 0
    for v, s in zip(vehicle, simulator):
        if abs(s) > threshold and (abs(v) <= threshold or s * v < 0.0):
            count += 1
    return count / len(vehicle) if len(vehicle) else 0.0


def channel_metrics(
    vehicle: Sequence[float],
    simulator: Sequence[float],
    period: float,
    threshold: float,
    max_lag: float = 1.0,
) -> dict[str, float]:
    """rmse, npc, delay_s, false_cue_fraction and the no-motion rmse (RMS of the vehicle's cue)."""
    zero = [0.0] * len(vehicle)
    return {
        "rmse": rmse(vehicle, simulator),
        "npc": npc(vehicle, simulator),
        "delay_s": delay(vehicle, simulator, period, max_lag),
        "false_cue_fraction": false_cue_fraction(vehicle, simulator, threshold),
        "rmse_no_motion": rmse(vehicle, zero),
    }


def _column(table: Mapping[str, Sequence[float]], name: str) -> list[float]:
    try:
        return [float(v) for v in table[name]]
    except KeyError:
        raise KeyError(f"the result has no column {name!r}") from None


def perceived_signals(
    table: Mapping[str, Sequence[float]],
    every: int = 10,
    head: tuple[float, float, float] = (0.0, 0.0, 0.8),
    a: float = 0.5,
    vehicle: str = "vehicle",
    plant: str = "plant",
    g: float = 9.81,
    window: tuple[float, float] | None = None,
) -> tuple[list[float], list[list[float]], list[list[float]], list[list[float]], list[list[float]]]:
    """(time, vehicle head signals, simulator head signals, their perceived versions) every ``every`` rows.

    The simulator's head motion comes from the plant's legs and yaw (forward kinematics) and their rates,
    at full rate; both sides are then sampled every ``every`` rows within ``window`` [s] and passed through
    the vestibular model, which starts at rest for the first sample of the window.
    """
    from fmu_support.kinematics import forward_rates

    time = _column(table, "time")
    pz = _column(table, f"{plant}.pz")
    alpha = _column(table, f"{plant}.alpha")
    beta = _column(table, f"{plant}.beta")
    gamma = _column(table, f"{plant}.gamma")
    dgamma = _column(table, f"{plant}.dgamma")
    dl = [_column(table, f"{plant}.dl{i}") for i in (1, 2, 3)]
    dpz, dalpha, dbeta = [], [], []
    for k in range(len(time)):
        rates = forward_rates(a, alpha[k], beta[k], dl[0][k], dl[1][k], dl[2][k])
        dpz.append(rates[0])
        dalpha.append(rates[1])
        dbeta.append(rates[2])
    sim = simulator_head_signals(time, pz, alpha, beta, gamma, dpz, dalpha, dbeta, dgamma, head, g)
    veh = [_column(table, f"{vehicle}.{name}") for name in CHANNELS]
    lo, hi = window if window is not None else (time[0], time[-1])
    picks = [k for k in range(0, len(time), every) if lo <= time[k] <= hi]
    t = [time[k] for k in picks]
    veh = [[column[k] for k in picks] for column in veh]
    sim = [[column[k] for k in picks] for column in sim]
    period = t[1] - t[0] if len(t) > 1 else 1.0
    return t, veh, sim, perceive_all(veh, period, g), perceive_all(sim, period, g)


def cueing_metrics(
    table: Mapping[str, Sequence[float]],
    window: tuple[float, float] | None = None,
    every: int = 10,
    head: tuple[float, float, float] = (0.0, 0.0, 0.8),
    a: float = 0.5,
    max_lag: float = 1.0,
) -> dict[str, dict[str, float]]:
    """Per channel metrics of a run (result columns ``vehicle.*`` and ``plant.*``) over ``window`` [s]."""
    t, _, _, perceived_vehicle, perceived_sim = perceived_signals(table, every, head, a, window=window)
    period = t[1] - t[0]
    out = {}
    for index, name in enumerate(CHANNELS):
        out[name] = channel_metrics(
            perceived_vehicle[index], perceived_sim[index], period, THRESHOLDS[index], max_lag
        )
    return out
