"""The paper scenario with the third law (issue 13 phase 2) and the flavour line of ``fdsc paper`` (issue 11
item 8): the ``improved_controller`` set in every SSP, DSC / Fuzzy-DSC / observer DSC from the SSP's sets,
errors from the plant's true pose, the README's table, and the measured agreement of the two flavours."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from controller_fmu.observer_dsc import ObserverGains, improved_parameters
from cosim.master import simulate
from cosim.results import SimulationResult
from cosim.ssp import load_ssp
from fdsc_apps.inprocess import COLUMNS, run_in_process
from fdsc_apps.paper import (
    CONTROLLERS,
    compare_flavours,
    run_controllers,
    run_paper,
    summary_table,
    true_pose_errors,
    true_pose_table,
)
from fdsc_apps.scenario import paper_system

README = Path(__file__).resolve().parent.parent / "README.md"
SSPS = ("FuzzyDSCPlatform.ssp", "FuzzyDSCPlatformNative.ssp")


@pytest.fixture(scope="module")
def paper(built) -> dict[str, SimulationResult]:
    return run_controllers(stop_time=10.0, step=1e-3, ssp=built / SSPS[0])


@pytest.mark.parametrize("ssp", SSPS)
def test_improved_controller_is_in_every_ssp_with_the_tuned_gains(built, ssp) -> None:
    system = load_ssp(built / ssp, "improved_controller")
    controller = system.components["controller"].parameters
    for name, value in improved_parameters().items():
        assert controller[name] == value and type(controller[name]) is type(value), name
    assert system.components["plant"].parameters == {"m_h": 900 / 9.8, "x_h": 0.0, "y_h": 0.0}
    assert ObserverGains().observer_bandwidth_l == controller["observer_bandwidth_l"]


def test_each_law_of_the_ssp_equals_the_paper_loop_of_the_fmus(built) -> None:
    for controller in CONTROLLERS:
        ours = simulate(load_ssp(built / SSPS[0], controller.parameter_set), stop_time=0.5)
        loop = simulate(paper_system(built / "fmus", parameters=controller.parameters), stop_time=0.5)
        assert ours.columns == loop.columns
        assert np.array_equal(ours.rows, loop.rows), controller.label


@pytest.mark.slow
def test_observer_dsc_meets_the_targets_from_the_true_pose(paper) -> None:
    """Issue 13: max |e_l| <= 0.6 mm (10x better than Fuzzy-DSC) and max |e_gamma| <= 0.5 mrad, t in [2, 10]."""
    worst = {}
    for label, result in paper.items():
        errors = true_pose_errors(result)
        mask = result.time >= 2.0 - 1e-12
        worst[label] = (
            max(float(np.max(np.abs(errors[c][mask]))) for c in ("l1", "l2", "l3")),
            float(np.max(np.abs(errors["gamma"][mask]))),
        )
    print({k: (f"{1e3 * v[0]:.3f} mm", f"{1e3 * v[1]:.3f} mrad") for k, v in worst.items()})
    assert worst["Obs-DSC"][0] <= 0.6e-3 and worst["Obs-DSC"][1] <= 0.5e-3
    assert worst["Fuzzy-DSC"][0] >= 10 * worst["Obs-DSC"][0]
    assert 5.0e-3 <= worst["Fuzzy-DSC"][0] <= 6.5e-3 and worst["DSC"][0] >= 0.02
    # the true pose agrees with the controller's own error (no sensor noise): same to 1e-9 m
    result = paper["Obs-DSC"]
    assert np.max(np.abs(true_pose_errors(result)["l1"] - result["controller.e_l1"])) <= 1e-9


@pytest.mark.slow
def test_observer_dsc_cosimulation_equals_the_in_process_loop(paper) -> None:
    reference = run_in_process(use_fuzzy=False, control_law=1, stop_time=10.0)
    worst = max(float(np.max(np.abs(paper["Obs-DSC"][c] - reference[c]))) for c in COLUMNS)
    assert worst <= 1e-9


@pytest.mark.slow
def test_the_readme_rows_are_what_fdsc_paper_prints(paper) -> None:
    """The README's table keeps its rows; the new law adds its own below them."""
    text = README.read_text()
    block = text[text.index("tracking errors over t in [2, 10] s") :]
    block = block[: block.index("```")].strip().splitlines()
    printed = summary_table(paper).splitlines()
    assert printed[: len(block)] == block[: len(printed)]
    assert any(line.startswith("Obs-DSC ") for line in printed)
    true_lines = true_pose_table(paper).splitlines()
    row = next(line for line in true_lines if line.startswith("Obs-DSC    l2"))
    assert 0.0 < float(row.split()[2]) <= 0.6  # mm


def test_compare_flavours_counts_the_values_that_differ() -> None:
    rows = np.arange(12.0).reshape(4, 3)
    a = {"x": SimulationResult(["time", "p.a", "p.b"], rows.copy(), {}, {})}
    b = {"x": SimulationResult(["time", "p.a", "p.b"], rows.copy(), {}, {})}
    assert compare_flavours(a, b).startswith(
        "native FMUs: identical to the Python flavour (0 of 12 values differ"
    )
    b["x"].rows[2, 1] += 1e-12
    assert re.match(r"native FMUs: 1 of 12 values differ .*max \|difference\| 1e-12", compare_flavours(a, b))
    c = {"x": SimulationResult(["time", "p.a"], rows[:, :2].copy(), {}, {})}
    assert "other columns or rows" in compare_flavours(a, c)


@pytest.mark.slow
def test_fdsc_paper_measures_that_the_flavours_agree(built, tmp_path) -> None:
    text = run_paper(
        tmp_path / "results",
        stop_time=2.0,
        quiet=True,
        ssp=built / SSPS[0],
        native_ssp=built / SSPS[1],
    )
    line = next(line for line in text.splitlines() if line.startswith("native FMUs:"))
    count = int(re.search(r"of (\d+) values", line).group(1))
    assert line.startswith("native FMUs: identical to the Python flavour (0 of ")
    assert count > 3 * 2001 * 40  # three runs, every recorded column
    for name in (
        "dsc.csv",
        "fuzzy_dsc.csv",
        "observer_dsc.csv",
        "true_pose_errors.png",
        "tracking_errors.png",
    ):
        assert (tmp_path / "results" / name).is_file()
    missing = run_paper(
        tmp_path / "r2", stop_time=0.2, quiet=True, ssp=built / SSPS[0], native_ssp=tmp_path / "x.ssp"
    )
    assert "native FMUs: not compared (" in missing and "x.ssp is missing" in missing


@pytest.mark.slow
def test_robustness_sweep_worst_corner(built, tmp_path) -> None:
    """The worst corner of the grid (1500 N, CoM (-5, +5) cm, masses x1.2, F_dist +200 N) for both laws."""
    from cosim.sweep import run_sweep
    from fdsc_apps.robustness import ROBUSTNESS_METRICS, TARGET_E_L, robustness_sweep

    sweep = robustness_sweep(
        drivers=(1500.0,), centres=((-0.05, 0.05),), scales=(1.2,), disturbances=(200.0,)
    )
    assert len(sweep) == 2 and sweep.runs[0]["plant.m_p"] == pytest.approx(36.0)
    rows = run_sweep(
        sweep,
        ssp=built / SSPS[1],
        stop_time=4.0,
        output=tmp_path / "robustness.csv",
        serial=True,
        progress=False,
        metrics=ROBUSTNESS_METRICS,
    )
    by_law = {("Obs-DSC" if r["controller.control_law"] == 1 else "Fuzzy-DSC"): r for r in rows}
    assert all(r["status"] == "ok" for r in rows)
    assert by_law["Obs-DSC"]["e_l_max"] <= TARGET_E_L < by_law["Fuzzy-DSC"]["e_l_max"]
    assert by_law["Obs-DSC"]["at_limit_fraction"] == 0.0 and by_law["Obs-DSC"]["driver_weight_N"] == 1500.0
    table = ROBUSTNESS_METRICS.summary(rows)
    assert "cases with max |e_l| <= 1 mm" in table and "1/1" in table and "0/1" in table
    assert ROBUSTNESS_METRICS.plot(rows, tmp_path / "r.png").stat().st_size > 10_000
    # resumed from the file, the same table
    again = run_sweep(
        sweep,
        ssp=built / SSPS[1],
        stop_time=4.0,
        output=tmp_path / "robustness.csv",
        serial=True,
        progress=False,
        metrics=ROBUSTNESS_METRICS,
    )
    assert all(r["skipped"] for r in again) and ROBUSTNESS_METRICS.summary(again) == table


def test_fdsc_sweep_takes_one_example(capsys) -> None:
    from fdsc.cli import main as fdsc

    assert fdsc(["sweep", "--example", "--robustness", "--serial"]) == 1
    assert "two different sweeps" in capsys.readouterr().err
