"""Long run: 1 hour of simulated time at 1 ms (paper scenario, Fuzzy-DSC): drift, NaN, memory.

The reference is periodic with 20 s (LCM of 5, 4, 6.67 and 10 s), so after the start-up the closed loop is
periodic too: the plant's state and mechanical energy at t = 60, 80, ..., 3600 s must agree. Their spread
is the drift. RSS is sampled every 2 s of wall time by a thread and must stay flat within 10 MB after the
first simulated minute. Run: python bench/long_run.py [--minutes 60]
"""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

import numpy as np
import psutil

from cosim.master import simulate
from fdsc_apps.inprocess import MEASURED
from fdsc_apps.scenario import paper_system
from plant_fmu import dynamics
from plant_fmu.parameters import PlatformParameters

FMU_DIR = Path(__file__).resolve().parent.parent / "build" / "fmus"

PERIOD = 20.0
STATE = MEASURED


def main(argv: list[str] | None = None) -> list[str]:
    parser = argparse.ArgumentParser()
    parser.add_argument("--minutes", type=float, default=60.0, help="simulated minutes (default 60)")
    args = parser.parse_args(argv)
    stop = 60.0 * args.minutes
    process = psutil.Process()
    samples: list[tuple[float, float]] = []
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            samples.append((time.perf_counter(), process.memory_info().rss / 2**20))
            done.wait(2.0)

    sampler = threading.Thread(target=sample, daemon=True)
    started = time.perf_counter()
    sampler.start()
    result = simulate(
        paper_system(FMU_DIR),
        stop_time=stop,
        step=1e-3,
        record=STATE,
        record_every=int(PERIOD / 1e-3),
        progress=False,
    )
    done.set()
    sampler.join()
    wall = time.perf_counter() - started
    states = np.column_stack([result[c] for c in STATE])
    p = PlatformParameters()
    energy = np.array(
        [dynamics.kinetic_energy(p, s[:4], s[4:]) + dynamics.potential_energy(p, s[:4]) for s in states]
    )
    settled = result.time >= 60.0 - 1e-9
    legs_spread = float(np.max(np.ptp(states[settled, :3], axis=0)))
    energy_spread = float(np.ptp(energy[settled]))
    finite = bool(np.all(np.isfinite(states)))
    # memory after the first simulated minute (wall time mapped linearly onto simulated time)
    t_wall = np.array([s[0] for s in samples]) - started
    rss = np.array([s[1] for s in samples])
    after = rss[t_wall >= wall * 60.0 / stop] if stop > 60 else rss
    rss_growth = float(after.max() - after.min()) if len(after) else float("nan")
    return [
        f"long_run.simulated_time: {stop:.0f} s at 1 ms in {wall:.0f} s wall "
        f"(real-time factor {stop / wall:.2f})",
        f"long_run.no_nan: {finite} (target: True, {'met' if finite else 'missed'})",
        f"long_run.periodic_leg_drift: {legs_spread:.3e} m over {int(settled.sum())} periods from 60 s "
        f"(target: within the integrator tolerance ~1e-6 m, {'met' if legs_spread < 1e-6 else 'missed'})",
        f"long_run.periodic_energy_drift: {energy_spread:.3e} J of {energy[settled].mean():.1f} J "
        f"(relative {energy_spread / abs(energy[settled].mean()):.2e})",
        f"long_run.rss_growth_after_first_minute: {rss_growth:.2f} MB (peak {rss.max():.1f} MB; target: <= 10 MB, "
        f"{'met' if rss_growth <= 10 else 'missed'})",
    ]


if __name__ == "__main__":
    for line in main():
        print(line)
