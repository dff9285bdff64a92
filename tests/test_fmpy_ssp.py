"""The built SSP under ``fmpy.ssp`` (reader and ``simulate_ssp``), against our master's ``fmpy-ssp`` mode.

fmpy's runner ignores the SSD's parameter bindings, so it gets an explicit ``parameter_set`` with
"component.variable" names, built from :func:`cosim.ssp.load_ssp` (values typed, see the Boolean pitfall).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd, read_ssv

from cosim.master import simulate
from cosim.ssp import load_ssp
from fmu_export.build import build_ssp

pytestmark = pytest.mark.outside_tool  # fmpy's SSP runner

STEP = 1e-3
STOP = 2.0
LEGS = ("plant.l1", "plant.l2", "plant.l3", "plant.gamma")


@pytest.fixture(scope="module")
def archive(fmu_dir, tmp_path_factory) -> Path:
    return build_ssp(tmp_path_factory.mktemp("ssp") / "FuzzyDSCPlatform.ssp", fmu_dir)


def fmpy_parameter_set(system) -> ParameterSet:
    """Every parameter of a loaded System as an fmpy ParameterSet with "component.variable" names.

    fmpy's runner cannot set String variables ("Unsupported type: String"): they are left out, which is
    right for the sets tested here (their String values are the FMUs' start values)."""
    return ParameterSet(
        name=system.metadata["parameter_set"],
        parameters=[
            Parameter(name=f"{c}.{k}", value=v)
            for c, comp in system.components.items()
            for k, v in comp.parameters.items()
            if not isinstance(v, str) or v != ""
        ],
    )


def legs(result, names=LEGS) -> np.ndarray:
    return np.column_stack([result[n] for n in names])


def test_fmpy_reads_the_archive(archive) -> None:
    ssd = read_ssd(str(archive))  # validates against fmpy's SSP 1.0 schema
    assert ssd.name == ssd.system.name == "FuzzyDSCPlatform"
    assert [c.name for c in ssd.system.elements] == ["reference", "plant", "controller"]
    assert len(ssd.system.connections) == 20
    plant = ssd.system.elements[1]
    assert [p.name for p in plant.parameterBindings[0].parameterValues[0].parameters] == ["m_h", "x_h", "y_h"]
    assert "F_dist" not in [k.name for k in plant.connectors]  # unconnected inputs have no connector


@pytest.mark.parametrize("name", [None, "dsc_only", "improved_controller", "heavy_driver_1500N"])
def test_simulate_ssp_against_the_master_fmpy_ssp_mode(archive, name) -> None:
    system = load_ssp(archive, parameter_set=name)
    theirs = simulate_ssp(
        str(archive), stop_time=STOP, step_size=STEP, parameter_set=fmpy_parameter_set(system)
    )
    ours = simulate(system, stop_time=STOP, step=STEP, coupling="fmpy-ssp", record=LEGS + ("controller.F1",))
    n = int(round(STOP / STEP))
    # fmpy: time += step while time < stop (n + 1 steps here, by rounding); row k = [t_k, outputs after the
    # step taken from t_k]
    assert len(theirs) >= n and theirs["time"][0] == 0.0
    fm, fm_force = legs(theirs)[:n], theirs["controller.F1"][:n]
    ms, ms_force = legs(ours), ours["controller.F1"]
    same_stamp = float(np.max(np.abs(fm - ms[:n])))
    if len(ms) == n + 1:  # the master's rows: row k = outputs at t_k, row 0 the initial values
        ms, ms_force = ms[1:], ms_force[1:]
    worst = float(np.max(np.abs(fm - ms[:n])))
    print(
        f"fmpy.ssp.simulate_ssp vs master fmpy-ssp ({name or 'default'}): max |legs diff| = {worst:.3g} m "
        f"(rows aligned on the step taken), {same_stamp:.3g} m (rows with the same time stamp)"
    )
    assert np.ptp(fm[:, 0]) > 1e-3
    # the master's fmpy-ssp mode reproduces simulate_ssp: inputs start at 0 (fmpy reads no outputs after
    # initialization), each row holds the outputs after the step and is stamped with the step's start time
    assert len(ms) == n
    assert worst <= 1e-9
    assert abs(fm_force[0] - 196.0) > 100.0  # the first step really ran with every input at 0


def test_fmpy_sets_ssv_booleans_wrong(archive) -> None:
    """fmpy's set_value turns a Boolean with ``value != 0.0``: the SSV text 'false' becomes True."""
    raw = read_ssv(str(archive), resource="resources/dsc_only.ssv")
    assert [(p.name, p.value) for p in raw.parameters] == [("use_fuzzy", "false")]
    for p in raw.parameters:  # the set is bound to the controller; fmpy wants "component.variable"
        p.name = f"controller.{p.name}"
    typed = fmpy_parameter_set(load_ssp(archive, parameter_set="dsc_only"))
    default = fmpy_parameter_set(load_ssp(archive))
    runs = {
        key: simulate_ssp(str(archive), stop_time=0.2, step_size=STEP, parameter_set=pset)["controller.F_ff1"]
        for key, pset in (("raw", raw), ("typed", typed), ("default", default))
    }
    np.testing.assert_array_equal(runs["raw"], runs["default"])  # fuzzy feed-forward still on
    assert np.all(runs["typed"] == 0.0) and np.any(runs["default"] != 0.0)
