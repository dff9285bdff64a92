"""The built SSPs (both flavours) in the outside tools, set by set (issue 11 item 6, issue 15):

* Ecos (ecospy) selects every named set by its name and matches ``fdsc run --coupling jacobi`` exactly;
* OSP libcosim applies the first binding of each component (the default set); another set is selected for
  it by making it a component's one binding;
* fmpy's SSP runner takes an explicit parameter set but cannot set String variables;
* fmu-manipulation-toolbox's container (``fmucontainer -container X.ssp:0.001``, run in the folder of the
  .ssp) initializes the loop consistently with the plant listed before the controller, equals our Jacobi run
  bit for bit, and its checker finds nothing;
* one SSD serves every reading of its bindings: libcosim's (first only), Ecos's (by name) and the SSP
  standard's (all in order) give the same default.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from native_fmu_helpers import ecos_simulation

from cosim.master import simulate
from cosim.ssp import load_ssp, read_ssd
from cosim.ssp.archive import open_package
from cosim.ssp.model import default_set_names
from cosim.ssp.reader import list_parameter_sets
from cosim.ssp.resolver import Resolver
from fmu_export.build import build_all

pytestmark = pytest.mark.outside_tool

STEP = 1e-3
STOP = 2.0
LEGS = ("l1", "l2", "l3", "gamma")
SSPS = {"python": "FuzzyDSCPlatform.ssp", "native": "FuzzyDSCPlatformNative.ssp"}
SETS = (
    "paper_driver_900N",
    "empty_platform",
    "heavy_driver_1500N",
    "person_off_centre",
    "dsc_only",
    "improved_controller",
    "recorded_profile",
)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    dest = tmp_path_factory.mktemp("build")
    build_all(dest)
    return dest


def jacobi(ssp: Path, parameter_set: str | None, stop: float = STOP) -> np.ndarray:
    """Plant legs of ``fdsc run --coupling jacobi`` at t = h, 2h, ... stop."""
    result = simulate(
        load_ssp(ssp, parameter_set),
        stop_time=stop,
        step=STEP,
        coupling="jacobi",
        record=tuple(f"plant.{n}" for n in LEGS),
    )
    return np.column_stack([result[f"plant.{n}"] for n in LEGS])[1:]


# ---------------------------------------------------------------------------------------------- one SSD
def test_every_reading_of_the_bindings_gives_the_same_default(built) -> None:
    """First binding only (libcosim), all in order (SSP, our reader), nothing (fmpy, the container: the FMUs'
    start values): the same values, because the default repeats the start values and is bound last too."""
    with open_package(built / SSPS["python"]) as package:
        ssd = read_ssd(package)
        resolver = Resolver(package, ssd)
        assert default_set_names(ssd) == ["paper_driver_900N"]
        for name, component in ssd.components.items():
            if not component.bindings:
                continue
            first, last = component.bindings[0], component.bindings[-1]
            assert first.source == last.source and first.parameter_set.name == "paper_driver_900N", name
            only_first: dict = {}
            resolver.apply(only_first, first.parameter_set, name, "", "test")
            every: dict = {}
            for binding in component.bindings:
                resolver.apply(every, binding.parameter_set, name, "", "test")
            assert every == only_first, name
            starts = resolver.infos[name].variables
            for (_, variable), value in only_first.items():
                start = starts[variable].start
                assert str(value).lower() == str(start).lower() or float(value) == float(start), variable
        # every named set is bound to each component it changes (what Ecos needs)
        available = list_parameter_sets(package, ssd)
        bound = {b.parameter_set.file for c in ssd.components.values() for b in c.bindings}
        for name in SETS:
            assert {s.file for s in available[name]} <= bound, name


# ---------------------------------------------------------------------------------------------- Ecos
@pytest.fixture(scope="module")
def ecos():
    return ecos_simulation()


def run_ecos(EcosSimulation, ssp: Path, parameter_set: str | None, stop: float = STOP) -> np.ndarray:
    n = int(round(stop / STEP))
    sim = EcosSimulation(step_size=STEP, ssp_path=str(ssp))
    try:
        sim.init(parameter_set=parameter_set)
        rows = np.empty((n, len(LEGS)))
        for k in range(n):
            sim.step(1)
            rows[k] = [sim.get_real(f"plant::{v}") for v in LEGS]
        sim.terminate()
    finally:
        sim.free()
    return rows


@pytest.mark.parametrize("flavour", ["native", "python"])
def test_ecos_selects_every_named_set(ecos, built, flavour) -> None:
    ssp = built / SSPS[flavour]
    default = jacobi(ssp, None)
    no_set = float(np.max(np.abs(run_ecos(ecos, ssp, None) - default)))  # no set: the FMUs' start values
    print(f"Ecos vs fdsc run --coupling jacobi, {flavour}, no set: max |legs diff| = {no_set:.3g} m")
    assert no_set <= 1e-12
    for name in SETS:
        ours = jacobi(ssp, name)
        theirs = run_ecos(ecos, ssp, name)
        worst = float(np.max(np.abs(theirs - ours)))
        print(f"Ecos vs fdsc run --coupling jacobi, {flavour}, {name}: max |legs diff| = {worst:.3g} m")
        assert worst <= 1e-12, name
        if name != "paper_driver_900N":
            assert np.max(np.abs(ours - default)) > 1e-5, name  # the set took effect


# ---------------------------------------------------------------------------------------------- libcosim
def only_binding(ssd: Path, component: str, source: str) -> None:
    """Make ``source`` the one binding of ``component`` (libcosimpy applies the first binding of each)."""
    text = ssd.read_text()
    start = text.index(f'<ssd:Component name="{component}"')
    begin = text.index("<ssd:ParameterBindings>", start)
    end = text.index("</ssd:ParameterBindings>", begin) + len("</ssd:ParameterBindings>")
    ssd.write_text(
        text[:begin]
        + f'<ssd:ParameterBindings><ssd:ParameterBinding source="{source}"/></ssd:ParameterBindings>'
        + text[end:]
    )


def run_libcosim(path: Path, stop: float = STOP) -> np.ndarray:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(path))
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    n = int(round(stop / STEP))
    rows = np.empty((n, len(LEGS)))
    for k in range(n):
        assert execution.step(1)
        rows[k] = observer.last_real_values(plant, [refs[v] for v in LEGS])
    return rows


@pytest.mark.parametrize("flavour", ["native", "python"])
@pytest.mark.parametrize(
    "name, component",
    [(None, None), ("recorded_profile", "reference"), ("improved_controller", "controller")],
)
def test_libcosim_runs_the_default_and_a_set_made_the_one_binding(
    built, tmp_path, flavour, name, component
) -> None:
    pytest.importorskip("libcosimpy")
    ssp = built / SSPS[flavour]
    path = ssp
    if name is not None:
        path = tmp_path / "unpacked"
        with zipfile.ZipFile(ssp) as archive:
            archive.extractall(path)
        only_binding(path / "SystemStructure.ssd", component, f"resources/{name}.ssv")
        if name == "recorded_profile":  # libcosim hands the bare name to the FMU: its own resources/ copy
            (path / "resources" / "recorded_profile.csv").unlink()
    theirs = run_libcosim(path)
    ours = jacobi(ssp, name)
    worst = float(np.max(np.abs(theirs - ours)))
    print(f"libcosim vs fdsc run --coupling jacobi, {flavour}, {name or 'default'}: {worst:.3g} m")
    assert worst <= 1e-12


# ---------------------------------------------------------------------------------------------- fmpy
def test_fmpy_cannot_set_string_parameters(built) -> None:
    """recorded_profile's table_file is a String: fmpy.ssp's set_value has no case for it."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    pset = ParameterSet(
        name="recorded_profile",
        parameters=[
            Parameter(name="reference.profile", value=2),
            Parameter(name="reference.table_file", value="recorded_profile.csv"),
        ],
    )
    with pytest.raises(Exception, match="Unsupported type: String"):
        simulate_ssp(str(built / SSPS["native"]), stop_time=0.01, step_size=STEP, parameter_set=pset)


# ---------------------------------------------------------------------------------------------- fmu-manipulation-toolbox
def toolbox(name: str) -> Path:
    path = Path(sys.executable).parent / name
    found = path if path.exists() else shutil.which(name)
    if not found:
        pytest.skip(f"{name} is not installed: pip install fmu-manipulation-toolbox (in the test extra)")
    return Path(found)


def make_container(ssp: Path, folder: Path) -> tuple[Path, str]:
    """``fmucontainer -container X.ssp:0.001`` in the folder of the .ssp; the container and the log."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(ssp, folder / ssp.name)
    done = subprocess.run(
        [str(toolbox("fmucontainer")), "-container", f"{ssp.name}:0.001"],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    container = folder / ssp.with_suffix(".fmu").name
    assert container.is_file(), done.stdout[-3000:]
    return container, done.stdout + done.stderr


def run_container(container: Path, stop: float = STOP) -> tuple[np.ndarray, float]:
    from fmpy import simulate_fmu

    names = [f"platform4dof.{v}" for v in LEGS]
    result = simulate_fmu(
        str(container),
        stop_time=stop,
        step_size=STEP,
        output_interval=STEP,
        output=[*names, "fuzzydsccontroller.F1"],
    )
    return np.column_stack([result[n] for n in names])[1:], float(result["fuzzydsccontroller.F1"][0])


@pytest.mark.slow
@pytest.mark.parametrize("flavour", ["native", "python"])
def test_fmu_manipulation_toolbox_container_equals_our_jacobi_run(built, tmp_path, flavour) -> None:
    container, log = make_container(built / SSPS[flavour], tmp_path / "container")
    assert "Loop of links through the embedded FMU 'Platform4DOF.fmu'" in log  # cut where it does no harm
    legs, first_force = run_container(container)
    ours = jacobi(built / SSPS[flavour], None)
    worst = float(np.max(np.abs(legs - ours)))
    print(f"fmucontainer vs fdsc run --coupling jacobi, {flavour}: max |legs diff| = {worst:.3g} m")
    assert worst == 0.0
    assert first_force == 196.0  # initialized with the plant's legs (not l = 0, which gives 2000 N)
    check = subprocess.run(
        [str(toolbox("fmutool")), "-input", str(container), "-check"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    text = check.stdout + check.stderr
    assert check.returncode == 0, text[-3000:]
    assert "This FMU seems to be compliant with FMI-2.0." in text
    assert "No semantic error against the FMI-2 standard." in text
    assert "ERROR" not in text and "WARNING" not in text


@pytest.mark.slow
def test_the_controller_listed_first_is_what_broke_the_container(built, tmp_path) -> None:
    """The SSD order used to be reference, controller, plant: the toolbox then cuts the loop before the
    controller, which starts from l = 0 (forces at the 2000 N limit)."""
    unpacked = tmp_path / "old_order"
    with zipfile.ZipFile(built / SSPS["native"]) as archive:
        archive.extractall(unpacked)
    ssd = unpacked / "SystemStructure.ssd"
    text = ssd.read_text()
    start = text.index('      <ssd:Component name="plant"')
    middle = text.index('      <ssd:Component name="controller"')
    end = text.index("    </ssd:Elements>")
    ssd.write_text(text[:start] + text[middle:end] + text[start:middle] + text[end:])
    archive_path = tmp_path / "old" / "FuzzyDSCPlatformNative.ssp"
    archive_path.parent.mkdir()
    with zipfile.ZipFile(archive_path, "w") as out:
        for path in sorted(unpacked.rglob("*")):
            if path.is_file():
                out.write(path, path.relative_to(unpacked).as_posix())
    container, log = make_container(archive_path, tmp_path / "old_container")
    assert "Loop of links through the embedded FMU 'FuzzyDSCController.fmu'" in log
    legs, first_force = run_container(container)
    assert first_force == 2000.0
    assert float(np.max(np.abs(legs - jacobi(built / SSPS["native"], None)))) > 1e-2
