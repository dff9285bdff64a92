"""The robustness sweep of issue 13 (``fdsc sweep --robustness``): Fuzzy-DSC against observer DSC over
drivers, centre-of-mass offsets, plant masses and inertias against the controller's nominal model, and an
unknown extra force, with errors from the plant's true pose.

:func:`robustness_sweep` lists the runs (every run names its law in full, so the run ids of the two laws
differ); :data:`ROBUSTNESS_METRICS` is the sweep's metrics plug-in: per run the max and RMS of the true-pose
errors over the window, the smoothness and saturation of the forces, and the table and figure of the sweep
(docs/sweep_robustness.png).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controller_fmu.observer_dsc import improved_parameters
from cosim.errors import SweepError
from cosim.results import SimulationResult
from cosim.sweep.spec import Sweep
from plant_fmu.parameters import PlatformParameters

from .paper import sweep_window, true_pose_errors

DRIVERS = (0.0, 500.0, 900.0, 1500.0)
"""Driver weights [N] (plant.m_h = W / g)."""
CENTRES = ((0.0, 0.0), (0.05, 0.05), (0.05, -0.05), (-0.05, 0.05), (-0.05, -0.05))
"""The driver's centre of mass (x_h, y_h) [m]: centred and the four corners of +-5 cm."""
SCALES = (0.8, 1.0, 1.2)
"""Plant masses and inertias over the controller's nominal ones (which stay the FMU defaults)."""
DISTURBANCES = (-200.0, 0.0, 200.0)
"""The unknown constant extra force at the driver's centre of mass, plant.F_dist [N]."""
INERTIA = ("m_p", "m_2", "m_dc", "I_px", "I_py", "I_pz", "I_gamma0")
"""The plant's robot masses and inertias scaled together (the person's are set by the driver)."""
TARGET_E_L = 1e-3
"""Issue 13: max |e_l| <= 1 mm in every case [m]."""

LAWS: dict[str, dict[str, Any]] = {
    "Fuzzy-DSC": {"controller.control_law": 0, "controller.use_fuzzy": True},
    "Obs-DSC": {f"controller.{k}": v for k, v in improved_parameters().items()},
}
"""The two laws as full parameter choices (observer DSC: the ``improved_controller`` set's values)."""

_NOMINAL = PlatformParameters()


def case_parameters(
    driver: float, centre: tuple[float, float], scale: float, f_dist: float
) -> dict[str, Any]:
    """The plant's parameters and F_dist of one case, as {'instance.variable': value}."""
    values: dict[str, Any] = {
        "plant.m_h": driver / _NOMINAL.g,
        "plant.x_h": centre[0],
        "plant.y_h": centre[1],
        "plant.F_dist": f_dist,
    }
    for name in INERTIA:
        values[f"plant.{name}"] = getattr(_NOMINAL, name) * scale
    return values


def robustness_sweep(
    drivers: Sequence[float] = DRIVERS,
    centres: Sequence[tuple[float, float]] = CENTRES,
    scales: Sequence[float] = SCALES,
    disturbances: Sequence[float] = DISTURBANCES,
    laws: Sequence[str] = tuple(LAWS),
) -> Sweep:
    """Every law on every case of the grid (default 4 x 5 x 3 x 3 cases x 2 laws = 360 runs)."""
    runs, origins = [], []
    for law in laws:
        for driver in drivers:
            for centre in centres:
                for scale in scales:
                    for f_dist in disturbances:
                        runs.append({**LAWS[law], **case_parameters(driver, centre, scale, f_dist)})
                        origins.append(
                            f"{law}, driver {driver:g} N, CoM ({100 * centre[0]:+g}, {100 * centre[1]:+g}) cm, "
                            f"masses x{scale:g}, F_dist {f_dist:+g} N"
                        )
    return Sweep(runs, origins)


def law_of(parameters: Mapping[str, Any]) -> str:
    """The label of the law a run's parameters select."""
    if int(parameters.get("controller.control_law", 0) or 0) == 1:
        return "Obs-DSC"
    fuzzy = parameters.get("controller.use_fuzzy", True)
    return "Fuzzy-DSC" if fuzzy in (True, "true", "True", 1) else "DSC"


@dataclass(frozen=True)
class RobustnessMetrics:
    """What a run of the robustness sweep records and computes (a :class:`cosim.sweep.SweepMetrics`)."""

    record: tuple[str, ...] = (
        "reference.pz_ref",
        "reference.alpha_ref",
        "reference.beta_ref",
        "reference.gamma_ref",
        "plant.pz",
        "plant.alpha",
        "plant.beta",
        "plant.gamma",
        "controller.F1",
        "controller.F2",
        "controller.F3",
        "controller.tau_gamma",
    )
    parameter_columns: tuple[str, ...] = ("driver_weight_N", "mass_scale")
    columns: tuple[str, ...] = (
        "e_l_max",
        "e_l_rms",
        "e_gamma_max",
        "force_change_rms",
        "at_limit_fraction",
        "F_peak",
    )

    def derive(self, parameters: Mapping[str, Any]) -> dict[str, Any]:
        """The driver's weight [N] and the scale of the plant's masses (m_p over its nominal); the law is
        read from the parameters themselves (:func:`law_of`), since derived columns hold numbers."""
        m_h = parameters.get("plant.m_h")
        m_p = parameters.get("plant.m_p")
        return {
            "driver_weight_N": None if m_h is None else round(float(m_h) * _NOMINAL.g, 9),
            "mass_scale": None if m_p is None else round(float(m_p) / _NOMINAL.m_p, 9),
        }

    def compute(self, result: SimulationResult, t_from: float, t_to: float) -> dict[str, float]:
        """Max and RMS of the true-pose leg error, max yaw error, RMS per-step change of the piston forces,
        the fraction of steps with a force or the torque at its limit, the peak piston force."""
        errors = true_pose_errors(result)
        t = result.time
        mask = (t >= t_from - 1e-12) & (t <= t_to + 1e-12)
        legs = np.abs(np.column_stack([errors[c] for c in ("l1", "l2", "l3")]))[mask]
        forces = np.column_stack([result[f"controller.F{i}"] for i in (1, 2, 3)])
        torque = result["controller.tau_gamma"]
        in_window = forces[mask]
        at_limit = np.any(np.abs(in_window) >= _NOMINAL.F_max, axis=1) | (
            np.abs(torque[mask]) >= _NOMINAL.tau_max
        )
        return {
            "e_l_max": float(legs.max()),
            "e_l_rms": float(np.sqrt(np.mean(legs**2))),
            "e_gamma_max": float(np.max(np.abs(errors["gamma"][mask]))),
            "force_change_rms": float(np.sqrt(np.mean(np.diff(in_window, axis=0) ** 2))),
            "at_limit_fraction": float(np.mean(at_limit)),
            "F_peak": float(np.max(np.abs(forces))),
        }

    def summary(self, rows: Sequence[Mapping[str, Any]]) -> str | None:
        return robustness_table(rows)

    def plot(self, rows: Sequence[Mapping[str, Any]], path: Path | str) -> Path:
        return plot_robustness(rows, path)


ROBUSTNESS_METRICS = RobustnessMetrics()
"""The metrics plug-in of ``fdsc sweep --robustness``."""

FACTORS = (
    ("driver [N]", "driver weight [N]", lambda r: float(r["driver_weight_N"])),
    ("CoM (x_h, y_h) [cm]", "driver's centre of mass (x_h, y_h) [cm]", lambda r: _centre(r)),
    ("plant masses x", "plant masses and inertias / nominal", lambda r: float(r["mass_scale"])),
    ("F_dist [N]", "unknown extra force F_dist [N]", lambda r: float(r["plant.F_dist"])),
)
"""(table label, axis label, the factor's value in a row) of each factor of the grid."""


def _centre(row: Mapping[str, Any]) -> str:
    return f"({100 * float(row['plant.x_h']):+.0f}, {100 * float(row['plant.y_h']):+.0f})"


def _ok(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The successful rows of a robustness sweep, each with its ``law``."""
    needed = ("driver_weight_N", "mass_scale", "plant.x_h", "plant.y_h", "plant.F_dist", "e_l_max")
    return [
        {**r, "law": law_of(r)}
        for r in rows
        if r.get("status") == "ok" and all(r.get(k) is not None for k in needed)
    ]


def robustness_table(rows: Sequence[Mapping[str, Any]]) -> str | None:
    """Per law: the worst max |e_l| over all cases and per value of each factor [mm], and how many cases
    meet the 1 mm target; None when no row of the robustness sweep succeeded."""
    ok = _ok(rows)
    if not ok:
        return None
    laws = sorted({r["law"] for r in ok}, key=lambda law: list(LAWS).index(law) if law in LAWS else 99)
    width = 14
    header = f"{'worst max |e_l| [mm] at':<30}" + "".join(f"{law:>{width}}" for law in laws)
    lines = ["robustness sweep: errors from the plant's true pose", header, "-" * len(header)]

    def cell(subset: Sequence[Mapping[str, Any]]) -> str:
        return (
            f"{1e3 * max(float(r['e_l_max']) for r in subset):>{width}.3f}" if subset else f"{'-':>{width}}"
        )

    by_law = {law: [r for r in ok if r["law"] == law] for law in laws}
    lines.append(f"{'every case':<30}" + "".join(cell(by_law[law]) for law in laws))
    for label, _, key in FACTORS:
        values = sorted({key(r) for r in ok}, key=lambda v: (isinstance(v, str), v))
        for value in values:
            text = f"{value:g}" if isinstance(value, float) else value
            lines.append(
                f"{label + ' = ' + text:<30}"
                + "".join(cell([r for r in by_law[law] if key(r) == value]) for law in laws)
            )
    met = "".join(
        f"{sum(float(r['e_l_max']) <= TARGET_E_L for r in by_law[law]):>{width - 4}}/{len(by_law[law]):<3}"
        for law in laws
    )
    lines.append(f"{'cases with max |e_l| <= 1 mm':<30}" + met)
    return "\n".join(lines)


def plot_robustness(rows: Sequence[Mapping[str, Any]], path: Path | str) -> Path:
    """Max |e_l| of every case against each factor (2 x 2 panels, log scale): one dot per case, a line
    through the worst case per factor value, per law; the 1 mm target dashed."""
    from .plots import note, plt, save_figure  # matplotlib: only when figures are drawn

    ok = _ok(rows)
    if not ok:
        raise SweepError("no successful run of the robustness sweep to plot")
    styles = {"Fuzzy-DSC": ("tab:blue", "s"), "Obs-DSC": ("tab:green", "o"), "DSC": ("tab:red", "^")}
    laws = [law for law in styles if any(r["law"] == law for r in ok)]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharey=True)
    for ax, (_, label, key) in zip(axes.flat, FACTORS):
        values = sorted({key(r) for r in ok}, key=lambda v: (isinstance(v, str), v))
        positions = {v: i for i, v in enumerate(values)}
        categorical = any(isinstance(v, str) for v in values)
        for offset, law in zip((-0.08, 0.08, 0.0), laws):
            colour, marker = styles[law]
            subset = [r for r in ok if r["law"] == law]
            xs = [positions[key(r)] + offset if categorical else key(r) for r in subset]
            ax.scatter(xs, [1e3 * float(r["e_l_max"]) for r in subset], s=9, color=colour, alpha=0.35, lw=0)
            worst = [max(1e3 * float(r["e_l_max"]) for r in subset if key(r) == v) for v in values]
            line_x = [positions[v] + offset for v in values] if categorical else values
            ax.plot(line_x, worst, marker=marker, color=colour, lw=1.4, label=f"{law}, worst case")
        ax.axhline(1e3 * TARGET_E_L, color="0.35", ls="--", lw=1.0)
        if categorical:
            ax.set_xticks(range(len(values)))
            ax.set_xticklabels(values, fontsize=8)
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("max |e_l| over the legs [mm]")
    note(axes[0, 0], "target 1 mm", (0.02, 1.0), ("axes fraction", "data"), (0, 3), "0.35")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(laws), fontsize=9)
    window, stop = sweep_window(ok)
    span = f", t in [{window:g}, {stop:g}] s" if window is not None and stop is not None else ""
    fig.suptitle(
        f"Robustness: {len(ok)} runs, errors from the plant's true pose{span} "
        "(dots: every case; lines: the worst case at each value)",
        fontsize=10,
    )
    return save_figure(fig, path, rect=(0.0, 0.04, 1.0, 1.0))
