"""build/DrivingSimulatorNative.ssp under OSP libcosim (libcosimpy): it loads with its 66 connections, runs from the
OSP step annotation, and its trajectories (vehicle, cueing, plant) agree with our master's Jacobi coupling
(libcosim's fixed-step algorithm) at the same step, for the default run and for a manoeuvre and cueing set
through libcosim's initial values (libcosimpy cannot pick a named parameter set). The native FMUs stand for
the Python flavour here: tests/test_drive.py shows that both drive the same run bit for bit, and
tests/test_libcosim.py runs pythonfmu FMUs under libcosim; a Python-flavour run here took 2 minutes."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.ssp import load_ssp
from fmu_export.build import build_driving_ssp
from fmu_export.paths import DRIVING_NATIVE_SSP_NAME

libcosimpy = pytest.importorskip("libcosimpy")
from libcosimpy._internal import libcosimc  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

pytestmark = pytest.mark.outside_tool  # OSP libcosim (libcosimpy)

STEP = 1e-3
STOP = 2.5  # the manoeuvres start at 2 s; the predictive cueing sees them 2 s ahead
WATCH = {
    "vehicle": ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z", "f_x_preview_10"),
    "cueing": ("pz_ref", "alpha_ref", "beta_ref", "gamma_ref", "theta_tilt", "phi_tilt"),
    "plant": ("l1", "l2", "l3", "gamma"),
}
COLUMNS = [f"{instance}.{name}" for instance, names in WATCH.items() for name in names]


@pytest.fixture(scope="module", autouse=True)
def quiet() -> None:
    log_output_level(CosimLogLevel.WARNING)


@pytest.fixture(scope="module")
def archive(native_dir, tmp_path_factory) -> Path:
    return build_driving_ssp(tmp_path_factory.mktemp("driving") / DRIVING_NATIVE_SSP_NAME, native_dir)


def last_error() -> str:
    fn = libcosimc().cosim_last_error_message
    fn.restype = ctypes.c_char_p
    return (fn() or b"").decode()


def run_libcosim(path: Path, integers: dict[str, int] | None = None, stop: float = STOP) -> np.ndarray:
    """The WATCH columns after every step (rows for t = h, 2h, ... stop); ``integers``: initial values."""
    execution = CosimExecution.from_ssp_file(str(path))
    assert execution.num_slaves() == 4
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    slaves, refs = {}, {}
    for instance in WATCH:
        slaves[instance] = execution.slave_index_from_instance_name(instance)
        refs[instance] = {v.name.decode(): v.reference for v in execution.slave_variables(slaves[instance])}
    for key, value in (integers or {}).items():
        instance, name = key.split(".")
        assert execution.integer_initial_value(slaves[instance], refs[instance][name], value), last_error()
    n = int(round(stop / STEP))
    rows = np.empty((n, len(COLUMNS)))
    for k in range(n):
        assert execution.step(1), last_error()
        values = []
        for instance, names in WATCH.items():
            values += observer.last_real_values(slaves[instance], [refs[instance][name] for name in names])
        rows[k] = values
    assert execution.status().current_time == n * int(round(STEP * 1e9))
    return rows


def run_master_jacobi(system, stop: float = STOP) -> np.ndarray:
    result = simulate(system, stop_time=stop, step=STEP, coupling="jacobi", record=tuple(COLUMNS))
    return np.column_stack([result[c] for c in COLUMNS])[1:]


def _report(name: str, theirs: np.ndarray, ours: np.ndarray) -> float:
    worst = np.max(np.abs(theirs - ours), axis=0)
    print(f"libcosim vs fdsc run --coupling jacobi, {name}, {STOP} s at {STEP} s:")
    for column, diff in zip(COLUMNS, worst):
        print(f"  {column:<24} max |diff| = {diff:.3g}")
    return float(worst.max())


def test_default_run_agrees_with_master_jacobi(archive) -> None:
    theirs = run_libcosim(archive)
    ours = run_master_jacobi(load_ssp(archive))
    assert _report("iso3888 classical (the FMUs' defaults)", theirs, ours) <= 1e-9
    legs = ours[:, COLUMNS.index("plant.l1")]
    assert np.ptp(legs) > 1e-3  # the platform moved
    assert np.ptp(ours[:, COLUMNS.index("cueing.phi_tilt")]) > 1e-4  # the lane change is being cued


def test_braking_improved_set_through_initial_values_agrees(archive) -> None:
    theirs = run_libcosim(archive, {"vehicle.manoeuvre": 1, "cueing.algorithm": 1})
    ours = run_master_jacobi(load_ssp(archive, parameter_set="braking_improved"))
    assert _report("braking improved", theirs, ours) <= 1e-9
    default = run_master_jacobi(load_ssp(archive))
    pitch = COLUMNS.index("cueing.beta_ref")
    assert np.max(np.abs(default[:, pitch] - ours[:, pitch])) > 1e-3  # the values took effect
