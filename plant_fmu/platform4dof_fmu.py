"""FMI 2.0 co-simulation slave ``Platform4DOF``: a thin adapter over :class:`plant_fmu.platform.PlatformSimulator`.

The variables come from :data:`plant_fmu.variables.PLATFORM`. pythonfmu finds the model class by the literal
text ``class <Name>(Fmi2Slave):``, hence the alias import.
"""

from __future__ import annotations

from dataclasses import fields

from fmu_support.slave import FdscSlave as Fmi2Slave
from plant_fmu.noise import MeasurementNoise
from plant_fmu.parameters import PlatformParameters
from plant_fmu.platform import IntegratorSettings, PlatformSimulator
from plant_fmu.variables import INITIAL_STATE, INPUTS, NOISE, OUTPUTS, PLATFORM


class Platform4DOF(Fmi2Slave):
    """4-DOF driving-simulator platform: three vertical pistons on a yaw turntable, with a seated person."""

    table = PLATFORM

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._input_vrs = [self._by_name[v.name] for v in INPUTS[:4]]
        self._output_vrs = [self._by_name[v.name] for v in OUTPUTS]
        self.core: PlatformSimulator | None = None

    def initialize_model(self) -> None:
        params = PlatformParameters(**{f.name: self.value(f.name) for f in fields(PlatformParameters)})
        settings = IntegratorSettings(
            rtol=self.value("rtol"), atol=self.value("atol"), integrator=self.value("integrator")
        )
        initial = [self.value(v.name) for v in INITIAL_STATE]
        q0, dq0 = tuple(initial[:4]), tuple(initial[4:])
        for i, length in enumerate(q0[:3]):
            if not params.l_min <= length <= params.l_max:
                raise ValueError(
                    f"l{i + 1}_0 = {length!r} m lies outside the stroke [{params.l_min}, {params.l_max}] m"
                )
        noise = MeasurementNoise(**{v.name: self.value(v.name) for v in NOISE})
        self.core = PlatformSimulator(params, settings, q0, dq0, t0=self.time, noise=noise)
        self._publish()

    def _publish(self) -> None:
        """Outputs after initialization and after each step: measured (noisy) joints, true pose, forces."""
        core = self.core
        pz, alpha, beta = core.pose()
        self.publish(self._output_vrs, (*core.measure(), pz, alpha, beta, *core.applied))
        self.set_value("end_stop_hits", core.end_stop_hits)

    def step_model(self, t: float, dt: float) -> None:
        core = self.core
        values = self._values
        core.set_inputs(tuple(values[vr] for vr in self._input_vrs), values[self._by_name["F_dist"]])
        core.step(dt)
        self._publish()
