"""The VehicleManoeuvre FMU: interface, outputs against the core, preview, state, table, misuse, fuzzing."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmi_helpers import Slave
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vehicle_fmu.core import VehicleManoeuvreCore
from vehicle_fmu.parameters import DriverSettings, ManoeuvreSettings, VehicleParameters

HEAD = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")


def _description(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.mark.parametrize("name", ["VehicleManoeuvre", "MotionCueing"])
def test_validates_with_units_and_descriptions(fmu_dir, name) -> None:
    path = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(path)) == []
    root = _description(path)
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    for v in root.find("ModelVariables"):
        assert v.get("description"), v.get("name")
        real = v.find("Real")
        if real is not None:
            assert real.get("unit") in units, v.get("name")


@pytest.mark.slow
def test_outputs_equal_the_core_and_rest_is_gravity(fmu_dir) -> None:
    core = VehicleManoeuvreCore(VehicleParameters(), DriverSettings(), ManoeuvreSettings())
    with Slave(fmu_dir / "VehicleManoeuvre.fmu") as s:
        assert s.get(*HEAD) == [0.0, 0.0, pytest.approx(9.81), 0.0, 0.0, 0.0]
        for k in range(4000):
            assert s.step() == 0
            core.advance((k + 1) * 1e-3)
        assert s.get(*HEAD) == core.signals()[:6]
        assert s.get("f_y_preview_5") == [core.preview()[14]]
        assert s.get("manoeuvre_phase") == [1] and s.get("cone_hits") == [0]


@pytest.mark.slow
def test_state_round_trip_is_bit_exact(fmu_dir) -> None:
    def drive(s, steps):
        out = []
        for _ in range(steps):
            assert s.step() == 0
            out.append(s.get("f_x", "f_y", "omega_z", "f_y_preview_10"))
        return out

    with Slave(fmu_dir / "VehicleManoeuvre.fmu", start={"manoeuvre": 2}) as s:
        drive(s, 2500)
        blob = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
        t = s.t
        first = drive(s, 300)
    with Slave(fmu_dir / "VehicleManoeuvre.fmu", name="copy", start={"manoeuvre": 2}) as s:
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
        s.t = t
        assert drive(s, 300) == first


def test_table_manoeuvre_and_its_errors(fmu_dir, tmp_path) -> None:
    table = tmp_path / "drive.csv"
    table.write_text("time,f_x,f_y,f_z,omega_x,omega_y,omega_z\n0,0,0,9.81,0,0,0\n1,-2,1,9.81,0,0.1,0\n")
    with Slave(fmu_dir / "VehicleManoeuvre.fmu", start={"manoeuvre": 3, "table_file": str(table)}) as s:
        for _ in range(500):
            assert s.step() == 0
        assert s.get("f_x", "f_y", "omega_y") == [
            pytest.approx(-1.0),
            pytest.approx(0.5),
            pytest.approx(0.05),
        ]
        assert s.get("f_x_preview_1") == [pytest.approx(-1.4)]
    table.write_text("time,f_x,f_y,f_z,omega_x,omega_y,omega_z\n0,0,0,9.81,0,0,0\n1,-2,1,9.81,0,inf,0\n")
    with Slave(fmu_dir / "VehicleManoeuvre.fmu", start={"manoeuvre": 3, "table_file": str(table)}) as s:
        assert str(table) in s.errors() and "line 3: omega_y (column 6) = inf is not finite" in s.errors()
        assert s.step() == 2


def test_invalid_parameters_and_misuse(fmu_dir) -> None:
    with Slave(fmu_dir / "VehicleManoeuvre.fmu", start={"manoeuvre": 9}) as s:
        assert "manoeuvre must be 0" in s.errors() and "got 9" in s.errors()
        assert s.step() == 2
    with Slave(fmu_dir / "VehicleManoeuvre.fmu", start={"mu": -0.5}) as s:
        assert "mu must be > 0 1, got -0.5" in s.errors()
    with Slave(fmu_dir / "VehicleManoeuvre.fmu") as s:
        s.set(speed=10.0)
        assert "speed is a fixed parameter" in s.errors()
        assert s.step(0.0) == 2 and "step size must be > 0" in s.errors()
        assert s.step() == 0
    with Slave(fmu_dir / "VehicleManoeuvre.fmu", initialize=False) as s:
        assert s.step() == 2 and "not allowed in instantiated" in s.errors()


@pytest.fixture(scope="module")
def fuzz_slave(fmu_dir):
    slave = Slave(fmu_dir / "VehicleManoeuvre.fmu", name="fuzz_vehicle", initialize=False)
    yield slave
    slave.close()


reals = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64), st.sampled_from([0.0, -1.0, 1e300, math.nan])
)


def test_fuzz_parameters(fuzz_slave) -> None:
    s = fuzz_slave
    settable = [v for v in s.md.modelVariables if v.causality == "parameter"]

    @settings(
        max_examples=150,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(st.lists(st.tuples(st.integers(0, 10**6), reals), min_size=1, max_size=3))
    def run(picks) -> None:
        s.messages.clear()
        s.fmu.reset()
        s.t = 0.0
        refused = set()
        for index, value in picks:
            v = settable[index % len(settable)]
            if v.type == "Real":
                s.fmu.setReal([v.valueReference], [value])
                if not math.isfinite(value):
                    refused.add(v.name)
            elif v.type == "Integer":
                s.fmu.setInteger(
                    [v.valueReference], [int(value) if math.isfinite(value) and abs(value) < 2**31 else 0]
                )
            else:
                s.fmu.setString([v.valueReference], [f"/nonexistent/{value}.csv"])
        try:
            s.fmu.setupExperiment(startTime=0.0)
            s.fmu.enterInitializationMode()
            s.fmu.exitInitializationMode()
        except FMICallException as exc:
            assert exc.status in (1, 2, 3)
            return
        statuses = [s.step(1e-3) for _ in range(3)]
        assert set(statuses) <= {0, 2}
        values = s.fmu.getReal(
            [v.valueReference for v in s.md.modelVariables if v.causality == "output" and v.type == "Real"]
        )
        assert all(math.isfinite(x) for x in values)
        for name in refused:
            assert name in s.errors()
        if 2 in statuses:
            assert s.errors()

    run()
