"""Input fuzzing of every FMU of the recipes (hypothesis, seeded): every input and parameter, in every FMI state.

Outcome per case: the FMU runs (saturation, end stops) or refuses with an error log naming the variable and
fmi2Discard on doStep; never a crash of the host, a fatal status, a hang or a NaN/inf output.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import pytest
from fmi_helpers import Slave
from fmpy.fmi1 import FMICallException
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmu_export.recipes import FMU_NAMES

pytestmark = pytest.mark.slow  # hypothesis on every input and parameter

FMUS = FMU_NAMES
PHASES = ("instantiated", "initialization", "stepping")
COUNTS: dict[str, Counter] = {name: Counter() for name in FMUS}
SPECIAL = [1e300, -1e300, math.nan, math.inf, -math.inf, 0.0, -1.0, 1e-300]

reals = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.sampled_from(SPECIAL))
integers = st.integers(min_value=-(2**31), max_value=2**31 - 1)


@pytest.fixture(scope="module")
def slaves(fmu_dir):
    out = {name: Slave(fmu_dir / f"{name}.fmu", name=f"fuzz_{name}", initialize=False) for name in FMUS}
    yield out
    for slave in out.values():
        slave.close()


def _settable(slave: Slave) -> list:
    return [v for v in slave.md.modelVariables if v.causality in ("input", "parameter")]


def _apply(slave: Slave, assignments: list, counts: Counter) -> set[str]:
    """Set the values; return the names whose value must be refused (non-finite Reals)."""
    refused = set()
    for variable, value in assignments:
        if variable.type == "Real":
            slave.fmu.setReal([variable.valueReference], [value])
            if not math.isfinite(value):
                refused.add(variable.name)
        elif variable.type == "Integer":
            slave.fmu.setInteger([variable.valueReference], [int(value)])
        elif variable.type == "Boolean":
            slave.fmu.setBoolean([variable.valueReference], [bool(value)])
        else:
            slave.fmu.setString([variable.valueReference], [str(value)])
        counts["values set"] += 1
    return refused


def _fuzz_case(slave: Slave, phase: str, assignments: list) -> None:
    counts = COUNTS[slave.md.modelName]
    counts[f"phase {phase}"] += 1
    slave.messages.clear()
    slave.fmu.reset()
    slave.t = 0.0
    refused: set[str] = set()
    if phase == "instantiated":
        refused |= _apply(slave, assignments, counts)
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    if phase == "initialization":
        refused |= _apply(slave, assignments, counts)
    slave.fmu.exitInitializationMode()
    statuses = []
    started = time.perf_counter()
    for k in range(4):
        if phase == "stepping" and k == 1:
            refused |= _apply(slave, assignments, counts)
        statuses.append(slave.step(1e-3))
        outputs = [v for v in slave.md.modelVariables if v.causality == "output" and v.type == "Real"]
        values = slave.fmu.getReal([v.valueReference for v in outputs])
        bad = [v.name for v, x in zip(outputs, values) if not math.isfinite(x)]
        assert not bad, f"non-finite outputs {bad} after {assignments!r} in {phase}"
    assert time.perf_counter() - started < 10.0, "four steps took more than 10 s"
    assert set(statuses) <= {0, 2}, f"statuses {statuses}: only ok and discard are allowed"
    errors = slave.errors()
    for name in refused:
        assert name in errors, f"refused {name} without naming it: {errors!r}"
    if 2 in statuses:
        assert errors, "a discarded step must log why"
        counts["cases with a refused step"] += 1
    else:
        counts["cases that ran"] += 1
    counts["refused values"] += len(refused)


def _case_strategy(fmu: str):
    return st.tuples(
        st.sampled_from(PHASES),
        st.integers(min_value=0, max_value=10**6),
        st.lists(
            st.tuples(st.integers(min_value=0, max_value=10**6), st.one_of(reals, integers.map(float))),
            min_size=1,
            max_size=4,
        ),
    )


@pytest.mark.parametrize("fmu", FMUS)
def test_fuzz_inputs_and_parameters(slaves, fmu) -> None:
    slave = slaves[fmu]
    variables = _settable(slave)

    @settings(
        max_examples=1000,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(case=_case_strategy(fmu))
    def run(case) -> None:
        phase, _, picks = case
        assignments = []
        for index, value in picks:
            variable = variables[index % len(variables)]
            if variable.type == "Integer":
                value = int(value) if math.isfinite(value) and abs(value) < 2**31 else 0
            elif variable.type == "String":
                value = f"/nonexistent/{value}.csv"
            assignments.append((variable, value))
        try:
            _fuzz_case(slave, phase, assignments)
        except FMICallException as exc:  # a life-cycle call that failed must not be fatal
            assert exc.status in (1, 2, 3), f"status {exc.status} from {exc}"
            COUNTS[fmu]["failed life-cycle calls"] += 1

    run()
    counts = COUNTS[fmu]
    assert counts["phase instantiated"] + counts["phase initialization"] + counts["phase stepping"] >= 1000
    assert counts["cases that ran"] > 50 and counts["cases with a refused step"] > 50
