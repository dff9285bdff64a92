"""FMI 2.0 co-simulation slave ``MotionReference``: a thin adapter over :mod:`controller_fmu.reference`.

Outputs the reference pose of the panel and its exact time derivatives; counts (and logs a warning for)
samples whose legs fall outside the stroke. pythonfmu finds the class by ``class <Name>(Fmi2Slave):``.
"""

from __future__ import annotations

from dataclasses import fields

from pythonfmu.enums import Fmi2Status

from controller_fmu.reference import (
    PROFILE_TABLE,
    ReferenceSettings,
    legs_outside_stroke,
    load_table,
    reference_pose,
    resolve_table_file,
)
from controller_fmu.variables import GEOMETRY, REFERENCE, REFERENCE_OUTPUTS
from fmu_support.slave import FdscSlave as Fmi2Slave
from plant_fmu.parameters import PlatformParameters


class MotionReference(Fmi2Slave):
    """Reference motion of the platform: sinusoids, smoothed steps or a CSV time table."""

    table = REFERENCE

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._output_vrs = [self._by_name[v.name] for v in REFERENCE_OUTPUTS]
        self.settings: ReferenceSettings | None = None
        self.geometry: PlatformParameters | None = None
        self.profile_table = None
        self.violations = 0
        self._outside = False

    def initialize_model(self) -> None:
        values = {f.name: self.value(f.name) for f in fields(ReferenceSettings)}
        self.settings = ReferenceSettings(**values)
        self.geometry = PlatformParameters(**{v.name: self.value(v.name) for v in GEOMETRY})
        self.profile_table = None
        if self.settings.profile == PROFILE_TABLE:
            self.profile_table = load_table(resolve_table_file(self.settings.table_file, self.resources))
        self.violations = 0
        self._outside = False
        self._publish(self.time)

    def _publish(self, t: float) -> None:
        pose = reference_pose(self.settings, t, self.profile_table)
        self.publish(self._output_vrs, pose)
        outside = legs_outside_stroke(self.geometry, pose)
        if outside:
            self.violations += 1
            if not self._outside:
                self.log(
                    f"reference pose at t = {t:.6g} s (pz = {pose[0]:.4g} m, alpha = {pose[1]:.4g} rad, "
                    f"beta = {pose[2]:.4g} rad) puts a leg outside [{self.geometry.l_min}, "
                    f"{self.geometry.l_max}] m",
                    Fmi2Status.warning,
                )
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
