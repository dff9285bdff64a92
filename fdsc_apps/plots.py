"""Figures in the style of the paper's Figures 4-6: pose tracking and joint tracking errors."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cosim.results import SimulationResult  # noqa: E402

POSE_PANELS = (
    ("pz", "p_z [m]", 1.0),
    ("alpha", "alpha [deg]", 57.29577951308232),
    ("beta", "beta [deg]", 57.29577951308232),
    ("gamma", "gamma [deg]", 57.29577951308232),
)
ERROR_PANELS = (
    ("controller.e_l1", "e_l1 [m]"),
    ("controller.e_l2", "e_l2 [m]"),
    ("controller.e_l3", "e_l3 [m]"),
    ("controller.e_gamma", "e_gamma [rad]"),
)


def _label(result: SimulationResult, fallback: str) -> str:
    return str(result.metadata.get("label") or result.metadata.get("parameter_set") or fallback)


def plot_pose(results: list[SimulationResult], path: Path | str) -> Path:
    """Reference and achieved pose (p_z, alpha, beta, gamma) of one or more runs (paper Fig. 4)."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for ax, (name, ylabel, scale) in zip(axes, POSE_PANELS):
        reference = f"reference.{name}_ref"
        if reference in results[0].columns:
            ax.plot(results[0].time, results[0][reference] * scale, "k--", lw=1.2, label="reference")
        for i, result in enumerate(results):
            if f"plant.{name}" in result.columns:
                ax.plot(
                    result.time, result[f"plant.{name}"] * scale, lw=1.0, label=_label(result, f"run {i + 1}")
                )
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Pose tracking")
    return save_figure(fig, path)


def plot_errors(results: list[SimulationResult], path: Path | str) -> Path:
    """Joint tracking errors e_l1..e_l3 [m] and e_gamma [rad] of one or more runs (paper Figs. 5-6)."""
    return _panels(results, ERROR_PANELS, path, "Tracking errors e1 = q - q_ref", (8, 9))


def plot_columns(results: list[SimulationResult], columns: list[str], path: Path | str) -> Path:
    """Any columns of one or more runs, one panel per column."""
    return _panels(results, [(c, c) for c in columns], path, None, (8, 2.2 * len(columns) + 1))


def _panels(
    results: list[SimulationResult],
    panels: Sequence[tuple[str, str]],
    path: Path | str,
    title: str | None,
    figsize: tuple[float, float],
) -> Path:
    """One panel per (column, y label), every run that has the column on it."""
    fig, axes = plt.subplots(len(panels), 1, figsize=figsize, sharex=True, squeeze=False)
    for ax, (column, ylabel) in zip(axes[:, 0], panels):
        for i, result in enumerate(results):
            if column in result.columns:
                ax.plot(result.time, result[column], lw=1.0, label=_label(result, f"run {i + 1}"))
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def save_figure(
    fig: plt.Figure, path: Path | str, dpi: int = 110, rect: tuple[float, float, float, float] | None = None
) -> Path:
    """Lay ``fig`` out (within ``rect``, figure fractions), write it to ``path`` (its folder made) at ``dpi``
    and close it; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def note(
    ax: plt.Axes,
    text: str,
    xy: tuple[float, float],
    xycoords: tuple[str, str],
    xytext: tuple[float, float],
    color: str,
) -> None:
    """A small label at ``xy`` (in ``xycoords``), shifted by ``xytext`` points: what a reference line marks."""
    ax.annotate(
        text, xy, xycoords=xycoords, xytext=xytext, textcoords="offset points", fontsize=8, color=color
    )
