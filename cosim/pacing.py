"""Real-time pacing: hold the simulation back to wall-clock time (times a speed factor), measure how late
each communication point is reached and count overruns.

The wait sleeps until :data:`SPIN_S` before the point's wall time and spins on the clock for the rest, so a
point starts within microseconds of its time unless the process was late already (a step that took too
long, the scheduler that gave the core to another process). The lateness of every point goes into a
histogram of 1 us bins (bounded memory for runs of any length), from which the statistics give the median,
p99, p99.9 and the worst.
"""

from __future__ import annotations

import time

import numpy as np

OVERRUN_S = 1e-3
"""Lateness above which a communication point counts as an overrun [s]."""
SPIN_S = 2e-4
"""The last part of a wait spent spinning on the clock instead of sleeping [s]."""
BIN_S = 1e-6
"""Width of the lateness histogram's bins [s]."""
BINS = 100_000
"""Bins of the histogram (0..100 ms; later points fall into the last bin, the worst stays exact)."""


class RealTimePacer:
    """Sleeps until the wall clock reaches each communication point; ``speed`` simulated seconds per wall
    second, counted from ``wall_start`` (a ``time.perf_counter()`` value) and ``start_time`` [s]."""

    def __init__(self, speed: float, wall_start: float, start_time: float) -> None:
        self.speed = speed
        self.wall_start = wall_start
        self.start_time = start_time
        self.overruns = 0
        self.worst_lateness = 0.0
        self.histogram = np.zeros(BINS, dtype=np.int64)
        self.points = 0

    def wait(self, t: float) -> None:
        """Return when simulated time ``t`` [s] is due; late points are counted, not made up."""
        clock = time.perf_counter
        target = self.wall_start + (t - self.start_time) / self.speed
        ahead = target - clock()
        if ahead > SPIN_S:
            time.sleep(ahead - SPIN_S)
        now = clock()
        while now < target:
            now = clock()
        self.add(now - target)

    def add(self, lateness: float) -> None:
        """Count one point reached ``lateness`` [s] after its time."""
        self.points += 1
        if lateness > OVERRUN_S:
            self.overruns += 1
        if lateness > self.worst_lateness:
            self.worst_lateness = lateness
        self.histogram[min(BINS - 1, max(0, int(lateness / BIN_S)))] += 1

    def add_many(self, lateness: np.ndarray) -> None:
        """Count many points at once (the compiled loop's measurements) [s]."""
        if not len(lateness):
            return
        self.points += len(lateness)
        self.overruns += int(np.count_nonzero(lateness > OVERRUN_S))
        self.worst_lateness = max(self.worst_lateness, float(lateness.max()))
        bins = np.clip((lateness / BIN_S).astype(np.int64), 0, BINS - 1)
        self.histogram += np.bincount(bins, minlength=BINS)

    def quantile(self, q: float) -> float:
        """The lateness that ``q`` of the points did not exceed (to the bin: 1 us) [s]."""
        if not self.points:
            return 0.0
        index = int(np.searchsorted(np.cumsum(self.histogram), q * self.points))
        return min((index + 1) * BIN_S, self.worst_lateness)

    def statistics(self) -> dict[str, float]:
        return {
            "overruns": self.overruns,
            "worst_lateness_s": self.worst_lateness,
            "paced_points": self.points,
            "lateness_median_s": self.quantile(0.5),
            "lateness_p99_s": self.quantile(0.99),
            "lateness_p999_s": self.quantile(0.999),
        }
