"""``fdsc animate``: the drawing's geometry (the plant's kinematics), the frame selection, the written GIF
(frame count, size, frame duration), the results it works on (paper loop, SSP run, drive) and its errors."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cosim.errors import CommandError, ResultsFileError
from cosim.master import simulate
from cosim.results import SimulationResult, read_csv
from cosim.ssp import load_ssp
from fdsc.cli import main
from fdsc_apps.animate import Geometry, animate, caption, frame_rows, geometry_of, platform_pose
from fdsc_apps.drive import driving_system, resolve_manoeuvre, run_drive
from fdsc_apps.inprocess import run_in_process
from fmu_export.build import build_ssp
from fmu_support.kinematics import inverse_kinematics, joint_positions

DPI = 80
SIZE = (512, 448)  # the default figure, 6.4 x 5.6 in at 80 dpi


def _results(tmp_path: Path, rows: int = 6, extra: bool = True) -> Path:
    """A small results CSV: the platform heaving, rolling, pitching and turning, with a vehicle's cues."""
    t = np.linspace(0.0, 0.05 * (rows - 1), rows)
    pose = [(0.02 * k, math.radians(2.0 * k), math.radians(-3.0 * k)) for k in range(rows)]
    legs = np.array([inverse_kinematics(0.5, 0.5, *p) for p in pose])
    columns = ["time", "plant.l1", "plant.l2", "plant.l3", "plant.gamma"]
    data = [t, legs[:, 0], legs[:, 1], legs[:, 2], np.radians(10.0) * np.arange(rows)]
    if extra:
        columns += ["vehicle.f_x", "vehicle.f_y", "vehicle.omega_z", "cueing.theta_tilt", "cueing.phi_tilt"]
        columns += ["plant.end_stop_hits"]
        data += [-t, 2.0 * t, 0.1 * t, 0.01 * t, -0.01 * t, np.zeros(rows)]
    path = tmp_path / "small.csv"
    SimulationResult(columns, np.column_stack(data)).write_csv(path)
    return path


def _frames(path: Path) -> tuple[int, tuple[int, int], int]:
    with Image.open(path) as image:
        return image.n_frames, image.size, int(image.info["duration"])


def test_the_drawing_follows_the_kinematics() -> None:
    geometry = Geometry()
    for pz, alpha, beta, gamma in ((0.0, 0.0, 0.0, 0.0), (0.03, 0.05, -0.08, 0.7), (-0.1, -0.1, 0.1, -2.0)):
        legs = inverse_kinematics(geometry.a, geometry.l0, pz, alpha, beta)
        pose = platform_pose(geometry, *legs, gamma)
        np.testing.assert_allclose(pose.corners[2], legs, atol=1e-12)  # the panel's corners sit on the legs
        assert (pose.pz, pose.alpha, pose.beta) == pytest.approx((pz, alpha, beta), abs=1e-12)
        assert pose.centre[2] == pytest.approx(geometry.l0 + pz, abs=1e-12)
        joints = joint_positions(geometry.a)
        for i, (x, y) in enumerate(joints):  # the turntable carries the joints round by gamma
            expected = (x * math.cos(gamma) - y * math.sin(gamma), x * math.sin(gamma) + y * math.cos(gamma))
            assert tuple(pose.base[:2, i]) == pytest.approx(expected, abs=1e-12)
            assert pose.base[2, i] == 0.0
        head = pose.head - pose.centre
        assert np.linalg.norm(head) == pytest.approx(geometry.head_height)
    pitched = platform_pose(geometry, *inverse_kinematics(0.5, 0.5, 0.0, 0.0, 0.1), 0.0)
    assert pitched.head[0] == pytest.approx(0.8 * math.sin(0.1))  # pitch nose down moves the head forward


def test_frame_selection() -> None:
    time = np.arange(0, 10001) * 1e-3
    rows, every = frame_rows(time, 20.0, None, None, None)
    assert every == 50 and len(rows) == 201 and rows[-1] == 10000  # real time at 20 fps
    rows, every = frame_rows(time, 10.0, 2.0, 3.0, 250)
    assert every == 250 and list(rows) == [2000, 2250, 2500, 2750, 3000]
    with pytest.raises(
        CommandError, match=r"no rows in the time span \[11, 12\] s; the results cover \[0, 10\] s"
    ):
        frame_rows(time, 20.0, 11.0, 12.0, None)
    with pytest.raises(CommandError, match="--fps must be a positive number, got 0"):
        frame_rows(time, 0.0, None, None, None)
    with pytest.raises(CommandError, match="--every must be an integer >= 1, got 0"):
        frame_rows(time, 20.0, None, None, 0)


def test_the_gif_has_one_frame_per_row_picked(tmp_path, capsys) -> None:
    source = _results(tmp_path, rows=6)
    out = tmp_path / "platform.gif"
    assert main(["animate", str(source), "-o", str(out), "--every", "1", "--fps", "5"]) == 0
    assert capsys.readouterr().out.strip() == (
        f"wrote {out}: 6 frames at 5 fps, t = 0 .. 0.25 s (every 1 rows)"
    )
    assert _frames(out) == (6, SIZE, 200)
    with Image.open(out) as image:  # the frames differ: the platform moves
        image.seek(0)
        first = np.asarray(image.convert("RGB"), dtype=int)
        image.seek(5)
        last = np.asarray(image.convert("RGB"), dtype=int)
    assert np.count_nonzero(np.any(first != last, axis=2)) > 1000
    animation = animate(source, tmp_path / "span.gif", fps=10, start=0.1, stop=0.2, every=2, dpi=40)
    assert (animation.frames, animation.start, animation.stop, animation.every) == (2, 0.1, 0.2, 2)
    assert _frames(animation.path) == (2, (256, 224), 100)


def test_the_caption_writes_time_pose_and_cues(tmp_path) -> None:
    result = read_csv(_results(tmp_path, rows=3))
    geometry = Geometry()
    pose = platform_pose(geometry, *result.rows[2, 1:4], result.rows[2, 4])
    text = caption(result, 2, pose).splitlines()
    assert text[0] == "t =   0.100 s"
    assert text[1] == "pose   p_z  +40.0 mm  roll +4.00  pitch -6.00  yaw +20.00 deg"
    assert text[2] == "car    f_x -0.10  f_y +0.20 m/s2  yaw rate  +0.57 deg/s"
    assert text[3] == "tilt   pitch +0.06  roll -0.06 deg" and text[4] == "end-stop hits 0"
    bare = read_csv(_results(tmp_path, rows=3, extra=False))
    assert len(caption(bare, 2, pose).splitlines()) == 2  # a paper run: no vehicle, no tilt


def test_missing_columns_and_bad_files_are_named(tmp_path, capsys) -> None:
    path = tmp_path / "legs.csv"
    SimulationResult(["time", "plant.l1"], np.array([[0.0, 0.5], [0.1, 0.5]])).write_csv(path)
    assert main(["animate", str(path), "-o", str(tmp_path / "a.gif")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"fdsc animate: error: {path}: no column plant.l2, plant.l3, plant.gamma; fdsc animate needs the "
        "plant's outputs plant.l1, plant.l2, plant.l3, plant.gamma (as fdsc run, paper and drive record them)"
    ]
    assert not (tmp_path / "a.gif").exists()
    with pytest.raises(
        CommandError, match=r"cannot write .*a\.png: the animation is a \.gif or an \.mp4 file"
    ):
        animate(_results(tmp_path), tmp_path / "a.png")
    assert main(["animate", str(tmp_path / "none.csv"), "-o", str(tmp_path / "a.gif")]) == 1
    assert "does not exist" in capsys.readouterr().err
    broken = tmp_path / "broken.csv"
    broken_legs = np.array([[0.0, 0.5, 0.5, 0.5, 0.0], [0.1, 0.5, 2.5, 0.25, 0.0]])
    SimulationResult(["time", "plant.l1", "plant.l2", "plant.l3", "plant.gamma"], broken_legs).write_csv(
        broken
    )
    with pytest.raises(
        ResultsFileError, match=r"broken\.csv, t = 0\.1 s: legs l2=2\.5 m, l3=0\.25 m describe no roll"
    ):
        animate(broken, tmp_path / "b.gif", every=1)
    if shutil.which("ffmpeg") is None:
        with pytest.raises(CommandError, match="an .mp4 needs ffmpeg on PATH"):
            animate(_results(tmp_path), tmp_path / "a.mp4", every=1)
    else:
        out = animate(_results(tmp_path), tmp_path / "a.mp4", every=1)
        assert out.frames == 6 and out.path.stat().st_size > 1000


def test_the_sidecar_gives_the_geometry(tmp_path) -> None:
    result = read_csv(_results(tmp_path))
    assert geometry_of(result) == Geometry(a=0.5, l0=0.5, l_min=0.25, l_max=0.75, head_height=0.8)
    result.metadata["components"] = {
        "plant": {"parameters": {"l_max": "0.9", "a": 0.6}},
        "cueing": {"parameters": {"head_height": 0.7}},
    }
    assert geometry_of(result) == Geometry(a=0.6, l0=0.5, l_min=0.25, l_max=0.9, head_height=0.7)
    result.metadata["components"]["plant"]["parameters"]["l0"] = "long"
    with pytest.raises(ResultsFileError, match="plant.l0 = 'long', not a number"):
        geometry_of(result)


@pytest.mark.slow
def test_every_kind_of_results_csv(fmu_dir, tmp_path) -> None:
    """The paper loop in-process, an SSP run of the platform and a drive: each animates."""
    paper = tmp_path / "paper.csv"
    run_in_process(stop_time=0.2).write_csv(paper)
    ssp = build_ssp(tmp_path / "FuzzyDSCPlatform.ssp", fmu_dir)
    run = tmp_path / "ssp_run.csv"
    simulate(load_ssp(ssp, parameter_set="heavy_driver_1500N"), stop_time=0.2, output=run)
    drive = run_drive(
        resolve_manoeuvre("iso3888"),
        "classical",
        tmp_path / "drive",
        driving_system(fmu_dir),
        0.2,
        plots=False,
    )
    for source in (paper, run, drive.files["results"]):
        out = animate(source, tmp_path / f"{Path(source).stem}.gif", fps=20, dpi=DPI)
        assert out.frames == 5 and out.every == 50  # real time at 20 fps: every 50th of the 1 ms rows
        assert _frames(out.path) == (5, SIZE, 50)
