"""The committed generated C headers are fresh, and their numbers are the Python cores' doubles."""

from __future__ import annotations

import re
from dataclasses import fields

import pytest

from fmu_support import cgen
from plant_fmu import generate_parameters
from plant_fmu.parameters import PlatformParameters


def test_platform_parameters_header_is_fresh() -> None:
    assert generate_parameters.TARGET.read_text() == generate_parameters.header_text(), (
        "fmu_support/native/common/platform_parameters.h is stale: run `python -m plant_fmu.generate_parameters`"
    )


def test_platform_parameter_defaults_round_trip() -> None:
    text = generate_parameters.TARGET.read_text()
    block = re.search(r"#define FDSC_PLATFORM_PARAMETER_DEFAULTS \\\n(.*?)}\n", text, re.S)
    assert block is not None
    literals = [s.strip(" {}\\\n") for s in block.group(1).split(",")]
    defaults = PlatformParameters()
    values = [getattr(defaults, f.name) for f in fields(PlatformParameters)]
    assert [float(s).hex() for s in literals] == [float(v).hex() for v in values]


@pytest.mark.parametrize("value", [0.1, 1e-300, 5e-324, 91.83673469387755, -0.0, 2.0**60, 1 / 3])
def test_c_double_round_trips(value: float) -> None:
    assert float(cgen.c_double(value)).hex() == value.hex()


@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan")])
def test_c_double_refuses_non_finite(value: float) -> None:
    with pytest.raises(ValueError, match="no C double literal"):
        cgen.c_double(value)


def test_c_string_and_comment_refuse_what_would_need_escapes() -> None:
    assert cgen.c_string("kg.m2") == '"kg.m2"'
    with pytest.raises(ValueError):
        cgen.c_string('a"b')
    with pytest.raises(ValueError):
        cgen.c_comment("a */ b")


@pytest.mark.parametrize("path", sorted(cgen.DEFAULTS_HEADERS))
def test_defaults_headers_are_fresh(path: str) -> None:
    target = generate_parameters.TARGET.parents[3] / path
    assert target.read_text() == cgen.defaults_header(path), (
        f"{path} is stale: run `python -m fmu_support.cgen`"
    )
