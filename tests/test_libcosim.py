"""The built SSP under OSP libcosim (libcosimpy): it loads and runs, its default parameter binding is applied,
and its trajectories agree with our master's Jacobi coupling at the same step."""

from __future__ import annotations

import ctypes
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.ssp import load_ssp
from fmu_export.build import build_ssp

libcosimpy = pytest.importorskip("libcosimpy")
from libcosimpy._internal import libcosimc  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

pytestmark = pytest.mark.outside_tool  # OSP libcosim (libcosimpy)

STEP = 1e-3
STOP = 2.0
LEGS = ("l1", "l2", "l3", "gamma")


@pytest.fixture(scope="module", autouse=True)
def quiet() -> None:
    log_output_level(CosimLogLevel.WARNING)


@pytest.fixture(scope="module")
def archive(fmu_dir, tmp_path_factory) -> Path:
    return build_ssp(tmp_path_factory.mktemp("ssp") / "FuzzyDSCPlatform.ssp", fmu_dir)


@pytest.fixture
def unpacked(archive, tmp_path) -> Path:
    dest = tmp_path / "unpacked"
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(dest)
    return dest


def last_error() -> str:
    fn = libcosimc().cosim_last_error_message
    fn.restype = ctypes.c_char_p
    return (fn() or b"").decode()


def run_libcosim(path: Path, stop: float = STOP) -> tuple[np.ndarray, dict[str, float]]:
    """Plant legs after every step (rows for t = h, 2h, ... stop) and the plant's m_h, x_h after the run."""
    execution = CosimExecution.from_ssp_file(str(path))
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    legs = [refs[n] for n in LEGS]
    n = int(round(stop / STEP))
    rows = np.empty((n, len(LEGS)))
    for k in range(n):
        assert execution.step(1), last_error()
        rows[k] = observer.last_real_values(plant, legs)
    assert execution.status().current_time == n * int(round(STEP * 1e9))
    params = dict(zip(("m_h", "x_h"), observer.last_real_values(plant, [refs["m_h"], refs["x_h"]])))
    return rows, params


def run_master_jacobi(system, stop: float = STOP) -> np.ndarray:
    result = simulate(
        system, stop_time=stop, step=STEP, coupling="jacobi", record=tuple(f"plant.{n}" for n in LEGS)
    )
    return np.column_stack([result[f"plant.{n}"] for n in LEGS])[1:]


def test_default_set_agrees_with_master_jacobi(archive) -> None:
    legs, params = run_libcosim(archive)
    assert params == {"m_h": 900 / 9.8, "x_h": 0.0}
    ours = run_master_jacobi(load_ssp(archive))
    worst = float(np.max(np.abs(legs - ours)))
    print(f"libcosim vs master jacobi, Fuzzy-DSC, {STOP} s at {STEP} s: max |legs diff| = {worst:.3g}")
    assert worst <= 1e-9
    assert np.ptp(legs[:, 0]) > 1e-3  # the platform moved


def test_simulate_until_the_default_stop_time(archive) -> None:
    system = load_ssp(archive)
    experiment = system.metadata["default_experiment"]
    execution = CosimExecution.from_ssp_file(str(archive))  # step from the OSP FixedStepAlgorithm annotation
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    stop_ns = int(round(experiment["stop"] * 1e9))
    assert execution.simulate_until(stop_ns), last_error()
    assert execution.status().current_time == stop_ns
    final = np.array(observer.last_real_values(plant, [refs[n] for n in LEGS]))
    ours = run_master_jacobi(system, stop=experiment["stop"])
    worst = float(np.max(np.abs(final - ours[-1])))
    print(f"libcosim vs master jacobi at t = {experiment['stop']} s: max |legs diff| = {worst:.3g}")
    assert worst <= 1e-9


def only_binding(ssd: Path, component: str, source: str) -> None:
    """Bind ``source`` as the one parameter binding of ``component``: libcosimpy cannot pick a named set (it
    applies the first binding of each component), so a set is selected for it by editing the SSD."""
    text = ssd.read_text()
    start = text.index(f'<ssd:Component name="{component}"')
    begin = text.index("<ssd:ParameterBindings>", start)
    end = text.index("</ssd:ParameterBindings>", begin) + len("</ssd:ParameterBindings>")
    ssd.write_text(
        text[:begin]
        + f'<ssd:ParameterBindings><ssd:ParameterBinding source="{source}"/></ssd:ParameterBindings>'
        + text[end:]
    )


def test_dsc_only_agrees_with_master_jacobi(archive, unpacked) -> None:
    only_binding(unpacked / "SystemStructure.ssd", "controller", "resources/dsc_only.ssv")
    variant = load_ssp(unpacked)
    assert variant.components["controller"].parameters == {"use_fuzzy": False}
    legs, _ = run_libcosim(unpacked)
    ours = run_master_jacobi(load_ssp(archive, parameter_set="dsc_only"))
    worst = float(np.max(np.abs(legs - ours)))
    print(f"libcosim vs master jacobi, DSC only: max |legs diff| = {worst:.3g}")
    assert worst <= 1e-9
    fuzzy = run_master_jacobi(load_ssp(archive))
    assert np.max(np.abs(fuzzy - ours)) > 1e-6  # the set took effect


def test_libcosim_applies_only_component_relative_names(unpacked, capfd) -> None:
    """Why the sets are bound to their components with bare names: libcosim ignores ``prefix`` and
    system-level bindings, so a set written with "plant.m_h" names leaves m_h at the FMU's start value (with
    a warning)."""
    system_level = unpacked / "resources" / "empty_platform_system.ssv"
    system_level.write_text(
        (unpacked / "resources" / "empty_platform.ssv").read_text().replace('"m_h"', '"plant.m_h"')
    )
    ssd = unpacked / "SystemStructure.ssd"
    ssd.write_text(
        ssd.read_text().replace(
            '<ssd:ParameterBinding source="resources/paper_driver_900N.ssv"/>',
            '<ssd:ParameterBinding source="resources/empty_platform_system.ssv" prefix="plant."/>',
        )
    )
    _, params = run_libcosim(unpacked, stop=STEP)
    assert params["m_h"] == 900 / 9.8  # not 0: the binding was not applied
    captured = capfd.readouterr()
    assert "No such variable: plant:plant.m_h" in captured.out + captured.err
    system_level.write_text(system_level.read_text().replace('"plant.m_h"', '"m_h"'))
    _, params = run_libcosim(unpacked, stop=STEP)
    assert params["m_h"] == 0.0


def test_proxyfmu_is_not_available(unpacked) -> None:
    package = Path(libcosimpy.__file__).parent
    assert not [p for p in package.rglob("*") if p.is_file() and p.name.startswith("proxyfmu")]
    assert shutil.which("proxyfmu") is None
    ssd = unpacked / "SystemStructure.ssd"
    ssd.write_text(
        ssd.read_text().replace(
            'source="resources/Platform4DOF.fmu"',
            'source="proxy-fmu://localhost?file=resources/Platform4DOF.fmu"',
        )
    )
    with pytest.raises(AssertionError, match="Unable to create execution"):
        CosimExecution.from_ssp_file(str(unpacked))
    assert "No resolvers available to handle URI: proxy-fmu://localhost" in last_error()
