"""The closed loop as one container FMU (fmpy.container_fmu): valid, and the same run as the master's.

fmpy 0.3.32's container steps every component from the inputs of the previous communication point and then
updates the connections one at a time in their declared order (see fmu_export/container.py). Our controller
evaluates its feedthrough outputs when they are read, so with CONNECTIONS in dependency order the container
is the master's Gauss-Seidel scheme, bit for bit; with the controller -> plant connections first it is the
master's Jacobi scheme.
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cosim.master import simulate
from cosim.results import SimulationResult, error_summary
from fdsc_apps.scenario import CONNECTIONS, ERROR_COLUMNS, paper_system
from fmu_export.container import FIXED_STEP, OUTPUTS, PARAMETERS, build_container

pytestmark = pytest.mark.slow  # 3 s runs of the container and the master

STOP = 3.0
LEGS = ERROR_COLUMNS[:3]
JACOBI_ORDER = tuple(sorted(CONNECTIONS, key=lambda c: not c[0].startswith("controller.")))
"""CONNECTIONS with the controller -> plant connections first: the container then lags like Jacobi."""


@pytest.fixture(scope="module")
def container(fmu_dir, tmp_path_factory):
    return build_container(tmp_path_factory.mktemp("container") / "FuzzyDSCPlatformSystem.fmu", fmu_dir)


def run_container(path, use_fuzzy: bool, stop_time: float = STOP) -> np.ndarray:
    return simulate_fmu(
        str(path),
        stop_time=stop_time,
        output_interval=FIXED_STEP,
        start_values={"controller.use_fuzzy": use_fuzzy},
    )


def as_result(rows: np.ndarray) -> SimulationResult:
    names = list(rows.dtype.names)
    return SimulationResult(names, np.column_stack([rows[n] for n in names]))


@pytest.fixture(scope="module")
def runs(fmu_dir, container) -> dict[bool, tuple[np.ndarray, SimulationResult]]:
    """use_fuzzy -> (container run through fmpy.simulate_fmu, master's Gauss-Seidel run), 3 s at 1 ms."""
    return {
        use_fuzzy: (
            run_container(container, use_fuzzy),
            simulate(
                paper_system(fmu_dir, use_fuzzy=use_fuzzy),
                stop_time=STOP,
                step=FIXED_STEP,
                coupling="gauss-seidel",
            ),
        )
        for use_fuzzy in (False, True)
    }


def test_container_validates(container) -> None:
    assert validate_fmu(str(container)) == []
    md = read_model_description(str(container))
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == "container_fmu"
    names = [v.name for v in md.modelVariables]
    assert names == ["time", *PARAMETERS, *OUTPUTS]
    assert [v.valueReference for v in md.modelVariables] == list(range(len(names)))
    assert {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}[
        "controller.use_fuzzy"
    ] == "true"
    with zipfile.ZipFile(container) as archive:
        assert "Container.zip" not in archive.namelist()  # create_container_fmu zips its own archive
        assert "binaries/linux64/container_fmu.so" in archive.namelist()
        for stem in ("MotionReference", "FuzzyDSCController", "Platform4DOF"):
            assert f"resources/{stem}/binaries/linux64/{stem}.so" in archive.namelist()
        config = json.loads(archive.read("resources/container.json"))
    assert config["fixedStepSize"] == FIXED_STEP and config["parallelDoStep"] is False
    assert [c["name"] for c in config["components"]] == ["reference", "plant", "controller"]  # the SSD order
    assert len(config["connections"]) == len(CONNECTIONS)
    assert {c["variableType"] for c in config["connections"]} == {"Float64"}


@pytest.mark.parametrize("use_fuzzy", [False, True], ids=["DSC", "Fuzzy-DSC"])
def test_container_is_the_gauss_seidel_master(runs, use_fuzzy) -> None:
    inside, master = runs[use_fuzzy]
    assert inside["time"].tolist() == master.time.tolist()
    worst = {c: float(np.max(np.abs(inside[c] - master[c]))) for c in OUTPUTS}
    assert max(worst.values()) == 0.0, worst  # bit for bit: the same FMI calls with the same values


def test_container_reproduces_the_paper_qualitatively(runs) -> None:
    dsc, fuzzy = (error_summary(as_result(runs[f][0]), list(ERROR_COLUMNS), 2.0, STOP) for f in (False, True))
    # pure DSC: the paper's "always greater than 0.02", about 0.04 m at most (docs/model.md section 8 table)
    assert all(dsc[c]["min"] >= 0.02 and dsc[c]["max"] <= 0.044 for c in LEGS)
    # Fuzzy-DSC: docs/model.md section 8, 0.0054-0.0062 m per leg over 2-10 s, and at least five times smaller
    assert all(0.004 <= fuzzy[c]["max"] <= 0.0065 for c in LEGS)
    assert max(dsc[c]["max"] for c in LEGS) >= 5.0 * max(fuzzy[c]["max"] for c in LEGS)
    for stats in (dsc, fuzzy):  # yaw about 0.005 rad for both
        assert 0.004 <= stats["controller.e_gamma"]["max"] <= 0.006


def test_connection_order_decides_the_coupling_scheme(fmu_dir, tmp_path, runs) -> None:
    lagging = build_container(tmp_path / "Jacobi.fmu", fmu_dir, connections=JACOBI_ORDER)
    inside = run_container(lagging, True, stop_time=1.0)
    jacobi = simulate(
        paper_system(fmu_dir, use_fuzzy=True), stop_time=1.0, step=FIXED_STEP, coupling="jacobi"
    )
    states = [c for c in OUTPUTS if not c.startswith("controller.")]
    for column in states:  # the same trajectory, bit for bit
        assert np.array_equal(inside[column], jacobi[column]), column
    # the controller's outputs are re-evaluated when the container reads them, after the connections have
    # set its fresh inputs; the master's Jacobi rows hold them before: the errors are one row apart
    for column in ERROR_COLUMNS:
        assert np.array_equal(inside[column][:-1], jacobi[column][1:]), column
    # and the Gauss-Seidel container differs from Jacobi by the one-step delay only
    gauss_seidel = runs[True][0]
    delay = float(np.max(np.abs(gauss_seidel["plant.l1"][: len(jacobi.time)] - jacobi["plant.l1"])))
    assert 1e-6 < delay < 1e-3


def test_container_parameters_reach_the_components(fmu_dir, container) -> None:
    values = {"controller.k2": 80.0, "plant.m_h": 0.0, "plant.x_h": 0.1, "controller.use_fuzzy": False}
    inside = simulate_fmu(str(container), stop_time=0.3, output_interval=FIXED_STEP, start_values=values)
    master = simulate(paper_system(fmu_dir, parameters=values), stop_time=0.3, step=FIXED_STEP)
    default = run_container(container, False, stop_time=0.3)
    for column in OUTPUTS:
        assert np.array_equal(inside[column], master[column]), column
    assert np.max(np.abs(inside["plant.l1"] - default["plant.l1"])) > 1e-6
