"""The driving simulator end to end: vehicle -> cueing -> controller -> plant through the five FMUs' master.

The FMUs are the native flavour (bit for bit the pythonfmu ones: tests/test_drive.py; ``--python`` runs the
pythonfmu FMUs instead, about 15 times slower).

For every manoeuvre (ISO 3888-1 lane change, braking, sine steer) and both cueing algorithms (classical
washout, predictive MPC with preview), plus no motion as the baseline, the figures of issue 14:

* no end-stop hit; every leg keeps >= 10 % of the stroke free at both ends;
* the tilt channel never turns faster than 3 deg/s;
* 10 s after the manoeuvre the references are back at neutral (1 mm, 0.1 deg) and so is the plant (its
  pose against its rest pose, the end pose of the run without motion: the Fuzzy-DSC platform rests ~5 mm
  low under the driver);
* braking: classical washout's perceived-f_x RMSE <= 0.92 x that of no motion, correlation >= 0.6;
* lane change: perceived yaw-rate correlation >= 0.9; perceived lateral cue (f_y): improved RMSE
  <= 0.85 x classical, correlation >= 0.5, |delay| <= 0.3 s.

Metrics are on the vestibular model's output (cueing_fmu.perception) of the vehicle's head signals and of
the simulator's head motion (from the plant's legs, yaw and their rates), sampled every 10 ms, from 0.5 s
before the manoeuvre to the end of the run. Run: ``.venv/bin/python bench/driving_cueing.py [--quick]``
(--quick: the lane change only).
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT))

from _common import emit, finish, line, parse_args  # noqa: E402

from cueing_fmu.perception import CHANNELS  # noqa: E402

MANOEUVRES = {0: "lane_change", 1: "braking", 2: "sine_steer"}
ALGORITHMS = {0: "classical", 1: "improved", 2: "none"}


def stop_time_for(manoeuvre: int) -> float:
    """End of the manoeuvre (default settings) plus the settling time, as ``fdsc drive`` runs it [s]."""
    from fdsc_apps.drive import Manoeuvre, default_stop_time
    from vehicle_fmu.manoeuvres import manoeuvre_end_time
    from vehicle_fmu.parameters import ManoeuvreSettings

    end = manoeuvre_end_time(ManoeuvreSettings(manoeuvre=manoeuvre))
    return default_stop_time(Manoeuvre(MANOEUVRES[manoeuvre], manoeuvre, end))


def run_drive(fmu_dir: Path, manoeuvre: int, algorithm: int, step: float = 1e-3):
    """Simulate one manoeuvre with one cueing algorithm; returns the result table as {column: array}."""
    from cosim.master import simulate
    from fdsc_apps.drive import driving_system

    result = simulate(
        driving_system(fmu_dir, {"vehicle.manoeuvre": manoeuvre, "cueing.algorithm": algorithm}),
        stop_time=stop_time_for(manoeuvre),
        step=step,
        progress=False,
    )
    return {name: result.rows[:, i] for i, name in enumerate(result.columns)}


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(
        argv,
        __doc__.splitlines()[0],
        lambda parser: parser.add_argument("--python", action="store_true", help="the pythonfmu FMUs"),
    )
    from cueing_fmu.assessment import assess, rest_pose
    from fmu_export.build import build_fmus
    from fmu_export.native_build import build_native_fmus

    lines: list[str] = []
    fmu_dir = Path(tempfile.mkdtemp(prefix="fdsc_driving_"))
    try:
        return _main(
            args, fmu_dir, lines, assess, rest_pose, build_fmus if args.python else build_native_fmus
        )
    finally:
        shutil.rmtree(fmu_dir, ignore_errors=True)


def _main(args, fmu_dir: Path, lines: list[str], assess, rest_pose, build_fmus) -> list[str]:
    build_fmus(fmu_dir)
    manoeuvres = (0,) if args.quick else (0, 1, 2)
    figures: dict[tuple[int, int], dict] = {}
    for manoeuvre in manoeuvres:
        rest = None
        for algorithm in (2, 0, 1):  # no motion first: its end pose is the plant's rest pose
            started = time.perf_counter()
            table = run_drive(fmu_dir, manoeuvre, algorithm)
            if algorithm == 2:
                rest = rest_pose(table)
            figures[(manoeuvre, algorithm)] = assess(table, rest=rest)
            wall = time.perf_counter() - started
            emit(lines, line(f"drive.{MANOEUVRES[manoeuvre]}.{ALGORITHMS[algorithm]} wall time", wall, "s"))
    for (manoeuvre, algorithm), f in figures.items():
        if algorithm == 2:
            continue
        name = f"drive.{MANOEUVRES[manoeuvre]}.{ALGORITHMS[algorithm]}"
        emit(lines, line(f"{name} end-stop hits", f["end_stop_hits"], "", "<= 0"))
        emit(lines, line(f"{name} smallest stroke reserve", f["stroke_reserve"], "of the stroke", ">= 0.1"))
        emit(
            lines,
            line(
                f"{name} largest tilt rate", math.degrees(f["tilt_rate_max_rad_s"]), "deg/s", "<= 3.0000001"
            ),
        )
        ref = f["reference_offset"]
        plant = f["plant_offset_from_rest"]
        at = f"{f['neutral_check_s'] - f['manoeuvre_end_s']:g} s after the manoeuvre"
        emit(lines, line(f"{name} reference |p_z| {at}", ref["pz_m"] * 1000.0, "mm", "<= 1"))
        angle = max(ref["alpha_rad"], ref["beta_rad"], ref["gamma_rad"])
        emit(lines, line(f"{name} reference max |angle| {at}", math.degrees(angle), "deg", "<= 0.1"))
        emit(lines, line(f"{name} plant |p_z - rest| {at}", plant["pz_m"] * 1000.0, "mm", "<= 1"))
        angle = max(plant["alpha_rad"], plant["beta_rad"], plant["gamma_rad"])
        emit(lines, line(f"{name} plant max |angle - rest| {at}", math.degrees(angle), "deg", "<= 0.1"))
    for manoeuvre in manoeuvres:
        for algorithm in (0, 1, 2):
            metrics = figures[(manoeuvre, algorithm)]["metrics"]
            for channel in CHANNELS:
                m = metrics[channel]
                emit(
                    lines,
                    line(
                        f"perceived.{MANOEUVRES[manoeuvre]}.{ALGORITHMS[algorithm]}.{channel}",
                        f"rmse {m['rmse']:.4g} (no motion {m['rmse_no_motion']:.4g}), npc {m['npc']:.3f}, "
                        f"delay {m['delay_s']:.2f} s, false cues {m['false_cue_fraction']:.3f}",
                    ),
                )
    if 1 in manoeuvres:
        braking = figures[(1, 0)]["metrics"]["f_x"]
        emit(
            lines,
            line(
                "braking.classical f_x RMSE / no motion",
                braking["rmse"] / braking["rmse_no_motion"],
                "x",
                "<= 0.92",
            ),
        )
        emit(lines, line("braking.classical f_x correlation", braking["npc"], "", ">= 0.6"))
    classical = figures[(0, 0)]["metrics"]
    improved = figures[(0, 1)]["metrics"]
    emit(lines, line("lane_change.classical yaw-rate correlation", classical["omega_z"]["npc"], "", ">= 0.9"))
    emit(lines, line("lane_change.improved yaw-rate correlation", improved["omega_z"]["npc"], "", ">= 0.9"))
    emit(
        lines,
        line(
            "lane_change f_y RMSE improved / classical",
            improved["f_y"]["rmse"] / classical["f_y"]["rmse"],
            "x",
            "<= 0.85",
        ),
    )
    emit(lines, line("lane_change.improved f_y correlation", improved["f_y"]["npc"], "", ">= 0.5"))
    emit(lines, line("lane_change.improved |f_y delay|", abs(improved["f_y"]["delay_s"]), "s", "<= 0.3"))
    return finish(lines, args)


if __name__ == "__main__":
    main()
