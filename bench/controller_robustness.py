"""Observer DSC (control_law = 1) against the paper's Fuzzy-DSC: accuracy, robustness, noise, smoothness.

Every figure comes from co-simulations of the three FMUs (built from this checkout into a temporary folder
with fmu_export.build.build_fmus, run by cosim.master, 10 s, 1 ms, Gauss-Seidel) and is computed from the
plant's TRUE pose: leg errors are IK(plant.pz, plant.alpha, plant.beta) - IK(reference pose), the yaw error
plant.gamma - gamma_ref (noise-free runs only: with sensor noise plant.gamma is the measured angle), over
t in [2, 10] s. Targets (issue 13):

* paper scenario (900 N driver): max |e_l| <= 0.6 mm (10x better than Fuzzy-DSC), max |e_gamma| <= 0.5 mrad;
* robustness grid, every case max |e_l| <= 1 mm: drivers 0, 900, 1500 N x centre of mass (0, 0) and
  (+-5, +-5) cm x plant masses and inertias 0.8, 1.2 of the controller's nominal model x F_dist -200, 0,
  200 N (90 cases; --quick: the 15 one-at-a-time extremes and 4 corners);
* sensor noise 1e-5 m, 1e-5 rad, 1e-3 m/s, 1e-3 rad/s: max |e_l| <= 2 mm (paper scenario and the worst
  robustness corners, three seeds);
* smoothness: RMS of the per-step change of the piston forces <= 2x Fuzzy-DSC's (without and with noise),
  forces or torque at their limit in <= 1 % of the steps (every case).

Run: ``.venv/bin/python bench/controller_robustness.py [--quick]``.
"""

from __future__ import annotations

import itertools
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from _common import emit, finish, line, parse_args

from fdsc_apps.robustness import ROBUSTNESS_METRICS

WINDOW = (2.0, 10.0)
STOP_TIME = 10.0
STEP = 1e-3
NOISE = {"plant.noise_l": 1e-5, "plant.noise_gamma": 1e-5, "plant.noise_dl": 1e-3, "plant.noise_dgamma": 1e-3}
DRIVERS = (0.0, 900.0, 1500.0)  # driver's weight [N]
CENTRES = ((0.0, 0.0), (0.05, 0.05), (0.05, -0.05), (-0.05, 0.05), (-0.05, -0.05))  # (x_h, y_h) [m]
SCALES = (0.8, 1.2)  # plant masses and inertias / the controller's nominal values
DISTURBANCES = (-200.0, 0.0, 200.0)  # F_dist [N]
RECORD = (*ROBUSTNESS_METRICS.record, "controller.d_hat*")
"""What the robustness sweep records, and the observer's disturbance estimates."""


def case_overrides(driver: float, centre: tuple[float, float], scale: float, f_dist: float) -> dict[str, Any]:
    """Plant parameters (and the F_dist input) of one robustness case, as {'instance.variable': value}: the
    robustness sweep's (fdsc_apps.robustness.case_parameters)."""
    from fdsc_apps.robustness import case_parameters

    return case_parameters(driver, centre, scale, f_dist)


def case_name(driver: float, centre: tuple[float, float], scale: float, f_dist: float) -> str:
    return (
        f"driver {driver:g} N, CoM ({100 * centre[0]:+g}, {100 * centre[1]:+g}) cm, "
        f"masses x{scale:g}, F_dist {f_dist:+g} N"
    )


def metrics(result: Any) -> dict[str, float]:
    """Errors from the true pose, smoothness and saturation over the window of one run."""
    from fmu_support.kinematics import inverse_kinematics
    from plant_fmu.parameters import PlatformParameters

    p = PlatformParameters()
    t = result.time
    mask = (t >= WINDOW[0] - 1e-12) & (t <= WINDOW[1] + 1e-12)
    legs_true = np.array(
        [
            inverse_kinematics(p.a, p.l0, pz, alpha, beta)
            for pz, alpha, beta in zip(result["plant.pz"], result["plant.alpha"], result["plant.beta"])
        ]
    )
    legs_ref = np.array(
        [
            inverse_kinematics(p.a, p.l0, pz, alpha, beta)
            for pz, alpha, beta in zip(
                result["reference.pz_ref"], result["reference.alpha_ref"], result["reference.beta_ref"]
            )
        ]
    )
    e_l = np.abs(legs_true - legs_ref)[mask]
    e_gamma = np.abs(result["plant.gamma"] - result["reference.gamma_ref"])[mask]
    forces = np.column_stack([result[f"controller.F{i}"] for i in (1, 2, 3)])[mask]
    torque = result["controller.tau_gamma"][mask]
    change = np.diff(forces, axis=0)
    at_limit = np.any(np.abs(forces) >= p.F_max, axis=1) | (np.abs(torque) >= p.tau_max)
    return {
        "e_l": float(e_l.max()),
        "e_gamma": float(e_gamma.max()),
        "force_change_rms": float(np.sqrt(np.mean(change**2))),
        "at_limit": float(np.mean(at_limit)),
        "d_hat": float(
            np.mean(
                result["controller.d_hat1"][mask]
                + result["controller.d_hat2"][mask]
                + result["controller.d_hat3"][mask]
            )
        ),
    }


class Runner:
    """One reused co-simulation of the paper system; each run overrides parameters on top of the defaults."""

    def __init__(self, fmu_dir: Path) -> None:
        from cosim.master import CoSimulation, RunOptions
        from fdsc_apps.scenario import paper_system

        system = paper_system(fmu_dir, use_fuzzy=True)
        options = RunOptions(stop_time=STOP_TIME, step=STEP, record=RECORD, progress=False)
        self.simulation = CoSimulation(system, options, reuse=True)
        self.runs = 0

    def run(self, law: dict[str, Any], overrides: dict[str, Any] | None = None) -> dict[str, float]:
        self.runs += 1
        result = self.simulation.run({**law, **(overrides or {})})
        return metrics(result)

    def close(self) -> None:
        self.simulation.close()


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(argv, __doc__.splitlines()[0])
    from controller_fmu.observer_dsc import improved_parameters
    from fmu_export.build import build_fmus

    observer = {f"controller.{k}": v for k, v in improved_parameters().items()}
    fuzzy = {"controller.use_fuzzy": True, "controller.control_law": 0}
    lines: list[str] = []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fdsc_robustness_") as folder:
        build_fmus(Path(folder))
        runner = Runner(Path(folder))
        try:
            _measure(runner, observer, fuzzy, args.quick, lines)
        finally:
            runner.close()
    emit(
        lines,
        line(f"robustness.runs ({runner.runs} co-simulations of 10 s)", time.perf_counter() - started, "s"),
    )
    return finish(lines, args)


def _measure(runner: Runner, observer: dict, fuzzy: dict, quick: bool, lines: list[str]) -> None:
    window = f"t in [{WINDOW[0]:g}, {WINDOW[1]:g}] s, true pose"
    law = "observer-DSC"
    # ------------------------------------------------------------------ paper scenario
    paper_fuzzy = runner.run(fuzzy)
    paper = runner.run(observer)
    emit(lines, line(f"robustness.paper Fuzzy-DSC max |e_l| ({window})", paper_fuzzy["e_l"], "m"))
    emit(lines, line(f"robustness.paper Fuzzy-DSC max |e_gamma| ({window})", paper_fuzzy["e_gamma"], "rad"))
    emit(lines, line(f"robustness.paper {law} max |e_l| ({window})", paper["e_l"], "m", "<= 0.0006"))
    emit(
        lines, line(f"robustness.paper {law} max |e_gamma| ({window})", paper["e_gamma"], "rad", "<= 0.0005")
    )
    emit(
        lines,
        line(
            f"robustness.paper Fuzzy-DSC / {law} max |e_l|", paper_fuzzy["e_l"] / paper["e_l"], "x", ">= 10"
        ),
    )
    emit(
        lines,
        line(
            f"robustness.paper {law} mean load estimate d_hat1 + d_hat2 + d_hat3 (driver 900 N)",
            paper["d_hat"],
            "N",
        ),
    )
    # ------------------------------------------------------------------ robustness grid
    if quick:
        cases = [(d, (0.0, 0.0), 1.0, 0.0) for d in DRIVERS]
        cases += [(900.0, c, 1.0, 0.0) for c in CENTRES[1:]]
        cases += [(900.0, (0.0, 0.0), s, 0.0) for s in SCALES]
        cases += [(900.0, (0.0, 0.0), 1.0, f) for f in DISTURBANCES if f]
        cases += [(d, c, s, 200.0) for d, c, s in ((1500.0, (-0.05, 0.05), 1.2), (0.0, (0.05, -0.05), 0.8))]
        cases += [(d, c, s, -200.0) for d, c, s in ((1500.0, (0.05, 0.05), 0.8), (0.0, (-0.05, -0.05), 1.2))]
    else:
        cases = list(itertools.product(DRIVERS, CENTRES, SCALES, DISTURBANCES))
    results = []
    for case in cases:
        results.append((case, runner.run(observer, case_overrides(*case))))
    worst_case, worst = max(results, key=lambda r: r[1]["e_l"])
    emit(
        lines,
        line(
            f"robustness.grid {law} worst max |e_l| over {len(results)} cases ({case_name(*worst_case)})",
            worst["e_l"],
            "m",
            "<= 0.001",
        ),
    )
    for label, index, values, text in (
        ("driver", 0, DRIVERS, lambda v: f"{v:g} N"),
        ("CoM", 1, CENTRES, lambda v: f"({100 * v[0]:+g}, {100 * v[1]:+g}) cm"),
        ("plant masses", 2, SCALES, lambda v: f"x{v:g}"),
        ("F_dist", 3, DISTURBANCES, lambda v: f"{v:+g} N"),
    ):
        for value in values:
            subset = [m["e_l"] for c, m in results if c[index] == value]
            if subset:
                emit(
                    lines,
                    line(
                        f"robustness.grid {law} worst max |e_l| at {label} {text(value)} ({len(subset)} cases)",
                        max(subset),
                        "m",
                    ),
                )
    emit(
        lines,
        line(
            f"robustness.grid {law} worst max |e_gamma|",
            max(m["e_gamma"] for _, m in results),
            "rad",
            "<= 0.0005",
        ),
    )
    emit(
        lines,
        line(
            f"robustness.grid {law} worst fraction of steps at a force limit",
            max(m["at_limit"] for _, m in results),
            "",
            "<= 0.01",
        ),
    )
    # ------------------------------------------------------------------ sensor noise
    seeds = (1,) if quick else (1, 2, 3)
    noisy_fuzzy = runner.run(fuzzy, {**NOISE, "plant.noise_seed": 1})
    noisy = []
    corners = [(900.0, (0.0, 0.0), 1.0, 0.0), worst_case]
    if not quick:
        corners.append((1500.0, (-0.05, -0.05), 0.8, -200.0))
    for seed in seeds:
        for case in corners:
            overrides = {**case_overrides(*case), **NOISE, "plant.noise_seed": seed}
            noisy.append((case, seed, runner.run(observer, overrides)))
    paper_noisy = next(m for c, s, m in noisy if c == corners[0] and s == 1)
    emit(
        lines, line("robustness.noise Fuzzy-DSC max |e_l| (paper scenario, seed 1)", noisy_fuzzy["e_l"], "m")
    )
    emit(
        lines,
        line(
            f"robustness.noise {law} max |e_l| (paper scenario, seed 1)", paper_noisy["e_l"], "m", "<= 0.002"
        ),
    )
    worst_noisy = max(noisy, key=lambda r: r[2]["e_l"])
    emit(
        lines,
        line(
            f"robustness.noise {law} worst max |e_l| over {len(noisy)} runs ({case_name(*worst_noisy[0])}, "
            f"seed {worst_noisy[1]})",
            worst_noisy[2]["e_l"],
            "m",
            "<= 0.002",
        ),
    )
    # ------------------------------------------------------------------ smoothness
    emit(
        lines,
        line(
            "robustness.smoothness Fuzzy-DSC RMS per-step force change (paper)",
            paper_fuzzy["force_change_rms"],
            "N",
        ),
    )
    emit(
        lines,
        line(
            f"robustness.smoothness {law} RMS per-step force change (paper)", paper["force_change_rms"], "N"
        ),
    )
    emit(
        lines,
        line(
            f"robustness.smoothness {law} / Fuzzy-DSC RMS per-step force change (paper)",
            paper["force_change_rms"] / paper_fuzzy["force_change_rms"],
            "x",
            "<= 2",
        ),
    )
    emit(
        lines,
        line(
            f"robustness.smoothness {law} / Fuzzy-DSC RMS per-step force change (paper, with noise)",
            paper_noisy["force_change_rms"] / noisy_fuzzy["force_change_rms"],
            "x",
            "<= 2",
        ),
    )
    emit(
        lines,
        line(
            f"robustness.smoothness {law} fraction of steps at a force limit (paper)",
            paper["at_limit"],
            "",
            "<= 0.01",
        ),
    )
    emit(
        lines,
        line(
            f"robustness.smoothness {law} worst fraction of steps at a force limit (with noise)",
            max(m["at_limit"] for _, _, m in noisy),
            "",
            "<= 0.01",
        ),
    )


if __name__ == "__main__":
    main()
