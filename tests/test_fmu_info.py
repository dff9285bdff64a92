"""The FMU-variable layer (cosim.fmu_info): read once per file, what it answers, and the rules written once
(setting modes, value conversion, the connection check, the did-you-mean hint); the instance factory."""

from __future__ import annotations

import os
import shutil

import pytest

from cosim import fmu_info, instance
from cosim.errors import SystemDefinitionError
from cosim.fmu_info import (
    FmuVariable,
    connection_problem,
    convert_value,
    did_you_mean,
    feed,
    read_fmu_info,
    setting_problem,
)


def test_read_once_per_file_and_again_after_a_rebuild(fmu_dir, tmp_path, monkeypatch) -> None:
    path = tmp_path / "Platform4DOF.fmu"
    shutil.copyfile(fmu_dir / "Platform4DOF.fmu", path)
    calls = []
    real = fmu_info.read_model_description
    monkeypatch.setattr(fmu_info, "read_model_description", lambda *a, **k: calls.append(a) or real(*a, **k))
    fmu_info.clear_cache()
    first = read_fmu_info(path)
    assert read_fmu_info(path, "plant") is first and len(calls) == 1  # cached: one parse per file
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))  # "rebuilt"
    assert read_fmu_info(path) is not first and len(calls) == 2


def test_what_the_layer_answers(fmu_dir) -> None:
    plant = read_fmu_info(fmu_dir / "Platform4DOF.fmu")
    assert (plant.fmi_version, plant.model_name, plant.model_identifier) == (
        "2.0",
        "Platform4DOF",
        "Platform4DOF",
    )
    m_h = plant.variables["m_h"]
    assert (m_h.type, m_h.causality, m_h.variability, m_h.unit) == ("Real", "parameter", "fixed", "kg")
    assert float(m_h.start) == 900 / 9.8
    hits = plant.variables["end_stop_hits"]
    assert (hits.type, hits.causality, hits.variability, hits.unit) == ("Integer", "output", "discrete", None)
    assert plant.output_dependencies["l1"] == ()  # no direct feedthrough
    assert plant.names("input") == ["F1", "F2", "F3", "tau_gamma", "F_dist"]
    controller = read_fmu_info(fmu_dir / "FuzzyDSCController.fmu")
    assert controller.variables["use_fuzzy"].type == "Boolean"
    assert "l1" in (controller.output_dependencies["F1"] or ())  # feedthrough from the measured legs
    with pytest.raises(
        SystemDefinitionError, match=r"component 'plant' \(Platform4DOF\) has no variable 'm_hx'"
    ):
        plant.variable("m_hx", "plant")
    with pytest.raises(SystemDefinitionError, match="FMU .*nothing.fmu of component 'x' does not exist"):
        read_fmu_info(fmu_dir / "nothing.fmu", "x")


def _variable(
    causality: str, variability: str, type_name: str = "Real", unit: str | None = "m"
) -> FmuVariable:
    return FmuVariable("v", 0, type_name, causality, variability, unit=unit)


@pytest.mark.parametrize(
    "causality, variability, modes",
    [
        ("parameter", "fixed", {"instantiated", "initialization"}),
        ("parameter", "tunable", {"instantiated", "initialization", "step"}),
        ("input", "continuous", {"instantiated", "initialization", "step"}),
        ("output", "continuous", set()),
        ("calculatedParameter", "fixed", set()),
        ("parameter", "constant", set()),
        ("local", "continuous", set()),
    ],
)
def test_in_which_mode_a_variable_may_be_set(causality, variability, modes) -> None:
    variable = _variable(causality, variability)
    assert {mode for mode in fmu_info.MODES if variable.may_set(mode)} == modes
    problem = setting_problem(variable, "plant.v")
    assert (problem is None) == ("instantiated" in modes)
    if problem:
        assert problem == f"plant.v is {causality}/{variability} and cannot be set"


def test_values_are_converted_to_the_fmi_type() -> None:
    assert convert_value("0.5", "Real", "x") == 0.5 and convert_value(" 3 ", "Integer", "x") == 3
    assert convert_value("TRUE", "Boolean", "x") is True and convert_value(0, "Boolean", "x") is False
    assert (
        convert_value(2.0, "Int32", "x") == 2 and convert_value("1e-3", "Float64", "x") == 1e-3
    )  # FMI 3 names
    for value, type_name in (("nan", "Real"), ("2.5", "Integer"), ("maybe", "Boolean"), (2, "Boolean")):
        with pytest.raises(SystemDefinitionError, match=f"x: {value!r} is not a valid {type_name} value"):
            convert_value(value, type_name, "x")


def test_one_connection_rule() -> None:
    output, input_ = _variable("output", "continuous"), _variable("input", "continuous")
    assert connection_problem(output, input_, "a.y", "b.u") is None
    assert connection_problem(input_, input_, "a.u", "b.u") == "a.u is a(n) input, not an output"
    assert connection_problem(output, output, "a.y", "b.y") == "b.y is a(n) output, not an input"
    integer = _variable("input", "discrete", "Integer", None)
    assert (
        connection_problem(output, integer, "a.y", "b.k")
        == "type Real of a.y does not match type Integer of b.k"
    )
    string = _variable("input", "discrete", "String", None)
    assert connection_problem(output, string, "a.y", "b.s") == "Real -> String connections are not supported"
    newtons = _variable("input", "continuous", unit="N")
    assert connection_problem(output, newtons, "a.y", "b.f").startswith("unit m does not match N")
    assert connection_problem(output, newtons, "a.y", "b.f", transformed=True) is None
    assert (
        connection_problem(output, newtons, "a.y", "b.f", source_unit="N") is None
    )  # an SSP connector's unit
    counter = _variable("output", "discrete", "Integer", None)
    assert "Real connections only" in (
        connection_problem(counter, integer, "a.n", "b.k", transformed=True) or ""
    )
    fed: dict[str, str] = {}
    assert feed(fed, "a.y", "b.u") is None
    assert feed(fed, "c.y", "b.u") == "input b.u is connected twice (from a.y and c.y)"


def test_did_you_mean() -> None:
    assert did_you_mean("m_hh", ["m_h", "x_h", "F1"]) == "; did you mean m_h?"
    assert did_you_mean("zzz", ["m_h"]) == ""


def test_the_instance_class_comes_from_the_fmi_version(fmu_dir, monkeypatch) -> None:
    class Counting(instance.Fmi2Instance):
        opened = 0

        def _load(self) -> None:
            Counting.opened += 1
            super()._load()

    monkeypatch.setitem(instance.INSTANCE_TYPES, "2.0", Counting)
    with instance.open_instance(fmu_dir / "MotionReference.fmu", "reference") as opened:
        assert isinstance(opened, Counting) and Counting.opened == 1
    monkeypatch.delitem(instance.INSTANCE_TYPES, "2.0")
    with pytest.raises(
        SystemDefinitionError,
        match=r"is FMI 2.0, which the master cannot drive \(co-simulation FMUs it drives: FMI 3.0\)",
    ):
        instance.open_instance(fmu_dir / "MotionReference.fmu", "reference")
