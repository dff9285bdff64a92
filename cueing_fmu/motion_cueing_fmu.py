"""FMI 2.0 co-simulation slave ``MotionCueing``: a thin adapter over :class:`cueing_fmu.washout.CueingCore`.

No direct feedthrough: doStep advances the filters with the inputs held over the step, the outputs are
the references at the end of the step. pythonfmu finds the class by ``class <Name>(Fmi2Slave):``.
"""

from __future__ import annotations

from dataclasses import fields

from cueing_fmu.variables import FLAGS, HEAD_INPUTS, MOTION_CUEING, PREVIEW_INPUTS, REAL_OUTPUTS
from cueing_fmu.washout import CueingCore, CueingSettings
from fmu_support.slave import FdscSlave as Fmi2Slave


class MotionCueing(Fmi2Slave):
    """Washout filters from the vehicle's head signals to the platform's reference pose."""

    table = MOTION_CUEING

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._input_vrs = [self._by_name[v.name] for v in HEAD_INPUTS]
        self._preview_vrs = [self._by_name[v.name] for v in PREVIEW_INPUTS]
        self._output_vrs = [self._by_name[v.name] for v in REAL_OUTPUTS]
        self._flag_names = [v.name for v in FLAGS]
        self.core: CueingCore | None = None
        self._key: CueingSettings | None = None

    def initialize_model(self) -> None:
        values = {f.name: self.value(f.name) for f in fields(CueingSettings)}
        values["use_preview"] = bool(values["use_preview"])
        settings = CueingSettings(**values)
        if self.core is None or settings != self._key or self.core.time != 0.0:
            self.core = CueingCore(settings)
            self._key = settings
        self._publish()

    def _publish(self) -> None:
        self.publish(self._output_vrs, self.core.outputs())
        for name, flag in zip(self._flag_names, self.core.flags()):
            self.set_value(name, bool(flag))

    def step_model(self, t: float, dt: float) -> None:
        values = self._values
        inputs = [values[vr] for vr in self._input_vrs]
        preview = [values[vr] for vr in self._preview_vrs]
        before = self.core.get_state()
        try:
            self.core.step(inputs, preview, dt)
            self._publish()
        except (ValueError, ArithmeticError):
            self.core.set_state(before)
            raise
        if not all(v == v and abs(v) != float("inf") for v in self.core.outputs()):
            self.core.set_state(before)
            raise ValueError("the cueing state became non-finite; the step is refused")

    def restore_model_state(self, state: dict) -> None:
        if state and self.core is None:
            self.initialize_model()
        if state:
            self.core.set_state(state)
