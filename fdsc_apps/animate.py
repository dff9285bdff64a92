"""``fdsc animate``: a 3D view of the platform moving, from any results CSV with the plant's outputs.

The pose comes from the recorded legs and yaw (``plant.l1..l3``, ``plant.gamma``) through the kinematics of
``fmu_support/kinematics.py`` (docs/model.md section 2): the turntable turns by gamma about OZ, the three
vertical pistons stand on it at b1 = (2a, 0), b2 = (-a, sqrt(3) a), b3 = (-a, -sqrt(3) a), and the panel's
corners sit on them at O' + R (b_i, 0) with O' = (0, 0, l0 + p_z) and R = Rz(gamma) Rx(alpha) Ry(beta). The
geometry (a, l0, l_min, l_max) is the plant's defaults, overridden by the parameters the results' JSON
sidecar records. Each frame writes the time, the pose and, when the columns are there, the vehicle's cues,
the tilt-coordination angles and the end-stop hits. GIF through matplotlib's PillowWriter (no extra
dependency); MP4 through ffmpeg when it is on PATH.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CommandError, ResultsFileError
from cosim.results import SimulationResult, read_results
from fmu_support.kinematics import forward_kinematics, joint_positions
from plant_fmu.parameters import PlatformParameters

LEGS = ("l1", "l2", "l3", "gamma")
"""The plant outputs the animation needs (with ``time``)."""
FORMATS = (".gif", ".mp4")
DEG = 180.0 / math.pi


_PLATFORM = PlatformParameters()
"""The plant's defaults: the drawing's geometry unless the results record others."""


@dataclass(frozen=True)
class Geometry:
    """Platform geometry of the drawing [m]: inradius, home length, stroke, head above the panel centre."""

    a: float = float(_PLATFORM.a)
    l0: float = float(_PLATFORM.l0)
    l_min: float = float(_PLATFORM.l_min)
    l_max: float = float(_PLATFORM.l_max)
    head_height: float = 0.8


@dataclass(frozen=True)
class Animation:
    """What :func:`animate` wrote: the file, its frame count and rate, the time span shown [s]."""

    path: Path
    frames: int
    fps: int
    start: float
    stop: float
    every: int


def geometry_of(result: SimulationResult, instance: str = "plant") -> Geometry:
    """The plant's defaults, overridden by the parameters of ``instance`` (and the cueing's head height)
    that the results' sidecar records."""
    values: dict[str, float] = {f.name: getattr(Geometry, f.name) for f in fields(Geometry)}
    components = result.metadata.get("components") or {}
    recorded = (components.get(instance) or {}).get("parameters") or {}
    for name in ("a", "l0", "l_min", "l_max"):
        if name in recorded:
            values[name] = _number(recorded[name], f"{instance}.{name}")
    cueing = (components.get("cueing") or {}).get("parameters") or {}
    if "head_height" in cueing:
        values["head_height"] = _number(cueing["head_height"], "cueing.head_height")
    return Geometry(**values)


def _number(value: Any, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ResultsFileError(f"the results' sidecar gives {name} = {value!r}, not a number") from None
    if not math.isfinite(out):
        raise ResultsFileError(f"the results' sidecar gives {name} = {value!r}, not a finite number")
    return out


def frame_rows(
    time: np.ndarray, fps: float, start: float | None, stop: float | None, every: int | None
) -> tuple[np.ndarray, int]:
    """Row indices of the frames and the row stride: rows within [start, stop] [s], every ``every``-th
    (default: the stride that plays the run in real time at ``fps``)."""
    if not (math.isfinite(fps) and fps > 0.0):
        raise CommandError(f"--fps must be a positive number, got {fps!r}")
    if every is not None and every < 1:
        raise CommandError(f"--every must be an integer >= 1, got {every!r}")
    lo = time[0] if start is None else start
    hi = time[-1] if stop is None else stop
    span = np.flatnonzero((time >= lo - 1e-9) & (time <= hi + 1e-9))
    if span.size == 0:
        raise CommandError(
            f"no rows in the time span [{lo:g}, {hi:g}] s; the results cover [{time[0]:g}, {time[-1]:g}] s"
        )
    if every is None:
        step = float(np.median(np.diff(time[span]))) if span.size > 1 else 1.0
        every = max(1, int(round(1.0 / (fps * step)))) if step > 0.0 else 1
    return span[::every], every


def _rotation(alpha: float, beta: float, gamma: float) -> np.ndarray:
    """R = Rz(gamma) Rx(alpha) Ry(beta)."""
    ca, sa, cb, sb, cg, sg = (
        math.cos(alpha),
        math.sin(alpha),
        math.cos(beta),
        math.sin(beta),
        math.cos(gamma),
        math.sin(gamma),
    )
    rz = np.array([[cg, -sg, 0.0], [sg, cg, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    ry = np.array([[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]])
    return rz @ rx @ ry


@dataclass(frozen=True)
class Pose:
    """What one frame draws: base joints, panel corners, panel centre, head, forward mark [m] (3 x n)."""

    base: np.ndarray
    corners: np.ndarray
    centre: np.ndarray
    head: np.ndarray
    forward: np.ndarray
    rim: np.ndarray
    pz: float
    alpha: float
    beta: float
    gamma: float


def platform_pose(geometry: Geometry, l1: float, l2: float, l3: float, gamma: float) -> Pose:
    """The drawing's points for the legs and yaw (forward kinematics; ValueError if the legs describe no
    pose)."""
    a = geometry.a
    pz, alpha, beta = forward_kinematics(a, geometry.l0, l1, l2, l3)
    joints = np.array([[x, y, 0.0] for x, y in joint_positions(a)]).T
    yaw = _rotation(0.0, 0.0, gamma)
    rotation = _rotation(alpha, beta, gamma)
    centre = np.array([0.0, 0.0, geometry.l0 + pz])
    corners = centre[:, None] + rotation @ joints
    head = centre + rotation @ np.array([0.0, 0.0, geometry.head_height])
    forward = centre + rotation @ np.array([1.6 * a, 0.0, 0.0])
    angles = np.linspace(0.0, 2.0 * math.pi, 49)
    radius = 2.3 * a
    rim = yaw @ np.vstack([radius * np.cos(angles), radius * np.sin(angles), np.zeros_like(angles)])
    return Pose(yaw @ joints, corners, centre, head, forward, rim, pz, alpha, beta, gamma)


def caption(result: SimulationResult, row: int, pose: Pose) -> str:
    """The text of a frame: time, pose, and the vehicle's cues, tilt and end stops when recorded."""
    columns = set(result.columns)
    values = result.rows[row]

    def get(name: str) -> float:
        return float(values[result.columns.index(name)])

    lines = [
        f"t = {values[0]:7.3f} s",
        f"pose   p_z {1000.0 * pose.pz:+6.1f} mm  roll {pose.alpha * DEG:+5.2f}  pitch {pose.beta * DEG:+5.2f}  "
        f"yaw {pose.gamma * DEG:+6.2f} deg",
    ]
    if {"vehicle.f_x", "vehicle.f_y", "vehicle.omega_z"} <= columns:
        lines.append(
            f"car    f_x {get('vehicle.f_x'):+5.2f}  f_y {get('vehicle.f_y'):+5.2f} m/s2  "
            f"yaw rate {get('vehicle.omega_z') * DEG:+6.2f} deg/s"
        )
    if {"cueing.theta_tilt", "cueing.phi_tilt"} <= columns:
        lines.append(
            f"tilt   pitch {get('cueing.theta_tilt') * DEG:+5.2f}  roll {get('cueing.phi_tilt') * DEG:+5.2f} deg"
        )
    if "plant.end_stop_hits" in columns:
        lines.append(f"end-stop hits {int(get('plant.end_stop_hits'))}")
    return "\n".join(lines)


def _leg_colour(length: float, geometry: Geometry) -> str:
    stroke = geometry.l_max - geometry.l_min
    reserve = min(length - geometry.l_min, geometry.l_max - length) / stroke
    if reserve <= 0.0:
        return "red"
    return "orange" if reserve < 0.1 else "green"


def animate(
    results: Path | str,
    output: Path | str,
    fps: int = 20,
    start: float | None = None,
    stop: float | None = None,
    every: int | None = None,
    instance: str = "plant",
    dpi: int = 80,
    size: Sequence[float] = (6.4, 5.6),
) -> Animation:
    """Write the animation of the results CSV ``results`` to ``output`` (.gif, or .mp4 with ffmpeg)."""
    output = Path(output)
    suffix = output.suffix.lower()
    if suffix not in FORMATS:
        raise CommandError(f"cannot write {output}: the animation is a .gif or an .mp4 file")
    result = read_results(results)
    needed = [f"{instance}.{name}" for name in LEGS]
    missing = [name for name in needed if name not in result.columns]
    if missing:
        raise ResultsFileError(
            f"{results}: no column {', '.join(missing)}; fdsc animate needs the plant's outputs "
            f"{', '.join(needed)} (as fdsc run, paper and drive record them)"
        )
    if len(result.rows) == 0:
        raise ResultsFileError(f"{results}: the file holds no rows")
    rows, stride = frame_rows(result.time, fps, start, stop, every)
    geometry = geometry_of(result, instance)
    index = [result.columns.index(name) for name in needed]
    poses = []
    for row in rows:
        l1, l2, l3, gamma = (float(result.rows[row, i]) for i in index)
        try:
            poses.append(platform_pose(geometry, l1, l2, l3, gamma))
        except ValueError as exc:
            raise ResultsFileError(f"{results}, t = {result.time[row]:g} s: {exc}") from None

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation as mpl_animation
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]

    if suffix == ".mp4":
        if not mpl_animation.writers.is_available("ffmpeg"):
            raise CommandError(
                f"cannot write {output}: an .mp4 needs ffmpeg on PATH (not found); write a .gif"
            )
        writer: Any = mpl_animation.FFMpegWriter(fps=fps)
    else:
        writer = mpl_animation.PillowWriter(fps=fps)

    fig = plt.figure(figsize=tuple(size))
    ax: Any = fig.add_axes((0.0, 0.03, 1.0, 0.82), projection="3d")
    reach = 2.5 * geometry.a
    top = geometry.l_max + geometry.head_height + 0.1
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_zlim(0.0, top)
    ax.set_box_aspect((2.0 * reach, 2.0 * reach, top), zoom=1.15)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=22.0, azim=-60.0)
    first = poses[0]
    table = Poly3DCollection([first.rim.T], facecolor="0.85", edgecolor="0.4", alpha=0.6)
    ax.add_collection3d(table)
    ax.plot([2.3 * geometry.a, reach], [0.0, 0.0], [0.0, 0.0], color="k", lw=2.0)  # yaw 0, fixed
    (spoke,) = ax.plot(*_segment(np.zeros(3), first.rim[:, 0]), color="0.3", lw=1.5)
    housings = [ax.plot([], [], [], color="0.35", lw=6.0, solid_capstyle="butt")[0] for _ in range(3)]
    rods = [ax.plot([], [], [], color="green", lw=3.0)[0] for _ in range(3)]
    panel = Poly3DCollection([first.corners.T], facecolor="tab:blue", edgecolor="navy", alpha=0.45)
    ax.add_collection3d(panel)
    (driver,) = ax.plot([], [], [], color="tab:red", lw=2.0)
    (head,) = ax.plot([], [], [], "o", color="tab:red", ms=7.0)
    (arrow,) = ax.plot([], [], [], color="navy", lw=2.0)
    text = fig.text(0.02, 0.98, "", va="top", ha="left", family="monospace", fontsize=7.5)

    output.parent.mkdir(parents=True, exist_ok=True)
    with writer.saving(fig, str(output), dpi):
        for row, pose in zip(rows, poses):
            table.set_verts([pose.rim.T])
            spoke.set_data_3d(*_segment(np.zeros(3), pose.rim[:, 0]))
            lengths = (pose.corners[2, 0], pose.corners[2, 1], pose.corners[2, 2])
            for i in range(3):
                x, y = pose.base[0, i], pose.base[1, i]
                housings[i].set_data_3d([x, x], [y, y], [0.0, geometry.l_min])
                rods[i].set_data_3d(
                    [x, pose.corners[0, i]], [y, pose.corners[1, i]], [geometry.l_min, lengths[i]]
                )
                rods[i].set_color(_leg_colour(float(lengths[i]), geometry))
            panel.set_verts([pose.corners.T])
            driver.set_data_3d(*_segment(pose.centre, pose.head))
            head.set_data_3d([pose.head[0]], [pose.head[1]], [pose.head[2]])
            arrow.set_data_3d(*_segment(pose.centre, pose.forward))
            text.set_text(caption(result, int(row), pose))
            writer.grab_frame()
    plt.close(fig)
    return Animation(
        output, len(rows), fps, float(result.time[rows[0]]), float(result.time[rows[-1]]), stride
    )


def _segment(p: np.ndarray, q: np.ndarray) -> tuple[list[float], list[float], list[float]]:
    return [float(p[0]), float(q[0])], [float(p[1]), float(q[1])], [float(p[2]), float(q[2])]
