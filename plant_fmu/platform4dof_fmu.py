"""FMI 2.0 co-simulation slave ``Platform4DOF``: a thin adapter over :class:`plant_fmu.platform.PlatformSimulator`.

pythonfmu finds the model class by the literal text ``class <Name>(Fmi2Slave):``, hence the alias import.
"""

from __future__ import annotations

from dataclasses import fields

from fmu_support.slave import FdscSlave as Fmi2Slave
from plant_fmu.parameters import DESCRIPTIONS, UNITS, PlatformParameters
from plant_fmu.platform import IntegratorSettings, PlatformSimulator

INPUTS = (
    ("F1", "N", "Commanded force of piston 1"),
    ("F2", "N", "Commanded force of piston 2"),
    ("F3", "N", "Commanded force of piston 3"),
    ("tau_gamma", "N.m", "Commanded yaw torque of the turntable"),
    ("F_dist", "N", "Extra vertical force at the person's centre of mass, positive down"),
)

OUTPUTS = (
    ("l1", "m", "Length of piston 1"), ("l2", "m", "Length of piston 2"), ("l3", "m", "Length of piston 3"),
    ("gamma", "rad", "Yaw angle of the turntable"),
    ("dl1", "m/s", "Rate of piston 1"), ("dl2", "m/s", "Rate of piston 2"), ("dl3", "m/s", "Rate of piston 3"),
    ("dgamma", "rad/s", "Yaw rate of the turntable"),
    ("pz", "m", "Heave of the panel centre (forward kinematics)"),
    ("alpha", "rad", "Roll of the panel about x (forward kinematics)"),
    ("beta", "rad", "Pitch of the panel about y (forward kinematics)"),
    ("F1_applied", "N", "Force of piston 1 after saturation"),
    ("F2_applied", "N", "Force of piston 2 after saturation"),
    ("F3_applied", "N", "Force of piston 3 after saturation"),
    ("tau_gamma_applied", "N.m", "Yaw torque after saturation"),
)

INITIAL_STATE = (
    ("l1_0", "m", "Initial length of piston 1 (default l0)"),
    ("l2_0", "m", "Initial length of piston 2 (default l0)"),
    ("l3_0", "m", "Initial length of piston 3 (default l0)"),
    ("gamma_0", "rad", "Initial yaw angle"),
    ("dl1_0", "m/s", "Initial rate of piston 1"), ("dl2_0", "m/s", "Initial rate of piston 2"),
    ("dl3_0", "m/s", "Initial rate of piston 3"), ("dgamma_0", "rad/s", "Initial yaw rate"),
)


class Platform4DOF(Fmi2Slave):
    """4-DOF driving-simulator platform: three vertical pistons on a yaw turntable, with a seated person."""

    author = "fdsc developers"
    description = ("4-DOF car-driving-simulator platform (heave, roll, pitch pistons on a yaw turntable) with "
                   "the seated person as a rigid body; exact multibody model, embedded Runge-Kutta")
    version = "0.1.0"
    license = "MIT"
    output_dependencies: dict = {}  # no direct feedthrough: every output is a state or a held value

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = PlatformParameters()
        for name, unit, text in INPUTS:
            self.declare(name, "Real", "input", 0.0, unit=unit, description=text)
        for name, unit, text in OUTPUTS:
            start = {"l1": defaults.l0, "l2": defaults.l0, "l3": defaults.l0}.get(name, 0.0)
            self.declare(name, "Real", "output", start, unit=unit, description=text)
        self.declare("end_stop_hits", "Integer", "output", 0,
                     description="Number of times a piston came into contact with a stroke end stop")
        for f in fields(PlatformParameters):
            self.declare(f.name, "Real", "parameter", float(getattr(defaults, f.name)), unit=UNITS[f.name],
                         description=DESCRIPTIONS[f.name])
        for name, unit, text in INITIAL_STATE:
            start = defaults.l0 if name in ("l1_0", "l2_0", "l3_0") else 0.0
            self.declare(name, "Real", "parameter", start, unit=unit, description=text)
        settings = IntegratorSettings()
        self.declare("rtol", "Real", "parameter", settings.rtol, unit="1",
                     description="Relative tolerance of the embedded Runge-Kutta integrator")
        self.declare("atol", "Real", "parameter", settings.atol, unit="1",
                     description="Absolute tolerance of the integrator (on m, rad, m/s, rad/s)")
        self.declare("integrator", "Integer", "parameter", settings.integrator,
                     description="0: Bogacki-Shampine 3(2), 1: Dormand-Prince 5(4)")
        self._input_vrs = [self._by_name[n] for n, _, _ in INPUTS[:4]]
        self._output_vrs = [self._by_name[n] for n, _, _ in OUTPUTS]
        self.core: PlatformSimulator | None = None

    def initialize_model(self) -> None:
        params = PlatformParameters(**{f.name: self.value(f.name) for f in fields(PlatformParameters)})
        settings = IntegratorSettings(rtol=self.value("rtol"), atol=self.value("atol"),
                                      integrator=self.value("integrator"))
        q0 = tuple(self.value(n) for n in ("l1_0", "l2_0", "l3_0", "gamma_0"))
        dq0 = tuple(self.value(n) for n in ("dl1_0", "dl2_0", "dl3_0", "dgamma_0"))
        for i, length in enumerate(q0[:3]):
            if not params.l_min <= length <= params.l_max:
                raise ValueError(f"l{i + 1}_0 = {length!r} m lies outside the stroke "
                                 f"[{params.l_min}, {params.l_max}] m")
        self.core = PlatformSimulator(params, settings, q0, dq0, t0=self.time)
        self._publish()

    def _publish(self) -> None:
        core = self.core
        pz, alpha, beta = core.pose()
        self.publish(self._output_vrs, (*core.y, pz, alpha, beta, *core.applied))
        self.set_value("end_stop_hits", core.end_stop_hits)

    def step_model(self, t: float, dt: float) -> None:
        core = self.core
        values = self._values
        core.set_inputs(tuple(values[vr] for vr in self._input_vrs), values[self._by_name["F_dist"]])
        core.step(dt)
        self._publish()
