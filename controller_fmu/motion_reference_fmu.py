"""FMI 2.0 co-simulation slave ``MotionReference``: a thin adapter over :mod:`controller_fmu.reference`.

Outputs the reference pose of the panel and its exact time derivatives; counts (and logs a warning for)
samples whose legs fall outside the stroke. pythonfmu finds the class by ``class <Name>(Fmi2Slave):``.
"""

from __future__ import annotations

import os
from dataclasses import fields

from pythonfmu.enums import Fmi2Status

from controller_fmu.reference import (
    PROFILE_TABLE,
    ReferenceSettings,
    legs_outside_stroke,
    load_table,
    reference_pose,
)
from fmu_support.slave import FdscSlave as Fmi2Slave
from plant_fmu.parameters import DESCRIPTIONS, UNITS, PlatformParameters

OUTPUTS = (("pz_ref", "m", "Reference heave of the panel centre"), ("alpha_ref", "rad", "Reference roll"),
           ("beta_ref", "rad", "Reference pitch"), ("gamma_ref", "rad", "Reference yaw"),
           ("dpz_ref", "m/s", "Reference heave rate"), ("dalpha_ref", "rad/s", "Reference roll rate"),
           ("dbeta_ref", "rad/s", "Reference pitch rate"), ("dgamma_ref", "rad/s", "Reference yaw rate"))
SETTING_UNITS = {"pz_amplitude": "m", "alpha_amplitude": "rad", "beta_amplitude": "rad",
                 "gamma_amplitude": "rad", "pz_frequency": "Hz", "alpha_frequency": "Hz",
                 "beta_frequency": "Hz", "gamma_frequency": "Hz", "ramp_time": "s", "step_period": "s",
                 "step_transition": "s"}
SETTING_TEXT = {"ramp_time": "Time constant t_r of the start-up factor 1 - exp(-(t/t_r)^2) (profile 0)",
                "step_period": "Time between two steps (profile 1)",
                "step_transition": "Duration of the smooth blend of each step (profile 1)"}
GEOMETRY = ("a", "l0", "l_min", "l_max")


class MotionReference(Fmi2Slave):
    """Reference motion of the platform: sinusoids, smoothed steps or a CSV time table."""

    author = "fdsc developers"
    description = "Reference pose (heave, roll, pitch, yaw) and its rates for the 4-DOF platform"
    version = "0.1.0"
    license = "MIT"
    output_dependencies: dict = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, unit, text in OUTPUTS:
            self.declare(name, "Real", "output", 0.0, unit=unit, description=text)
        self.declare("workspace_violations", "Integer", "output", 0,
                     description="Number of output samples whose legs fall outside [l_min, l_max]")
        settings = ReferenceSettings()
        self.declare("profile", "Integer", "parameter", settings.profile,
                     description="0 sinusoids (paper-like), 1 smoothed steps, 2 CSV time table")
        for f in fields(ReferenceSettings):
            if f.name in ("profile", "table_file"):
                continue
            text = SETTING_TEXT.get(f.name) or f"{f.name.replace('_', ' ').capitalize()} of the sinusoids/steps"
            self.declare(f.name, "Real", "parameter", float(getattr(settings, f.name)),
                         unit=SETTING_UNITS[f.name], description=text)
        self.declare("table_file", "String", "parameter", "",
                     description="CSV file with columns time,pz,alpha,beta,gamma (profile 2); relative "
                                 "paths are taken from the working directory")
        robot = PlatformParameters()
        for name in GEOMETRY:
            self.declare(name, "Real", "parameter", float(getattr(robot, name)), unit=UNITS[name],
                         description=DESCRIPTIONS[name])
        self._output_vrs = [self._by_name[n] for n, _, _ in OUTPUTS]
        self.settings: ReferenceSettings | None = None
        self.geometry: PlatformParameters | None = None
        self.table = None
        self.violations = 0
        self._outside = False

    def initialize_model(self) -> None:
        values = {f.name: self.value(f.name) for f in fields(ReferenceSettings)}
        self.settings = ReferenceSettings(**values)
        self.geometry = PlatformParameters(**{n: self.value(n) for n in GEOMETRY})
        self.table = None
        if self.settings.profile == PROFILE_TABLE:
            self.table = load_table(os.path.expanduser(self.settings.table_file))
        self.violations = 0
        self._outside = False
        self._publish(self.time)

    def _publish(self, t: float) -> None:
        pose = reference_pose(self.settings, t, self.table)
        self.publish(self._output_vrs, pose)
        outside = legs_outside_stroke(self.geometry, pose)
        if outside:
            self.violations += 1
            if not self._outside:
                self.log(f"reference pose at t = {t:.6g} s (pz = {pose[0]:.4g} m, alpha = {pose[1]:.4g} rad, "
                         f"beta = {pose[2]:.4g} rad) puts a leg outside [{self.geometry.l_min}, "
                         f"{self.geometry.l_max}] m", Fmi2Status.warning)
        self._outside = outside
        self.set_value("workspace_violations", self.violations)

    def step_model(self, t: float, dt: float) -> None:
        self._publish(t + dt)

    def model_state(self) -> dict:
        return {"violations": self.violations, "outside": self._outside}

    def restore_model_state(self, state: dict) -> None:
        if state and self.settings is None:
            self.initialize_model()
        if state:
            self.violations = int(state["violations"])
            self._outside = bool(state["outside"])
