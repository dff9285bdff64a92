"""The master and the SSP reader on FMI 3.0 FMUs: the same results as the FMI 2.0 native twins, bit for bit,
alone and in systems that mix both versions; checkpoints through FMI 3 state serialization; error reports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from native_fmu_helpers import PITCH_FAILURE, run_each_ssp

from cosim.fmu_info import read_fmu_info
from cosim.instance import Fmi2Instance, Fmi3Instance, open_instance
from cosim.master import MasterError, simulate
from cosim.results import read_csv
from cosim.ssp import load_ssp
from cosim.validate import describe, validate_paths
from fdsc.cli import main as fdsc
from fdsc_apps.scenario import COMPONENTS, paper_system
from fmu_export.build import build_ssp

STEMS = dict(COMPONENTS)


@pytest.fixture(scope="module")
def native_dir(built) -> Path:
    """fdsc build's native FMI 2.0 FMUs (the SSP sources' tables embedded)."""
    return built / "fmus-native"


@pytest.fixture(scope="module")
def fmi3_dir(built) -> Path:
    """fdsc build's native FMI 3.0 FMUs (the SSP sources' tables embedded)."""
    return built / "fmus-fmi3"


def mixed_system(folders: dict[str, Path], **kwargs):
    """The paper loop with each instance's FMU from the folder ``folders[instance]``."""
    system = paper_system(folders["plant"], **kwargs)
    for instance, component in system.components.items():
        component.fmu = folders[instance] / f"{STEMS[instance]}.fmu"
    return system


def test_the_fmi3_fmus_are_read_as_fmi3_with_fmi2_kinds(fmi3_dir, native_dir) -> None:
    for stem in STEMS.values():
        three, two = read_fmu_info(fmi3_dir / f"{stem}.fmu"), read_fmu_info(native_dir / f"{stem}.fmu")
        assert (three.fmi_version, two.fmi_version) == ("3.0", "2.0")
        assert three.can_get_and_set_state and three.can_serialize_state
        independent = [v for v in three.variables.values() if v.causality == "independent"]
        assert [v.name for v in independent] == ["time"] and independent[0].fmi_type == "Float64"
        ours = {name: v for name, v in three.variables.items() if v.causality != "independent"}
        assert list(ours) == list(two.variables)
        for name, v in ours.items():
            w = two.variables[name]
            assert (v.type, v.causality, v.variability, v.unit, v.start) == (
                w.type,
                w.causality,
                w.variability,
                w.unit,
                w.start,
            ), name
            assert v.fmi_type == {"Real": "Float64", "Integer": "Int32"}.get(w.type), name
        assert three.output_dependencies == two.output_dependencies


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_the_fmi3_loop_equals_the_fmi2_loop_bit_for_bit(native_dir, fmi3_dir, coupling) -> None:
    two = simulate(paper_system(native_dir), stop_time=2.0, coupling=coupling, compiled=False)
    three = simulate(paper_system(fmi3_dir), stop_time=2.0, coupling=coupling)
    three_python = simulate(paper_system(fmi3_dir), stop_time=2.0, coupling=coupling, compiled=False)
    assert three.columns == two.columns and len(three.columns) > 40
    assert np.array_equal(three.rows, two.rows)
    assert three.rows.tobytes() == three_python.rows.tobytes() == two.rows.tobytes()
    assert np.ptp(three["plant.l1"]) > 1e-3
    # FMI 3.0 systems step in the compiled loop (issue 21), the Python loop on request
    assert (two.statistics["compiled"], three.statistics["compiled"]) == (False, True)
    assert three_python.statistics["compiled"] is False


@pytest.mark.parametrize("fmi3_instances", [("plant",), ("controller", "reference")])
def test_systems_mixing_fmi2_and_fmi3_equal_the_fmi2_loop(native_dir, fmi3_dir, fmi3_instances) -> None:
    folders = {name: fmi3_dir if name in fmi3_instances else native_dir for name in STEMS}
    two = simulate(paper_system(native_dir), stop_time=1.0, compiled=False)
    mixed = simulate(mixed_system(folders), stop_time=1.0)
    assert np.array_equal(mixed.rows, two.rows)
    assert mixed.statistics["compiled"] is True  # a mixed system steps in the compiled loop
    python = simulate(mixed_system(folders), stop_time=1.0, compiled=False)
    assert python.statistics["compiled"] is False and python.rows.tobytes() == mixed.rows.tobytes()


def test_open_instance_picks_the_class_of_the_fmi_version(native_dir, fmi3_dir) -> None:
    with open_instance(fmi3_dir / "Platform4DOF.fmu", "plant") as three:
        assert isinstance(three, Fmi3Instance) and three.prefix == "fmi3"
    with open_instance(native_dir / "Platform4DOF.fmu", "plant") as two:
        assert isinstance(two, Fmi2Instance)


def test_checkpoint_and_resume_through_fmi3_state_serialization(fmi3_dir, native_dir, tmp_path) -> None:
    folders = {"plant": fmi3_dir, "controller": native_dir, "reference": fmi3_dir}
    checkpoint = tmp_path / "run.ckpt"
    whole = simulate(mixed_system(folders), stop_time=1.0, checkpoint_every=0.3, checkpoint_file=checkpoint)
    assert checkpoint.is_file()
    resumed = simulate(mixed_system(folders), stop_time=1.0, resume=checkpoint)
    np.testing.assert_array_equal(resumed.rows, whole.rows)
    assert whole.statistics["compiled"] and resumed.statistics["compiled"]
    python = simulate(mixed_system(folders), stop_time=1.0, compiled=False)
    assert python.rows.tobytes() == whole.rows.tobytes()


@pytest.mark.parametrize("compiled", [False, True])
def test_a_failed_run_reports_the_same_error_as_fmi2_and_keeps_its_rows(
    native_dir, fmi3_dir, tmp_path, compiled
) -> None:
    parameters = PITCH_FAILURE
    errors = {}
    for flavour, folder in (("fmi2", native_dir), ("fmi3", fmi3_dir)):
        output = tmp_path / f"{flavour}.csv"
        with pytest.raises(MasterError) as info:
            simulate(
                paper_system(folder, parameters=parameters), stop_time=5.0, output=output, compiled=compiled
            )
        assert info.value.result.statistics["compiled"] is compiled
        errors[flavour] = (info.value, read_csv(output))
    (two, two_rows), (three, three_rows) = errors["fmi2"], errors["fmi3"]
    assert str(three) == str(two).replace("fmi2DoStep", "fmi3DoStep") and "describe no pitch angle" in str(
        three
    )
    assert (three.instance, three.call, three.time) == ("plant", "fmi3DoStep", two.time)
    assert len(three_rows.rows) == len(two_rows.rows) > 10
    assert np.array_equal(three_rows.rows, two_rows.rows)


def test_a_bad_parameter_is_refused_with_the_fmi3_call_and_the_fmu_message(fmi3_dir) -> None:
    with pytest.raises(MasterError) as info:
        simulate(paper_system(fmi3_dir, parameters={"plant.m_h": -1.0}), stop_time=0.01)
    message = str(info.value)
    assert info.value.instance == "plant" and "fmi3" in info.value.call
    assert "m_h" in message and "-1" in message


@pytest.fixture(scope="module")
def ssps(native_dir, fmi3_dir, tmp_path_factory) -> dict[str, Path]:
    dest = tmp_path_factory.mktemp("ssps3")
    return {
        "fmi2": build_ssp(dest / "FuzzyDSCPlatformNative.ssp", native_dir),
        "fmi3": build_ssp(dest / "FuzzyDSCPlatformFMI3.ssp", fmi3_dir),
    }


@pytest.mark.parametrize(
    "parameter_set,stop", [(None, "10"), ("improved_controller", "2"), ("recorded_profile", "2")]
)
def test_fdsc_run_on_the_fmi3_ssp_equals_the_fmi2_native_ssp(ssps, tmp_path, parameter_set, stop) -> None:
    results = run_each_ssp(ssps, tmp_path, stop, parameter_set)
    two, three = results["fmi2"], results["fmi3"]
    assert three.columns == two.columns and len(three.columns) > 40
    assert three.rows.shape == (int(stop) * 1000 + 1, len(two.columns))
    assert np.array_equal(three.rows, two.rows)  # every column, bit for bit


def test_the_ssp_reader_takes_fmi3_components(ssps) -> None:
    system = load_ssp(ssps["fmi3"], parameter_set="dsc_only")
    assert {read_fmu_info(c.fmu).fmi_version for c in system.components.values()} == {"3.0"}
    assert system.components["controller"].parameters["use_fuzzy"] in (False, "false", 0)


def test_validate_and_info_handle_fmi3(ssps, fmi3_dir, capsys) -> None:
    paths = [fmi3_dir / f"{stem}.fmu" for stem in STEMS.values()] + [ssps["fmi3"]]
    assert [(path, problems) for path, problems in validate_paths(paths)] == [(path, []) for path in paths]
    text = describe(fmi3_dir / "Platform4DOF.fmu")
    assert "(FMI 3.0," in text and "independent variable: time [s]" in text
    assert "l1 [m] Float64" in text
    assert fdsc(["info", str(ssps["fmi3"])]) == 0
    assert "plant" in capsys.readouterr().out
