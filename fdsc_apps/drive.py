"""The driving simulator end to end: vehicle -> cueing -> controller -> plant, run, judged and plotted.

The system is defined once, in the SSP source ``ssp/driving/SystemStructure.ssd`` (installed as package data
``fmu_export.ssp_sources/driving``): ``fdsc build`` zips it with the FMUs and its parameter sets into
``build/DrivingSimulator.ssp`` (:func:`fmu_export.build.build_driving_ssp`), and :func:`driving_system` reads its components
and connections for a run from a folder of FMUs. ``fdsc drive`` (:func:`run_drive`) runs one manoeuvre with
one cueing algorithm through that SSP and writes ``drive.csv`` (``instance.variable`` columns, the vehicle's
preview outputs left out), ``metrics.json`` (per head channel: RMSE, normalised correlation, delay, false-cue
fraction of the perceived motion, :mod:`cueing_fmu.metrics`), ``figures.json`` (everything
:func:`cueing_fmu.assessment.assess` computes: end stops, stroke reserve, tilt rate, return to neutral) and
three figures: the cues, the platform pose and the legs against their stroke limits.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import CommandError
from cosim.fmu_info import convert_value, read_fmu_info
from cosim.master import simulate
from cosim.paths import BUILD_DIR, SSD_NAME, require_fmus
from cosim.results import SimulationResult
from cosim.ssp import load_ssp, read_loop
from cosim.system import System
from cueing_fmu.assessment import assess
from cueing_fmu.metrics import perceived_signals
from cueing_fmu.perception import CHANNELS, THRESHOLDS
from fmu_export.flavours import built_system, flavour_of
from fmu_export.paths import DRIVING_SSP_NAME, FMU_DIR, driving_source_dir
from vehicle_fmu.manoeuvres import manoeuvre_end_time
from vehicle_fmu.parameters import ManoeuvreSettings
from vehicle_fmu.table import TableError, load_table

from .choices import CUEINGS, MANOEUVRES

DRIVING_SSP = BUILD_DIR / DRIVING_SSP_NAME
"""The driving simulator's SSP archive, written by ``fdsc build`` beside ``FuzzyDSCPlatform.ssp``."""

TABLE_MANOEUVRE = 3

SETTLE = 10.0
"""The return to neutral is judged this long after the manoeuvre [s] (issue 14)."""
REST_RUN = 3.0
"""Length of the no-motion run that gives the plant's rest pose under the controller [s] (it settles in 1 s)."""
METRIC_KEYS = ("rmse", "npc", "delay_s", "false_cue_fraction")
"""Per channel, what ``metrics.json`` holds."""
POSE_NAMES = ("pz", "alpha", "beta", "gamma")


@functools.lru_cache(maxsize=1)
def driving_loop() -> tuple[tuple[tuple[str, str], ...], tuple[tuple[str, str], ...]]:
    """(components as (instance, FMU file stem), connections as (source, target)) of the driving SSD."""
    return read_loop(driving_source_dir() / SSD_NAME)


def driving_system(fmu_dir: Path | str = FMU_DIR, parameters: Mapping[str, Any] | None = None) -> System:
    """The driving simulator over the FMUs of ``fmu_dir``, connected as in ``ssp/driving``; ``parameters``:
    {'instance.variable': value} (e.g. ``vehicle.manoeuvre``, ``cueing.algorithm``)."""
    components, connections = driving_loop()
    paths = require_fmus(fmu_dir, [stem for _, stem in components])
    system = System("DrivingSimulator")
    for instance, stem in components:
        system.add(instance, paths[stem])
    for source, target in connections:
        system.connect(source, target)
    for key, value in (parameters or {}).items():
        system.set(key, value)
    return system


def parameter_set_name(manoeuvre: str, cueing: str) -> str:
    """The SSP parameter set of a named manoeuvre and cueing algorithm (``sine-steer``, ``improved`` ->
    ``sine_steer_improved``)."""
    return f"{manoeuvre.replace('-', '_')}_{cueing}"


# ---------------------------------------------------------------------------------------------- choices
@dataclass(frozen=True)
class Manoeuvre:
    """A manoeuvre of ``fdsc drive``: its name (or CSV file), FMU parameter values and end time [s]."""

    name: str
    index: int
    end_time: float
    table_file: str | None = None

    def parameters(self) -> dict[str, Any]:
        """The VehicleManoeuvre parameters of this manoeuvre (``vehicle.`` names)."""
        out: dict[str, Any] = {"vehicle.manoeuvre": self.index}
        if self.table_file is not None:
            out["vehicle.table_file"] = self.table_file
        return out


def resolve_manoeuvre(text: str) -> Manoeuvre:
    """``iso3888``, ``braking``, ``sine-steer`` or a CSV file of recorded head signals (checked here, with
    the FMU's own reader: a bad file is reported naming the file and line before anything runs)."""
    if text in MANOEUVRES:
        index = MANOEUVRES[text]
        return Manoeuvre(text, index, manoeuvre_end_time(ManoeuvreSettings(manoeuvre=index)))
    path = Path(text).expanduser()
    if path.suffix.lower() != ".csv" and not path.exists():
        raise CommandError(
            f"unknown manoeuvre {text!r}: expected {', '.join(MANOEUVRES)} or a CSV file of recorded vehicle "
            "signals (time,f_x,f_y,f_z,omega_x,omega_y,omega_z)"
        )
    try:
        table = load_table(str(path))
    except TableError as exc:
        raise CommandError(str(exc)) from None
    settings = ManoeuvreSettings(manoeuvre=TABLE_MANOEUVRE, table_file=str(path.resolve()))
    end = max(settings.start_time, manoeuvre_end_time(settings, table.times[-1]))
    return Manoeuvre(path.name, TABLE_MANOEUVRE, end, str(path.resolve()))


def resolve_cueing(text: str) -> int:
    """The MotionCueing ``algorithm`` of a cueing name."""
    try:
        return CUEINGS[text]
    except KeyError:
        raise CommandError(f"unknown cueing {text!r}: expected {', '.join(CUEINGS)}") from None


def default_stop_time(manoeuvre: Manoeuvre) -> float:
    """The end of the manoeuvre, the settling time and half a second, rounded up to whole seconds [s]."""
    return float(math.ceil(manoeuvre.end_time + SETTLE + 0.5 - 1e-9))


# ---------------------------------------------------------------------------------------------- running
@dataclass
class DriveRun:
    """One ``fdsc drive``: what ran, its result, figures, metrics and the files written."""

    manoeuvre: Manoeuvre
    cueing: str
    result: SimulationResult
    figures: dict[str, Any]
    metrics: dict[str, dict[str, float]]
    files: dict[str, Path] = field(default_factory=dict)


def load_driving(
    ssp: Path | str | None = None, fmu_dir: Path | str | None = None, flavour: str | None = None
) -> System:
    """The system to drive: the SSP given, else ``fmu_dir``'s FMUs, else the built driving simulator of
    ``flavour`` (None: the native one when built, else the Python one; :func:`fmu_export.flavours.built_system`:
    build/DrivingSimulatorNative.ssp or build/fmus-native/, build/DrivingSimulator.ssp or build/fmus/),
    connected as in ssp/driving either way. Its ``metadata['flavour']`` names the flavour of its FMUs, and
    ``metadata['flavour_note']`` why the default flavour was not taken, when it was not."""
    note = None
    if ssp is not None or fmu_dir is not None:
        if flavour is not None:
            raise CommandError("--flavour picks the built SSP: give it without --ssp and --fmu-dir")
        system = load_ssp(ssp) if ssp is not None else driving_system(Path(str(fmu_dir)))
    else:
        built = built_system("driving", flavour, [stem for _, stem in driving_loop()[0]])
        note = built.note
        system = load_ssp(built.ssp) if built.ssp is not None else driving_system(built.fmu_dir)
    system.metadata["flavour"] = flavour_of(system)
    if note:
        system.metadata["flavour_note"] = note
    return system


def parameter_value(system: System, name: str) -> Any:
    """The value ``instance.variable`` takes in a run of ``system``: its set value, else the FMU's start."""
    instance, variable = name.split(".", 1)
    component = system.components[instance]
    info = read_fmu_info(component.fmu, instance).variable(variable, instance)
    value = component.parameters.get(variable, info.start)
    return convert_value(value, info.type, name)


def record_patterns(system: System) -> tuple[str, ...]:
    """Every output except the vehicle's preview (40 columns the cueing reads, nothing to judge)."""
    out = []
    for name, component in system.components.items():
        if name != "vehicle":
            out.append(f"{name}.*")
            continue
        info = read_fmu_info(component.fmu, name)
        out += [f"vehicle.{n}" for n in info.names("output") if "_preview_" not in n]
    return tuple(out)


def rest_pose_of(system: System, step: float) -> dict[str, float]:
    """The plant's pose under the controller with a neutral reference: ``system`` with no motion cueing
    for REST_RUN s (the loop settles in about 1 s), its last row. Same parameters, same FMUs."""
    system.set("cueing.algorithm", CUEINGS["none"])
    result = simulate(
        system,
        stop_time=REST_RUN,
        step=step,
        record=tuple(f"plant.{n}" for n in POSE_NAMES),
        progress=False,
    )
    return {
        "pz_m": float(result["plant.pz"][-1]),
        "alpha_rad": float(result["plant.alpha"][-1]),
        "beta_rad": float(result["plant.beta"][-1]),
        "gamma_rad": float(result["plant.gamma"][-1]),
    }


def _table(result: SimulationResult) -> dict[str, Any]:
    return {name: result.rows[:, i] for i, name in enumerate(result.columns)}


def run_drive(
    manoeuvre: Manoeuvre,
    cueing: str,
    output_dir: Path | str,
    system: System | None = None,
    stop_time: float | None = None,
    step: float = 1e-3,
    overrides: Sequence[tuple[str, Any]] = (),
    progress: bool | None = None,
    plots: bool = True,
) -> DriveRun:
    """Run the driving simulator for ``manoeuvre`` with ``cueing`` and write the results into ``output_dir``.

    ``system`` defaults to :func:`load_driving`; ``overrides`` ('instance.variable', value) go on top of the
    manoeuvre and the cueing. A failed run raises :class:`MasterError` after its rows are in drive.csv.
    """
    algorithm = resolve_cueing(cueing)
    output_dir = Path(output_dir)
    system = system if system is not None else load_driving()
    for key, value in {**manoeuvre.parameters(), "cueing.algorithm": algorithm, **dict(overrides)}.items():
        system.set(key, value)
    stop = default_stop_time(manoeuvre) if stop_time is None else float(stop_time)
    system.metadata["drive"] = {
        "manoeuvre": manoeuvre.name,
        "cueing": cueing,
        "parameter_set": parameter_set_name(manoeuvre.name, cueing) if manoeuvre.index != 3 else None,
    }
    csv = output_dir / "drive.csv"
    result = simulate(
        system, stop_time=stop, step=step, record=record_patterns(system), output=csv, progress=progress
    )
    table = _table(result)
    if algorithm == CUEINGS["none"]:
        rest = _end_pose(table)  # no motion: the run is its own rest
    else:
        rest = rest_pose_of(system, step)
        system.set("cueing.algorithm", algorithm)
    l_min = parameter_value(system, "plant.l_min")
    l_max = parameter_value(system, "plant.l_max")
    head = (0.0, 0.0, parameter_value(system, "cueing.head_height"))
    a = parameter_value(system, "plant.a")
    figures = assess(table, l_min=l_min, l_max=l_max, settle=SETTLE, head=head, a=a, rest=rest)
    figures["rest_pose"] = rest
    figures["stroke"] = {"l_min_m": l_min, "l_max_m": l_max}
    figures["run"] = {**system.metadata["drive"], "stop_time_s": stop, "step_s": step}
    metrics = {ch: {key: figures["metrics"][ch][key] for key in METRIC_KEYS} for ch in CHANNELS}
    run = DriveRun(manoeuvre, cueing, result, figures, metrics, {"results": csv})
    run.files["metrics"] = _write_json(output_dir / "metrics.json", metrics)
    run.files["figures"] = _write_json(output_dir / "figures.json", figures)
    if plots:
        run.files.update(
            plot_drive(table, figures, output_dir, head, a, f"{manoeuvre.name}, {cueing} cueing")
        )
    return run


def _end_pose(table: Mapping[str, Any]) -> dict[str, float]:
    return {f"{n}_{'m' if n == 'pz' else 'rad'}": float(table[f"plant.{n}"][-1]) for n in POSE_NAMES}


def _write_json(path: Path, data: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, allow_nan=True) + "\n")
    return path


def summary(run: DriveRun) -> str:
    """The figures of a drive as a few lines of text."""
    f = run.figures
    lines = [
        f"{run.manoeuvre.name}, {run.cueing} cueing: {f['end_stop_hits']} end-stop hits, smallest stroke "
        f"reserve {100.0 * f['stroke_reserve']:.1f} %, largest tilt rate "
        f"{math.degrees(f['tilt_rate_max_rad_s']):.3f} deg/s",
    ]
    offset = f["plant_offset_from_rest"]
    after = f["neutral_check_s"] - f["manoeuvre_end_s"]
    angle = max(offset["alpha_rad"], offset["beta_rad"], offset["gamma_rad"])
    when = (
        f"{after:g} s after the manoeuvre (t = {f['neutral_check_s']:g} s)"
        if f["settled_within_run"]
        else f"at the end of the run (t = {f['neutral_check_s']:g} s, before the manoeuvre's end + {SETTLE:g} s)"
    )
    lines.append(
        f"{when}: plant |p_z - rest| {1000.0 * offset['pz_m']:.3f} mm, max |angle - rest| "
        f"{math.degrees(angle):.4f} deg"
    )
    lines.append("perceived  rmse     no motion  npc     delay [s]  false cues")
    for channel in CHANNELS:
        m = f["metrics"][channel]
        lines.append(
            f"{channel:<9}  {m['rmse']:<7.4f}  {m['rmse_no_motion']:<9.4f}  {m['npc']:<6.3f}  "
            f"{m['delay_s']:<9.2f}  {m['false_cue_fraction']:.3f}"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- figures
_CHANNEL_AXES = (
    ("f_x [m/s2]", 1.0),
    ("f_y [m/s2]", 1.0),
    ("f_z - g [m/s2]", 1.0),
    ("omega_x [deg/s]", 180.0 / math.pi),
    ("omega_y [deg/s]", 180.0 / math.pi),
    ("omega_z [deg/s]", 180.0 / math.pi),
)


def plot_drive(
    table: Mapping[str, Any],
    figures: Mapping[str, Any],
    output_dir: Path,
    head: tuple[float, float, float],
    a: float,
    title: str,
) -> dict[str, Path]:
    """cues.png (vehicle and simulator, raw and perceived), pose.png, legs.png; returns their paths."""
    from .plots import plt, save_figure  # matplotlib: only when figures are drawn

    output_dir.mkdir(parents=True, exist_ok=True)
    window = (max(figures["manoeuvre_start_s"] - 0.5, 0.0), float(table["time"][-1]))  # as the metrics
    t, vehicle, simulator, seen_vehicle, seen_simulator = perceived_signals(table, 10, head, a, window=window)
    g = 9.81
    fig, axes = plt.subplots(6, 1, figsize=(8, 11), sharex=True)
    for i, (ax, (label, scale)) in enumerate(zip(axes, _CHANNEL_AXES)):
        shift = g if i == 2 else 0.0
        band = THRESHOLDS[i] * scale
        ax.axhspan(-band, band, color="0.92", lw=0, label="perception threshold")
        ax.plot(t, [(v - shift) * scale for v in vehicle[i]], color="0.6", lw=0.8, label="vehicle")
        ax.plot(
            t, [(v - shift) * scale for v in simulator[i]], color="C1", lw=0.6, alpha=0.6, label="simulator"
        )
        ax.plot(t, [v * scale for v in seen_vehicle[i]], "k", lw=1.2, label="vehicle, perceived")
        ax.plot(t, [v * scale for v in seen_simulator[i]], "C0", lw=1.2, label="simulator, perceived")
        m = figures["metrics"][CHANNELS[i]]
        ax.set_title(
            f"rmse {m['rmse'] * scale:.3g}, npc {m['npc']:.2f}, delay {m['delay_s']:.2f} s, "
            f"false cues {100.0 * m['false_cue_fraction']:.0f} %",
            fontsize=8,
            loc="right",
        )
        _at_least(ax, 2.0 * band)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=7, ncol=5)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Cues at the driver's head: {title}")
    out = {"cues_plot": save_figure(fig, output_dir / "cues.png", dpi=100)}

    time = table["time"]
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    deg = 180.0 / math.pi
    panels: tuple[tuple[str, str, float, str | None], ...] = (
        ("pz", "p_z [mm]", 1000.0, None),
        ("alpha", "roll [deg]", deg, "phi_tilt"),
        ("beta", "pitch [deg]", deg, "theta_tilt"),
        ("gamma", "yaw [deg]", deg, None),
    )
    for ax, (name, label, scale, tilt) in zip(axes, panels):
        ax.plot(time, table[f"cueing.{name}_ref"] * scale, "k--", lw=1.0, label="reference")
        ax.plot(time, table[f"plant.{name}"] * scale, "C0", lw=1.0, label="plant")
        if tilt is not None:
            ax.plot(time, table[f"cueing.{tilt}"] * scale, "C2:", lw=1.0, label=f"tilt part ({tilt})")
        _at_least(ax, 2.0 if name == "pz" else 0.2)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Platform pose: {title}")
    out["pose_plot"] = save_figure(fig, output_dir / "pose.png", dpi=100)

    stroke = figures["stroke"]
    l_min, l_max = stroke["l_min_m"], stroke["l_max_m"]
    reserve = 0.1 * (l_max - l_min)
    fig, ax = plt.subplots(figsize=(8, 4))
    for i in (1, 2, 3):
        ax.plot(time, table[f"plant.l{i}"], lw=1.0, label=f"l{i}")
    for level, style in ((l_min, "k-"), (l_max, "k-"), (l_min + reserve, "r--"), (l_max - reserve, "r--")):
        ax.axhline(level, color=style[0], ls=style[1:], lw=0.8)
    ax.set_ylim(l_min - 0.05 * (l_max - l_min), l_max + 0.05 * (l_max - l_min))
    ax.set_ylabel("leg length [m]")
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(
        f"Legs against the stroke (black) and the 10 % reserve (red): smallest reserve "
        f"{100.0 * figures['stroke_reserve']:.1f} %, {figures['end_stop_hits']} end-stop hits",
        fontsize=9,
    )
    out["legs_plot"] = save_figure(fig, output_dir / "legs.png", dpi=100)
    return out


def _at_least(ax: Any, span: float) -> None:
    """Widen the y axis to at least ``span`` around its centre (a flat channel shows as flat, not as noise)."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        middle = 0.5 * (lo + hi) if abs(0.5 * (lo + hi)) > span else 0.0
        ax.set_ylim(middle - 0.5 * span, middle + 0.5 * span)


__all__ = [
    "CUEINGS",
    "DRIVING_SSP",
    "DRIVING_SSP_NAME",
    "MANOEUVRES",
    "DriveRun",
    "Manoeuvre",
    "default_stop_time",
    "driving_system",
    "load_driving",
    "parameter_set_name",
    "resolve_manoeuvre",
    "run_drive",
    "summary",
]
