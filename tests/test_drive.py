"""The driving simulator's SSP and ``fdsc drive``: the SSD against the FMUs and the schemas, its parameter
sets, ``fdsc run --parameter-set`` on it, the files ``fdsc drive`` writes, recorded-signal tables, and the
errors (one line, naming the manoeuvre, the file and the line; a failed run keeps its rows)."""

from __future__ import annotations

import csv
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import CommandError
from cosim.fmu_info import read_fmu_info
from cosim.master import simulate
from cosim.results import read_csv
from cosim.ssp import load_ssp, validate_ssp
from cueing_fmu.perception import CHANNELS
from cueing_fmu.variables import MOTION_CUEING
from fdsc.cli import main
from fdsc_apps.drive import (
    CUEINGS,
    DRIVING_SSP_NAME,
    MANOEUVRES,
    METRIC_KEYS,
    SETTLE,
    default_stop_time,
    driving_loop,
    driving_source_dir,
    driving_system,
    parameter_set_name,
    resolve_manoeuvre,
)
from fmu_export.build import build_driving_ssp
from vehicle_fmu.manoeuvres import manoeuvre_end_time
from vehicle_fmu.parameters import ManoeuvreSettings

TABLE = """time,f_x,f_y,f_z,omega_x,omega_y,omega_z
0,0,0,9.81,0,0,0
0.2,-2,0.5,9.81,0,0,0.05
1.0,-4,1.0,9.81,0,0,0.1
"""


@pytest.fixture(scope="module")
def archive(fmu_dir, tmp_path_factory) -> Path:
    return build_driving_ssp(tmp_path_factory.mktemp("driving") / DRIVING_SSP_NAME, fmu_dir)


def test_the_driving_ssp_validates_and_connects_every_input(archive, fmu_dir) -> None:
    assert validate_ssp(archive) == []
    assert main(["validate", str(archive)]) == 0
    system = load_ssp(archive)
    assert list(system.components) == ["vehicle", "cueing", "controller", "plant"]
    fed = {c.target for c in system.connections}
    for name, component in system.components.items():
        inputs = read_fmu_info(component.fmu).names("input")
        missing = sorted(f"{name}.{i}" for i in inputs if f"{name}.{i}" not in fed)
        assert missing == (["plant.F_dist"] if name == "plant" else []), missing
    cueing_inputs = {v.name for v in MOTION_CUEING.variables if v.causality == "input"}
    assert {c.source for c in system.connections if c.target.startswith("cueing.")} == {
        f"vehicle.{n}" for n in cueing_inputs
    }
    assert len(system.connections) == len(cueing_inputs) + 8 + 8 + 4
    assert system.metadata["unconnected_inputs"] == ["plant.F_dist"]
    # the same loop, read from the sources, over a folder of FMUs
    ours = driving_system(fmu_dir)
    assert [(c.source, c.target) for c in ours.connections] == [
        (c.source, c.target) for c in system.connections
    ]
    assert [stem for _, stem in driving_loop()[0]] == [c.fmu.stem for c in system.components.values()]
    with zipfile.ZipFile(archive) as zf:
        names = sorted(zf.namelist())
    sets = sorted(f"resources/{parameter_set_name(m, c)}.ssv" for m in MANOEUVRES for c in CUEINGS)
    assert [n for n in names if n.endswith(".ssv")] == sets


def test_a_parameter_set_per_manoeuvre_and_cueing(archive) -> None:
    default = load_ssp(archive)
    assert {name: c.parameters for name, c in default.components.items()} == {
        "vehicle": {},
        "cueing": {},
        "controller": {},
        "plant": {},
    }
    assert default.metadata["parameter_sets"] == sorted(
        parameter_set_name(m, c) for m in MANOEUVRES for c in CUEINGS
    )
    for manoeuvre, index in MANOEUVRES.items():
        for cueing, algorithm in CUEINGS.items():
            system = load_ssp(archive, parameter_set=parameter_set_name(manoeuvre, cueing))
            assert system.components["vehicle"].parameters == {"manoeuvre": index}
            assert system.components["cueing"].parameters == {"algorithm": algorithm}
            assert system.components["plant"].parameters == {}


def test_the_default_experiment_covers_every_manoeuvre_and_its_washout(archive) -> None:
    experiment = load_ssp(archive).metadata["default_experiment"]
    assert experiment["step"] == 1e-3 and experiment["start"] == 0.0
    ends = [manoeuvre_end_time(ManoeuvreSettings(manoeuvre=i)) for i in MANOEUVRES.values()]
    assert experiment["stop"] >= max(ends) + SETTLE
    assert experiment["stop"] == max(default_stop_time(resolve_manoeuvre(m)) for m in MANOEUVRES)
    assert (driving_source_dir() / "SystemStructure.ssd").is_file()


@pytest.mark.slow
def test_fdsc_run_with_a_parameter_set_equals_fdsc_drive(archive, tmp_path, capsys) -> None:
    out = tmp_path / "run.csv"
    argv = ["run", str(archive), "--parameter-set", "braking_improved", "--stop-time", "0.3", "-q"]
    assert main([*argv, "-o", str(out)]) == 0
    run = read_csv(out)
    assert run.metadata["parameter_set"] == "braking_improved"
    assert main(["drive", "--ssp", str(archive), "--manoeuvre", "braking", "--cueing", "improved"] + [
        "--stop-time", "0.3", "--output-dir", str(tmp_path / "drive"), "--no-plots", "-q"
    ]) == 0  # fmt: skip
    drive = read_csv(tmp_path / "drive" / "drive.csv")
    shared = [c for c in drive.columns if c != "time"]
    assert len(shared) > 50 and set(shared) <= set(run.columns)
    for column in shared:
        np.testing.assert_array_equal(drive[column], run[column], err_msg=column)
    assert np.ptp(drive["cueing.beta_ref"]) > 0.0  # the preview of the braking already moves the platform
    # the default set is not the braking: the run differs
    other = simulate(load_ssp(archive), stop_time=0.3, record=("cueing.beta_ref",))
    assert np.max(np.abs(other["cueing.beta_ref"] - drive["cueing.beta_ref"])) > 1e-6


@pytest.mark.slow
def test_fdsc_drive_writes_results_metrics_figures_and_plots(archive, tmp_path, capsys) -> None:
    out = tmp_path / "drive"
    argv = ["drive", "--ssp", str(archive), "--manoeuvre", "sine-steer", "--cueing", "classical"]
    assert main([*argv, "--stop-time", "2.5", "--output-dir", str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "sine-steer, classical cueing: 0 end-stop hits" in printed
    assert "at the end of the run (t = 2.5 s" in printed  # too short to judge the return to neutral
    result = read_csv(out / "drive.csv")
    assert len(result.rows) == 2501 and result.time[-1] == 2.5
    required = ["cueing.theta_tilt", "cueing.phi_tilt", "plant.l1", "plant.l2", "plant.l3"]
    assert set(required + ["plant.end_stop_hits", "vehicle.f_y", "controller.F1"]) <= set(result.columns)
    assert not [c for c in result.columns if "_preview_" in c]
    assert result.metadata["drive"] == {
        "manoeuvre": "sine-steer",
        "cueing": "classical",
        "parameter_set": "sine_steer_classical",
    }
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics) == list(CHANNELS)
    for channel, values in metrics.items():
        assert list(values) == list(METRIC_KEYS), channel
        assert all(math.isfinite(v) for v in values.values())
    assert result["cueing.phi_tilt"][-1] > 0.005  # the steering's lateral cue, tilt-coordinated
    assert abs(result["plant.alpha"][-1] - result["cueing.alpha_ref"][-1]) < 1e-3  # and the plant follows
    figures = json.loads((out / "figures.json").read_text())
    assert figures["end_stop_hits"] == 0 and figures["settled_within_run"] is False
    assert figures["tilt_rate_max_rad_s"] <= math.radians(3.0) + 1e-12
    assert figures["stroke"] == {"l_min_m": 0.25, "l_max_m": 0.75}
    assert -0.01 < figures["rest_pose"]["pz_m"] < 0.0  # the platform rests a few mm low under the driver
    legs = np.column_stack([result[f"plant.l{i}"] for i in (1, 2, 3)])
    reserve = np.minimum(legs - 0.25, 0.75 - legs).min() / 0.5
    assert figures["stroke_reserve"] == pytest.approx(reserve, abs=1e-15)
    for name in ("cues.png", "pose.png", "legs.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name


def test_a_csv_of_recorded_signals_is_manoeuvre_3(archive, tmp_path, capsys) -> None:
    table = tmp_path / "recorded.csv"
    table.write_text(TABLE)
    out = tmp_path / "drive"
    argv = ["drive", "--ssp", str(archive), "--manoeuvre", str(table), "--cueing", "none"]
    assert main([*argv, "--stop-time", "1.2", "--output-dir", str(out), "--no-plots", "-q"]) == 0
    result = read_csv(out / "drive.csv")
    assert result.metadata["components"]["vehicle"]["parameters"] == {
        "manoeuvre": 3,
        "table_file": str(table.resolve()),
    }
    t = result.time
    np.testing.assert_allclose(result["vehicle.f_x"], np.interp(t, [0, 0.2, 1.0], [0, -2, -4]), atol=1e-12)
    np.testing.assert_allclose(
        result["vehicle.omega_z"], np.interp(t, [0, 0.2, 1.0], [0, 0.05, 0.1]), atol=1e-12
    )
    assert np.all(result["cueing.pz_ref"] == 0.0) and np.all(result["cueing.beta_ref"] == 0.0)  # no motion
    assert resolve_manoeuvre(str(table)).end_time == 2.0  # the table ends before the manoeuvre's start
    assert default_stop_time(resolve_manoeuvre(str(table))) == 13.0


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("time,f_x\n0,1\n", "recorded.csv', line 1: header must be time,f_x,f_y,f_z,omega_x,omega_y,omega_z"),
        (TABLE + "1.5,0,0,abc,0,0,0\n", "recorded.csv', line 5: f_z (column 4) is not a number"),
        (TABLE + "0.5,0,0,9.81,0,0,0\n", "recorded.csv', line 5: time 0.5 s does not increase"),
    ],
)
def test_a_bad_table_is_one_line_naming_file_and_line(tmp_path, capsys, content, message) -> None:
    table = tmp_path / "recorded.csv"
    table.write_text(content)
    assert main(["drive", "--manoeuvre", str(table), "--output-dir", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fdsc drive: error: vehicle table ")
    assert message in err[0]
    assert not (tmp_path / "out").exists()  # checked before anything runs


def test_bad_manoeuvre_and_missing_file_are_one_line(tmp_path, capsys) -> None:
    assert main(["drive", "--manoeuvre", "slalom", "--output-dir", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "fdsc drive: error: unknown manoeuvre 'slalom': expected iso3888, braking, sine-steer or a CSV file "
        "of recorded vehicle signals (time,f_x,f_y,f_z,omega_x,omega_y,omega_z)"
    ]
    missing = tmp_path / "nowhere.csv"
    assert main(["drive", "--manoeuvre", str(missing), "--output-dir", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"vehicle table {str(missing)!r}: cannot read the file" in err[0]
    with pytest.raises(CommandError, match="unknown cueing 'fast'"):
        from fdsc_apps.drive import resolve_cueing

        resolve_cueing("fast")
    with pytest.raises(SystemExit):  # argparse: one usage line and the choices
        main(["drive", "--cueing", "fast"])
    assert "invalid choice: 'fast'" in capsys.readouterr().err


@pytest.mark.slow
def test_a_failed_drive_keeps_its_rows(archive, tmp_path, capsys) -> None:
    """The platform without force (F_max = 1 N), soft end stops, the driver off centre: it falls, tips, and
    the plant fails when the legs describe no pose; the rows up to there are in drive.csv."""
    out = tmp_path / "drive"
    sets = ["plant.F_max=1", "plant.k_stop=1", "plant.c_stop=0", "plant.x_h=0.5"]
    argv = ["drive", "--ssp", str(archive), "--manoeuvre", "braking", "--stop-time", "3"]
    assert main([*argv, "--output-dir", str(out), "-q", *[a for s in sets for a in ("--set", s)]]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    failure = [line for line in err if line.startswith("fdsc drive:")]
    assert len(failure) == 2
    assert failure[0].startswith("fdsc drive: error: plant: fmi2DoStep returned discard at t = ")
    assert "describe no pitch angle" in failure[0]
    rows = sum(1 for _ in csv.reader((out / "drive.csv").open())) - 1
    assert failure[1] == f"fdsc drive: the {rows} rows computed before the failure are in {out / 'drive.csv'}"
    assert 1000 < rows < 3001
    result = read_csv(out / "drive.csv")
    assert "co-simulation" in result.metadata["error"] or "plant" in result.metadata["error"]
    assert not (out / "metrics.json").exists()


def test_fdsc_build_writes_the_driving_ssp(fmu_dir, tmp_path, monkeypatch, capsys) -> None:
    """The hook in build_all: DrivingSimulator.ssp beside FuzzyDSCPlatform.ssp, from the same FMUs (the
    FMUs copied from the session's build, also in place of the native flavour: tests/test_native_fmus_hosts.py
    builds that)."""
    import shutil

    from fmu_export import build

    def copy_fmus(dest, **_):
        Path(dest).mkdir(parents=True, exist_ok=True)
        return [Path(shutil.copy2(p, dest)) for p in sorted(fmu_dir.glob("*.fmu"))]

    def submit_copies(pool, dest, *_, **__):  # stands in for the native flavour's compilers here
        return [pool.submit(lambda path=path: path) for path in copy_fmus(dest)]

    monkeypatch.setattr(build, "build_fmus", copy_fmus)
    monkeypatch.setattr(build, "submit_native_fmus", submit_copies)
    outputs = build.build_all(tmp_path)
    ssps = [p for p in outputs if p.suffix == ".ssp"]
    assert ssps == [
        tmp_path / "FuzzyDSCPlatform.ssp",
        tmp_path / DRIVING_SSP_NAME,
        tmp_path / "FuzzyDSCPlatformNative.ssp",
        tmp_path / "DrivingSimulatorNative.ssp",
        tmp_path / "FuzzyDSCPlatformFMI3.ssp",
    ]
    with zipfile.ZipFile(tmp_path / DRIVING_SSP_NAME) as zf:
        for stem in ("VehicleManoeuvre", "MotionCueing", "FuzzyDSCController", "Platform4DOF"):
            assert zf.read(f"resources/{stem}.fmu") == (tmp_path / "fmus" / f"{stem}.fmu").read_bytes()
    assert main(["validate", str(tmp_path / DRIVING_SSP_NAME)]) == 0
    assert capsys.readouterr().out.strip() == f"{tmp_path / DRIVING_SSP_NAME}: 0 problems"


@pytest.mark.slow
def test_the_native_driving_ssp_gives_the_python_flavours_run(archive, tmp_path_factory, tmp_path) -> None:
    """DrivingSimulatorNative.ssp (what fdsc build writes from fmus-native/) drives the same run bit for bit."""
    from native_fmu_helpers import build_native

    native = build_driving_ssp(tmp_path / "DrivingSimulatorNative.ssp", build_native())
    texts = []
    for ssp, folder in ((archive, "python"), (native, "native")):
        args = ["drive", "--ssp", str(ssp), "--stop-time", "0.2", "--no-plots", "-q"]
        assert main([*args, "--output-dir", str(tmp_path / folder)]) == 0
        texts.append((tmp_path / folder / "drive.csv").read_text())
    assert texts[0] == texts[1] and len(texts[0].splitlines()) > 100
