"""FMI 2.0 co-simulation slave ``FuzzyDSCController``: a thin adapter over :class:`controller_fmu.dsc.DSCController`.

Direct feedthrough: outputs are evaluated from the current inputs when they are read; the DSC filter
advances once per communication step. pythonfmu finds the class by ``class <Name>(Fmi2Slave):``.
"""

from __future__ import annotations

import math

from controller_fmu.dsc import DSCController, DSCGains, reference_to_joint_space
from controller_fmu.fuzzy import (
    DELTA_GAMMA_DEFAULT,
    DELTA_L_DEFAULT,
    channels_from_values,
    fuzzy_parameter_table,
)
from fmu_support.slave import FdscSlave as Fmi2Slave
from plant_fmu.parameters import DESCRIPTIONS, ROBOT_FIELDS, UNITS, PlatformParameters

POSE_REF = (("pz_ref", "m", "Reference heave of the panel centre"),
            ("alpha_ref", "rad", "Reference roll"), ("beta_ref", "rad", "Reference pitch"),
            ("gamma_ref", "rad", "Reference yaw"),
            ("dpz_ref", "m/s", "Reference heave rate"), ("dalpha_ref", "rad/s", "Reference roll rate"),
            ("dbeta_ref", "rad/s", "Reference pitch rate"), ("dgamma_ref", "rad/s", "Reference yaw rate"))
MEASURED = (("l1", "m", "Measured length of piston 1"), ("l2", "m", "Measured length of piston 2"),
            ("l3", "m", "Measured length of piston 3"), ("gamma", "rad", "Measured yaw angle"),
            ("dl1", "m/s", "Measured rate of piston 1"), ("dl2", "m/s", "Measured rate of piston 2"),
            ("dl3", "m/s", "Measured rate of piston 3"), ("dgamma", "rad/s", "Measured yaw rate"))
COMMANDS = (("F1", "N"), ("F2", "N"), ("F3", "N"), ("tau_gamma", "N.m"))
ERRORS = (("e_l1", "m"), ("e_l2", "m"), ("e_l3", "m"), ("e_gamma", "rad"))
FEED_FORWARD = (("F_ff1", "N"), ("F_ff2", "N"), ("F_ff3", "N"), ("F_ff4", "N.m"))
GAINS = (("k1", "1/s", "DSC gain of the position error e1"), ("tau", "s", "DSC filter time constant"),
         ("k2", "1/s", "DSC gain of the velocity error e2"),
         ("rho", "1", "Bound of the unknown dynamics (robust term rho^2/(2 eps))"),
         ("eps", "1", "Young's-inequality constant of the robust term"))

_POSE_INPUTS = ("pz_ref", "alpha_ref", "beta_ref")
_ALL_INPUTS = tuple(n for n, _, _ in POSE_REF + MEASURED)
_JOINT_DEPENDENCIES = {
    **{f"e_l{i}": (*_POSE_INPUTS, f"l{i}") for i in (1, 2, 3)},
    **{f"F_ff{i}": (*_POSE_INPUTS, f"l{i}") for i in (1, 2, 3)},
    "e_gamma": ("gamma_ref", "gamma"), "F_ff4": ("gamma_ref", "gamma"),
}


class FuzzyDSCController(Fmi2Slave):
    """Dynamic Surface Control with a Sugeno fuzzy feed-forward for the 4-DOF platform."""

    author = "fdsc developers"
    description = ("DSC + Sugeno fuzzy feed-forward controller of the 4-DOF driving-simulator platform; "
                   "reference pose in, piston forces and yaw torque out (direct feedthrough)")
    version = "0.1.0"
    license = "MIT"
    output_dependencies = {
        **{n: _ALL_INPUTS for n, _ in COMMANDS},
        **{f"{n}_unsaturated": _ALL_INPUTS for n, _ in COMMANDS},
        **_JOINT_DEPENDENCIES,
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        robot = PlatformParameters()
        for name, unit, text in POSE_REF:
            self.declare(name, "Real", "input", 0.0, unit=unit, description=text)
        for name, unit, text in MEASURED:
            start = robot.l0 if name in ("l1", "l2", "l3") else 0.0
            self.declare(name, "Real", "input", start, unit=unit, description=text)
        for name, unit in COMMANDS:
            self.declare(name, "Real", "output", 0.0, unit=unit,
                         description=f"Command {name} after saturation to F_max/tau_max")
        for name, unit in COMMANDS:
            self.declare(f"{name}_unsaturated", "Real", "output", 0.0, unit=unit,
                         description=f"Command {name} before saturation")
        for name, unit in ERRORS:
            self.declare(name, "Real", "output", 0.0, unit=unit, description="Tracking error e1 = q - q_ref")
        for name, unit in FEED_FORWARD:
            self.declare(name, "Real", "output", 0.0, unit=unit, description="Fuzzy feed-forward part of the command")
        self.declare("use_fuzzy", "Boolean", "parameter", True,
                     description="true: Fuzzy-DSC, false: pure DSC")
        gains = DSCGains()
        for name, unit, text in GAINS:
            self.declare(name, "Real", "parameter", getattr(gains, name), unit=unit, description=text)
        self.declare("delta_l", "Real", "parameter", DELTA_L_DEFAULT, unit="m",
                     description="Membership breakpoint of the leg channels F1..F3")
        self.declare("delta_gamma", "Real", "parameter", DELTA_GAMMA_DEFAULT, unit="rad",
                     description="Membership breakpoint of the yaw channel F4")
        self._fuzzy_names = []
        for name, default, unit, text in fuzzy_parameter_table():
            self.declare(name, "Real", "parameter", default, unit=unit, description=text)
            self._fuzzy_names.append(name)
        self.declare("nominal_model", "Integer", "parameter", 0,
                     description="Controller's nominal model: 0 reduced small-angle model, 1 exact robot model")
        for name in ROBOT_FIELDS:
            self.declare(name, "Real", "parameter", float(getattr(robot, name)), unit=UNITS[name],
                         description=f"Nominal model: {DESCRIPTIONS[name][0].lower()}{DESCRIPTIONS[name][1:]}")
        self.declare("F_max", "Real", "parameter", 2000.0, unit="N", description="Saturation of each piston command")
        self.declare("tau_max", "Real", "parameter", 300.0, unit="N.m", description="Saturation of the yaw command")
        self._input_vrs = [self._by_name[n] for n in _ALL_INPUTS]
        self._output_vrs = [self._by_name[n] for n, _ in COMMANDS] + \
            [self._by_name[f"{n}_unsaturated"] for n, _ in COMMANDS] + \
            [self._by_name[n] for n, _ in ERRORS] + [self._by_name[n] for n, _ in FEED_FORWARD]
        self.core: DSCController | None = None
        self.params: PlatformParameters | None = None

    def initialize_model(self) -> None:
        self.params = PlatformParameters(**{n: self.value(n) for n in ROBOT_FIELDS}).without_person()
        gains = DSCGains(**{n: self.value(n) for n, _, _ in GAINS})
        channels = channels_from_values({n: self.value(n) for n in self._fuzzy_names},
                                        self.value("delta_l"), self.value("delta_gamma"))
        self.core = DSCController(self.params, gains, channels, use_fuzzy=bool(self.value("use_fuzzy")),
                                  nominal_model=int(self.value("nominal_model")),
                                  F_max=self.value("F_max"), tau_max=self.value("tau_max"))

    def refresh_outputs(self) -> None:
        values = self._values
        x = [values[vr] for vr in self._input_vrs]
        q_ref, dq_ref = reference_to_joint_space(self.params, x[0:4], x[4:8])
        out = self.core.evaluate(q_ref, dq_ref, x[8:12], x[12:16])
        self.publish(self._output_vrs, (*out.u, *out.u_unsaturated, *out.e1, *out.F_ff))

    def step_model(self, t: float, dt: float) -> None:
        if self._inputs_changed:
            self._inputs_changed = False
            self.refresh_outputs()
        before = self.core.get_state()
        self.core.advance(dt)
        x2d = self.core.get_state()["x2d"]
        if not all(math.isfinite(v) for v in x2d):
            self.core.set_state(before)
            raise ValueError(f"the DSC filter state would be {x2d!r}; the step is refused")
