"""Issue 14's figures, measured through ``fdsc drive`` on the driving simulator's SSP, for every manoeuvre
with classical and improved cueing (full runs: the manoeuvre and 10 s of washout after it).

Exact by construction, so tested: no end-stop hit, every leg keeps 10 % of the stroke, the tilt channel never
turns faster than 3 deg/s (the limiter), the references and the plant back at neutral (1 mm, 0.1 deg) 10 s
after the manoeuvre. The perception figures of the issue (braking: f_x RMSE <= 0.92 x no motion,
correlation >= 0.6; lane change: yaw correlation >= 0.9, lateral RMSE improved <= 0.85 x classical,
correlation >= 0.5, delay <= 0.3 s) are measured numbers: they are printed and checked against the issue's
bounds too (bench/driving_cueing.py reports them with the rest of the benchmarks).

The runs use the native flavour (DrivingSimulatorNative.ssp, what ``fdsc build`` writes from fmus-native/):
the same numbers bit for bit as the pythonfmu FMUs (tests/test_drive.py compares both through ``fdsc drive``;
the native cores equal the Python ones in tests/test_native_vehicle.py and tests/test_native_cueing.py), at a
tenth of the time.
"""

from __future__ import annotations

import json
import math
from typing import Any

import pytest
from native_fmu_helpers import build_native

from fdsc.cli import main
from fmu_export.build import build_driving_ssp
from fmu_export.paths import DRIVING_NATIVE_SSP_NAME

pytestmark = pytest.mark.slow  # six runs of 17-19 simulated seconds

MANOEUVRES = ("iso3888", "braking", "sine-steer")
CUEINGS = ("classical", "improved")


@pytest.fixture(scope="module")
def drives(tmp_path_factory):
    """``fdsc drive`` runs on demand, once each: (manoeuvre, cueing) -> (figures.json, metrics.json)."""
    folder = tmp_path_factory.mktemp("drives")
    archive = build_driving_ssp(folder / DRIVING_NATIVE_SSP_NAME, build_native())
    done: dict[tuple[str, str], tuple[dict[str, Any], dict[str, Any]]] = {}

    def run(manoeuvre: str, cueing: str) -> tuple[dict[str, Any], dict[str, Any]]:
        if (manoeuvre, cueing) not in done:
            out = folder / f"{manoeuvre}_{cueing}"
            argv = ["drive", "--ssp", str(archive), "--manoeuvre", manoeuvre, "--cueing", cueing]
            assert main([*argv, "--output-dir", str(out), "--no-plots", "-q"]) == 0
            done[(manoeuvre, cueing)] = (
                json.loads((out / "figures.json").read_text()),
                json.loads((out / "metrics.json").read_text()),
            )
        return done[(manoeuvre, cueing)]

    return run


@pytest.mark.parametrize("cueing", CUEINGS)
@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
def test_workspace_tilt_rate_and_return_to_neutral(drives, manoeuvre, cueing) -> None:
    figures, _ = drives(manoeuvre, cueing)
    reference, plant = figures["reference_offset"], figures["plant_offset_from_rest"]
    print(
        f"{manoeuvre} {cueing}: end-stop hits {figures['end_stop_hits']}, stroke reserve "
        f"{100 * figures['stroke_reserve']:.1f} %, tilt rate {math.degrees(figures['tilt_rate_max_rad_s']):.4f} "
        f"deg/s; at t = {figures['neutral_check_s']:g} s reference |p_z| {1000 * reference['pz_m']:.4f} mm, "
        f"plant |p_z - rest| {1000 * plant['pz_m']:.4f} mm, max |angle - rest| "
        f"{math.degrees(max(plant['alpha_rad'], plant['beta_rad'], plant['gamma_rad'])):.5f} deg"
    )
    assert figures["end_stop_hits"] == 0
    assert figures["stroke_reserve"] >= 0.1
    assert figures["tilt_rate_max_rad_s"] <= math.radians(3.0) * (1.0 + 1e-12)
    assert figures["tilt_rate_max_rad_s"] > math.radians(0.5)  # the tilt channel did work
    assert figures["settled_within_run"]
    assert figures["neutral_check_s"] == pytest.approx(figures["manoeuvre_end_s"] + 10.0, abs=1e-6)
    for offsets in (reference, plant):
        assert offsets["pz_m"] <= 1e-3
        assert max(offsets["alpha_rad"], offsets["beta_rad"], offsets["gamma_rad"]) <= math.radians(0.1)


def test_braking_classical_cues_the_deceleration(drives) -> None:
    figures, metrics = drives("braking", "classical")
    f_x = figures["metrics"]["f_x"]
    ratio = f_x["rmse"] / f_x["rmse_no_motion"]
    print(f"braking classical: f_x RMSE {f_x['rmse']:.4f} = {ratio:.3f} x no motion, npc {f_x['npc']:.3f}")
    assert metrics["f_x"]["rmse"] == f_x["rmse"]
    assert ratio <= 0.92
    assert f_x["npc"] >= 0.6


def test_lane_change_yaw_and_lateral_cue(drives) -> None:
    classical = drives("iso3888", "classical")[1]
    improved = drives("iso3888", "improved")[1]
    ratio = improved["f_y"]["rmse"] / classical["f_y"]["rmse"]
    print(
        f"lane change: yaw npc classical {classical['omega_z']['npc']:.3f}, improved "
        f"{improved['omega_z']['npc']:.3f}; f_y RMSE improved / classical {ratio:.3f}, improved npc "
        f"{improved['f_y']['npc']:.3f}, delay {improved['f_y']['delay_s']:.2f} s"
    )
    assert classical["omega_z"]["npc"] >= 0.9 and improved["omega_z"]["npc"] >= 0.9
    assert ratio <= 0.85
    assert improved["f_y"]["npc"] >= 0.5
    assert abs(improved["f_y"]["delay_s"]) <= 0.3
