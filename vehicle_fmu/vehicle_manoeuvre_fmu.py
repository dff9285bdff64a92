"""FMI 2.0 co-simulation slave ``VehicleManoeuvre``: a thin adapter over :mod:`vehicle_fmu.core`.

No inputs; the outputs at every communication point come from the simulation run ahead by the preview
horizon. pythonfmu finds the class by ``class <Name>(Fmi2Slave):``.
"""

from __future__ import annotations

from dataclasses import fields

from fmu_support.slave import FdscSlave as Fmi2Slave
from vehicle_fmu.core import IntegrationSettings, VehicleManoeuvreCore
from vehicle_fmu.parameters import MANOEUVRE_TABLE, DriverSettings, ManoeuvreSettings, VehicleParameters
from vehicle_fmu.table import load_table, resolve_table_file
from vehicle_fmu.variables import REAL_OUTPUTS, VEHICLE_MANOEUVRE


class VehicleManoeuvre(Fmi2Slave):
    """A car and its driver running the ISO 3888-1 lane change, a braking, a sine steer or a recorded table."""

    table = VEHICLE_MANOEUVRE

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._output_vrs = [self._by_name[v.name] for v in REAL_OUTPUTS]
        self.core: VehicleManoeuvreCore | None = None
        self._key: tuple | None = None

    def _settings(self) -> tuple:
        vehicle = VehicleParameters(**{f.name: self.value(f.name) for f in fields(VehicleParameters)})
        driver = DriverSettings(**{f.name: self.value(f.name) for f in fields(DriverSettings)})
        manoeuvre = ManoeuvreSettings(**{f.name: self.value(f.name) for f in fields(ManoeuvreSettings)})
        integration = IntegrationSettings(self.value("internal_step"))
        return vehicle, driver, manoeuvre, integration

    def initialize_model(self) -> None:
        vehicle, driver, manoeuvre, integration = self._settings()
        key = (vehicle, driver, manoeuvre, integration)
        if self.core is not None and key == self._key and self.core.now == 0.0:
            self._publish()
            return  # the same parameters: keep the simulated horizon (initialization mode asks often)
        table = None
        if manoeuvre.manoeuvre == MANOEUVRE_TABLE:
            table = load_table(resolve_table_file(manoeuvre.table_file, self.resources))
        self.core = VehicleManoeuvreCore(vehicle, driver, manoeuvre, integration, table)
        self._key = key
        self._publish()

    def _publish(self) -> None:
        sample = self.core.signals()
        self.publish(self._output_vrs, (*sample[:-2], *self.core.preview()))
        self.set_value("manoeuvre_phase", int(sample[-2]))
        self.set_value("cone_hits", int(sample[-1]))

    def step_model(self, t: float, dt: float) -> None:
        before = self.core.get_state()
        try:
            self.core.advance(t + dt)
            self._publish()
        except (ValueError, ArithmeticError):
            self.core.set_state(before)
            raise

    def restore_model_state(self, state: dict) -> None:
        if state and self.core is None:
            self.initialize_model()
        if state:
            self.core.set_state(state)
