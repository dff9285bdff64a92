"""The paper scenario (section 4 of the paper, docs/model.md section 8): DSC, Fuzzy-DSC and observer DSC.

Two parts: the scenario itself (:func:`run_controllers`, :func:`summary_table`, :func:`true_pose_table`,
:func:`compare_flavours`, :func:`run_paper` for ``fdsc paper``), and what a parameter sweep of the paper
loop measures (:data:`SWEEP_METRICS`, :data:`ROBUSTNESS_METRICS`, the sweep's metrics plug-ins): tracking
errors over a time window, peak forces, the driver weight, and the tables and figures of the sweeps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controller_fmu.observer_dsc import improved_parameters
from cosim.errors import FdscError, SweepError
from cosim.master import simulate
from cosim.paths import BUILD_DIR
from cosim.results import SimulationResult, error_summary, format_cell, statistics_line
from cosim.ssp import load_ssp
from cosim.sweep import run_sweep
from fmu_export.paths import DEFAULT_SSP, FMU_DIR, NATIVE_SSP_NAME
from fmu_support.kinematics import inverse_kinematics
from plant_fmu.parameters import PlatformParameters

from .scenario import ERROR_COLUMNS, PAPER_FOLDER, paper_system


@dataclass(frozen=True)
class Controller:
    """One law of the paper scenario: its label, the SSP parameter set that selects it (None: the default
    set) and the same choice as ``instance.variable`` values for the loop without an SSP."""

    label: str
    parameter_set: str | None
    parameters: dict[str, Any] = field(default_factory=dict)
    file_name: str = ""


CONTROLLERS = (
    Controller("DSC", "dsc_only", {"controller.use_fuzzy": False}, "dsc.csv"),
    Controller("Fuzzy-DSC", None, {"controller.use_fuzzy": True}, "fuzzy_dsc.csv"),
    Controller(
        "Obs-DSC",
        "improved_controller",
        {f"controller.{k}": v for k, v in improved_parameters().items()},
        "observer_dsc.csv",
    ),
)
"""DSC and Fuzzy-DSC (the paper's) and observer DSC (``control_law = 1``, docs/model.md section 9)."""
WINDOW = (2.0, 10.0)
"""Time window of the summary statistics [s] (docs/model.md section 8)."""
TRUE_POSE_CHANNELS = ("l1", "l2", "l3", "gamma")


def run_controllers(
    fmu_dir: Path | None = None,
    stop_time: float = 10.0,
    step: float = 1e-3,
    output_dir: Path | None = None,
    quiet: bool = True,
    ssp: Path | str | None = None,
) -> dict[str, SimulationResult]:
    """Run the paper scenario with each of :data:`CONTROLLERS`: from the SSP ``ssp`` (each law by its
    parameter set) or, without one, the paper loop of the FMUs in ``fmu_dir``; CSVs into ``output_dir``."""
    results = {}
    for controller in CONTROLLERS:
        if ssp is not None:
            system = load_ssp(ssp, parameter_set=controller.parameter_set)
        else:
            system = paper_system(fmu_dir or FMU_DIR, parameters=controller.parameters)
        system.metadata.update(
            {"label": controller.label, "parameter_set": controller.parameter_set or "paper_driver_900N"}
        )
        output = None if output_dir is None else Path(output_dir) / controller.file_name
        results[controller.label] = simulate(
            system, stop_time=stop_time, step=step, output=output, progress=False if quiet else None
        )
    return results


def _table(
    title: str,
    rows: Sequence[tuple[str, str, Mapping[str, float]]],
    window: tuple[float, float],
    scale: float = 1.0,
    unit: str = "",
    digits: int = 5,
) -> list[str]:
    header = f"{'controller':<10} {'channel':<8} {'max |e|':>10} {'RMS |e|':>10} {'min |e|':>10}" + unit
    lines = [f"{title} over t in [{window[0]:g}, {window[1]:g}] s", header, "-" * len(header)]
    for label, channel, row in rows:
        values = " ".join(f"{scale * row[k]:>10.{digits}f}" for k in ("max", "rms", "min"))
        lines.append(f"{label:<10} {channel:<8} {values}")
    return lines


def summary_table(results: dict[str, SimulationResult], window: tuple[float, float] = WINDOW) -> str:
    """Per controller: max and RMS |e| per leg [m] and for yaw [rad] over the window, from the controller's
    own error outputs (e1 = measured - reference)."""
    rows = []
    for label, result in results.items():
        stats = error_summary(result, list(ERROR_COLUMNS), *window)
        rows += [(label, column.split(".e_")[1], stats[column]) for column in ERROR_COLUMNS]
    return "\n".join(_table("tracking errors", rows, window))


def true_pose_errors(result: SimulationResult, geometry: PlatformParameters | None = None) -> dict[str, Any]:
    """Errors from the plant's true pose: ``l1..l3`` = IK(plant.pz, alpha, beta) - IK(reference pose) [m],
    ``gamma`` = plant.gamma - reference.gamma_ref [rad] (the plant's gamma is the measured one when sensor
    noise is on: then only the legs are the true pose)."""
    p = geometry or PlatformParameters()

    def legs(pz: Any, alpha: Any, beta: Any) -> np.ndarray:
        return np.array([inverse_kinematics(p.a, p.l0, z, a, b) for z, a, b in zip(pz, alpha, beta)])

    true = legs(result["plant.pz"], result["plant.alpha"], result["plant.beta"])
    ref = legs(result["reference.pz_ref"], result["reference.alpha_ref"], result["reference.beta_ref"])
    errors: dict[str, Any] = {f"l{i + 1}": true[:, i] - ref[:, i] for i in range(3)}
    errors["gamma"] = result["plant.gamma"] - result["reference.gamma_ref"]
    return errors


def _window_stats(time: np.ndarray, values: np.ndarray, window: tuple[float, float]) -> dict[str, float]:
    mask = (time >= window[0] - 1e-12) & (time <= window[1] + 1e-12)
    v = np.abs(values[mask])
    return {"max": float(v.max()), "min": float(v.min()), "rms": float(np.sqrt(np.mean(v**2)))}


def true_pose_table(results: dict[str, SimulationResult], window: tuple[float, float] = WINDOW) -> str:
    """Per controller: max, RMS and min |e| over the window from the plant's true pose
    (:func:`true_pose_errors`) [mm for the legs, mrad for yaw], the figures issue 13 asks for."""
    rows = []
    for label, result in results.items():
        errors = true_pose_errors(result)
        rows += [(label, c, _window_stats(result.time, errors[c], window)) for c in TRUE_POSE_CHANNELS]
    title = (
        "tracking errors from the plant's true pose, IK(pz, alpha, beta) - IK(reference), gamma - gamma_ref,"
    )
    return "\n".join(_table(title, rows, window, 1e3, "  [mm, mrad]", 3))


def compare_flavours(python: dict[str, SimulationResult], native: dict[str, SimulationResult]) -> str:
    """One line: how many recorded values of the native runs differ from the Python runs (measured)."""
    total = differ = 0
    worst = 0.0
    for label, result in python.items():
        other = native[label]
        if other.columns != result.columns or other.rows.shape != result.rows.shape:
            return (
                f"native FMUs: {label} recorded other columns or rows than the Python flavour "
                f"({other.rows.shape} against {result.rows.shape})"
            )
        total += result.rows.size
        unequal = result.rows != other.rows
        differ += int(np.count_nonzero(unequal))
        if unequal.any():
            worst = max(worst, float(np.max(np.abs(result.rows - other.rows))))
    runs = f"{len(python)} runs of the SSPs"
    if differ == 0:
        return f"native FMUs: identical to the Python flavour (0 of {total} values differ; {runs})"
    return f"native FMUs: {differ} of {total} values differ from the Python flavour (max |difference| {worst:.3g}; {runs})"


def plot_true_pose_errors(results: dict[str, SimulationResult], path: Path | str) -> Path:
    """|e| from the plant's true pose, log scale, one panel per channel: the three laws on one figure."""
    from .plots import plt, save_figure

    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    units = {"l1": "m", "l2": "m", "l3": "m", "gamma": "rad"}
    for label, result in results.items():
        errors = true_pose_errors(result)
        for ax, channel in zip(axes, TRUE_POSE_CHANNELS):
            ax.semilogy(result.time, np.maximum(np.abs(errors[channel]), 1e-9), lw=0.9, label=label)
    for ax, channel in zip(axes, TRUE_POSE_CHANNELS):
        ax.set_ylabel(f"|e_{channel}| [{units[channel]}]")
        ax.set_ylim(1e-7, 0.2)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Tracking errors from the plant's true pose (log scale)")
    return save_figure(fig, path)


def run_paper(
    output_dir: Path,
    stop_time: float = 10.0,
    step: float = 1e-3,
    quiet: bool = False,
    ssp: Path | str | None = None,
    native_ssp: Path | str | None = None,
) -> str:
    """Run the three laws (from ``ssp``, default the built SSP, else the FMUs), write CSVs and figures into
    ``output_dir``, run them on ``native_ssp`` too (default the built native SSP) and return the summary
    tables, the flavour comparison and the statistics."""
    from .plots import plot_errors, plot_pose  # matplotlib: only when figures are drawn

    if ssp is None and DEFAULT_SSP.exists():
        ssp = DEFAULT_SSP
    results = run_controllers(stop_time=stop_time, step=step, output_dir=output_dir, quiet=quiet, ssp=ssp)
    ordered = list(results.values())
    pose = plot_pose(ordered, Path(output_dir) / "pose_tracking.png")
    errors = plot_errors(ordered, Path(output_dir) / "tracking_errors.png")
    true_errors = plot_true_pose_errors(results, Path(output_dir) / "true_pose_errors.png")
    window = (min(WINDOW[0], stop_time), stop_time)
    legend = (
        "Obs-DSC: observer DSC (control_law = 1, parameter set improved_controller, docs/model.md section 9)"
    )
    lines = [summary_table(results, window), "", true_pose_table(results, window), legend, ""]
    lines.append(_native_line(results, native_ssp, stop_time, step))
    for label, result in results.items():
        lines.append(f"{label}: {statistics_line(result.statistics)}")
    lines.append(f"figures: {pose}, {errors}, {true_errors}")
    return "\n".join(lines)


def _native_line(
    python: dict[str, SimulationResult], native_ssp: Path | str | None, stop_time: float, step: float
) -> str:
    """The flavour comparison, or why it was not made."""
    path = Path(native_ssp) if native_ssp is not None else BUILD_DIR / NATIVE_SSP_NAME
    if not path.exists():
        return f"native FMUs: not compared ({path} is missing: run 'fdsc build')"
    try:
        native = run_controllers(stop_time=stop_time, step=step, ssp=path)
    except (FdscError, OSError) as exc:
        return f"native FMUs: their run failed: {str(exc).splitlines()[0]}"
    return compare_flavours(python, native)


# ================================================================================ sweeps of the paper loop
EXAMPLE_WEIGHTS = (0.0, 300.0, 600.0, 900.0, 1200.0, 1500.0)
"""Driver weights of the example sweep [N]."""
G = 9.8
"""Gravity used to turn plant.m_h into a weight when plant.g is not swept [m/s^2] (the plant's default)."""
ERROR_CHANNELS = ("e_l1", "e_l2", "e_l3", "e_gamma")
FORCE_CHANNELS = ("F1", "F2", "F3", "tau_gamma")
METRIC_COLUMNS = (
    *(f"{c}_{s}" for c in ERROR_CHANNELS for s in ("max", "rms")),
    *(f"{c}_peak" for c in FORCE_CHANNELS),
    "e_l_max",
)
"""Per run: ``<channel>_max`` / ``<channel>_rms`` of |e| over the window, ``<force>_peak`` = max |force| over
the run, ``e_l_max`` = max of e_l1_max..e_l3_max."""


def example_axes(weights: Sequence[float] = EXAMPLE_WEIGHTS) -> dict[str, list[Any]]:
    """The README's example sweep as grid axes: driver weight (plant.m_h = W / g) x DSC / Fuzzy-DSC."""
    return {"plant.m_h": [w / G for w in weights], "controller.use_fuzzy": [False, True]}


@dataclass(frozen=True)
class PaperSweepMetrics:
    """What a sweep of the paper loop records and computes per run (a :class:`cosim.sweep.SweepMetrics`)."""

    record: tuple[str, ...] = tuple(f"controller.{c}" for c in ERROR_CHANNELS + FORCE_CHANNELS)
    """The only outputs a run records (the metrics need nothing else)."""
    parameter_columns: tuple[str, ...] = ("driver_weight_N",)
    columns: tuple[str, ...] = METRIC_COLUMNS

    def derive(self, parameters: Mapping[str, Any]) -> dict[str, Any]:
        """The driver weight ``m_h * g`` [N] when ``plant.m_h`` is swept (``plant.g`` if swept too)."""
        if "plant.m_h" not in parameters:
            return {"driver_weight_N": None}
        gravity = parameters.get("plant.g", G)
        return {"driver_weight_N": round(float(parameters["plant.m_h"]) * float(gravity), 9)}

    def compute(self, result: SimulationResult, t_from: float, t_to: float) -> dict[str, float]:
        """Max and RMS of |e| over t in [t_from, t_to], peak |force| over the run, max over the legs."""
        stats = error_summary(result, [f"controller.{c}" for c in ERROR_CHANNELS], t_from, t_to)
        out: dict[str, float] = {}
        for channel in ERROR_CHANNELS:
            out[f"{channel}_max"] = stats[f"controller.{channel}"]["max"]
            out[f"{channel}_rms"] = stats[f"controller.{channel}"]["rms"]
        for channel in FORCE_CHANNELS:
            out[f"{channel}_peak"] = float(np.max(np.abs(result[f"controller.{channel}"])))
        out["e_l_max"] = max(out["e_l1_max"], out["e_l2_max"], out["e_l3_max"])
        return out

    def summary(self, rows: Sequence[Mapping[str, Any]]) -> str | None:
        """The weight table when the sweep varied the driver weight and a run succeeded."""
        if any(r.get("driver_weight_N") is not None for r in rows) and any(r["status"] == "ok" for r in rows):
            return weight_table(rows)
        return None

    def plot(self, rows: Sequence[Mapping[str, Any]], path: Path | str) -> Path:
        return plot_sweep(rows, path)


SWEEP_METRICS = PaperSweepMetrics()
"""The metrics plug-in of sweeps of the paper loop (the default of :func:`run_paper_sweep`)."""


def run_paper_sweep(runs: Any, **options: Any) -> list[dict[str, Any]]:
    """:func:`cosim.sweep.run_sweep` of the paper loop: ``ssp=`` if given, else the loop of ``fmu_dir=``
    (:data:`~fdsc_apps.scenario.PAPER_FOLDER`), else build/FuzzyDSCPlatform.ssp when it exists, else the loop
    of build/fmus; with the paper's metrics (:data:`SWEEP_METRICS`) unless ``metrics=`` names others."""
    options.setdefault("metrics", SWEEP_METRICS)
    return run_sweep(runs, default_ssp=DEFAULT_SSP, folder_system=PAPER_FOLDER, **options)


def _label(parameters: Mapping[str, Any]) -> str:
    parts = []
    for name, value in parameters.items():
        if name == "controller.use_fuzzy":
            parts.append("Fuzzy-DSC" if value else "DSC")
        else:
            parts.append(f"{name}={format_cell(value)}")
    return ", ".join(parts) or "all runs"


def _series(rows: Sequence[Mapping[str, Any]], x: str) -> dict[str, list[tuple[float, float]]]:
    """ok rows grouped by their parameters other than x (and plant.m_h when x is the driver weight)."""
    ignore = {x, "plant.m_h"} if x == "driver_weight_N" else {x}
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        if row.get("status") != "ok" or row.get(x) is None or row.get("e_l_max") is None:
            continue
        others = {k: v for k, v in row.items() if "." in k and k not in ignore and v is not None}
        groups.setdefault(_label(dict(sorted(others.items()))), []).append(row)
    return {
        label: sorted((float(r[x]), float(r["e_l_max"])) for r in group) for label, group in groups.items()
    }


def _numeric_parameter(rows: Sequence[Mapping[str, Any]]) -> str | None:
    """The driver weight when the rows have one, else the first numeric parameter."""
    if any(r.get("driver_weight_N") is not None for r in rows):
        return "driver_weight_N"
    for row in rows:
        for key, value in row.items():
            if "." in key and isinstance(value, (int, float)) and not isinstance(value, bool):
                return key
    return None


def sweep_window(rows: Sequence[Mapping[str, Any]]) -> tuple[float | None, float | None]:
    """(window start, stop time) [s] of a sweep's statistics, from the first rows that name them."""
    window = next((r.get("window_start_s") for r in rows if r.get("window_start_s") is not None), None)
    stop = next((r.get("stop_time_s") for r in rows if r.get("stop_time_s") is not None), None)
    return window, stop


def plot_sweep(rows: Sequence[Mapping[str, Any]], path: Path | str, x: str | None = None) -> Path:
    """Max |e_l| (max over the three legs) against driver weight (or ``x``), one line per combination of the
    other parameters (DSC / Fuzzy-DSC for controller.use_fuzzy); log scale."""
    from .plots import note, plt, save_figure  # matplotlib: only when figures are drawn

    x = x or _numeric_parameter(rows)
    if x is None:
        raise SweepError("nothing to plot against: the sweep has no numeric parameter")
    series = _series(rows, x)
    if not series:
        raise SweepError("no successful run to plot")
    window, stop = sweep_window(rows)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    styles = {"DSC": ("tab:red", "o"), "Fuzzy-DSC": ("tab:blue", "s")}
    for label, points in series.items():
        colour, marker = styles.get(label, (None, "^"))
        ax.plot(
            [p[0] for p in points],
            [1e3 * p[1] for p in points],
            marker=marker,
            color=colour,
            lw=1.5,
            label=label,
        )
    ax.set_yscale("log")
    if x == "driver_weight_N":
        ax.axvline(900.0, color="0.5", ls=":", lw=1.0)
        note(ax, "paper's driver, 900 N", (900.0, 0.02), ("data", "axes fraction"), (4, 0), "0.4")
    ax.set_xlabel("driver weight [N]" if x == "driver_weight_N" else x)
    ax.set_ylabel("max |e_l| over the three legs [mm]")
    if window is not None and stop is not None:
        ax.set_title(f"Joint tracking error against driver weight (t in [{window:g}, {stop:g}] s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return save_figure(fig, path, dpi=120)


def weight_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Max |e_l| [m] per driver weight and controller, as a text table (the example's numbers)."""
    series = _series(rows, "driver_weight_N")
    labels = list(series)
    weights = sorted({w for points in series.values() for w, _ in points})
    lookup = {label: dict(points) for label, points in series.items()}
    header = f"{'weight [N]':>10} " + " ".join(f"{label + ' max|e_l| [m]':>24}" for label in labels)
    if labels == ["DSC", "Fuzzy-DSC"]:
        header += f" {'DSC / Fuzzy-DSC':>16}"
    lines = [header, "-" * len(header)]
    for weight in weights:
        values = [lookup[label].get(weight) for label in labels]
        text = f"{weight:>10g} " + " ".join(f"{v:>24.5f}" if v is not None else f"{'-':>24}" for v in values)
        if labels == ["DSC", "Fuzzy-DSC"] and values[0] is not None and values[1] is not None:
            text += f" {values[0] / values[1]:>16.2f}"
        lines.append(text)
    return "\n".join(lines)
