"""FMI 2.0 co-simulation slave ``FuzzyDSCController``: a thin adapter over :class:`controller_fmu.dsc.DSCController`.

Direct feedthrough: outputs are evaluated from the current inputs when they are read; the DSC filter
advances once per communication step. The variables come from :data:`controller_fmu.variables.CONTROLLER`.
pythonfmu finds the class by ``class <Name>(Fmi2Slave):``.
"""

from __future__ import annotations

import math
from typing import Any

from controller_fmu.dsc import DSCController, DSCGains, reference_to_joint_space
from controller_fmu.fuzzy import channels_from_values
from controller_fmu.observer_dsc import ObserverGains, make_controller
from controller_fmu.variables import (
    CONTROLLER,
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    FUZZY,
    GAINS,
    LOAD_ESTIMATE,
)
from fmu_support.slave import FdscSlave as Fmi2Slave
from plant_fmu.parameters import ROBOT_FIELDS, PlatformParameters


class FuzzyDSCController(Fmi2Slave):
    """Dynamic Surface Control with a Sugeno fuzzy feed-forward for the 4-DOF platform."""

    table = CONTROLLER

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._fuzzy_names = [v.name for v in FUZZY]
        self._input_vrs = [self._by_name[v.name] for v in CONTROLLER_INPUTS]
        self._output_vrs = [self._by_name[v.name] for v in CONTROLLER_OUTPUTS + LOAD_ESTIMATE]
        self.core: DSCController | None = None
        self.params: PlatformParameters | None = None

    def initialize_model(self) -> None:
        self.params = PlatformParameters(**{n: self.value(n) for n in ROBOT_FIELDS}).without_person()
        gains = DSCGains(**{v.name: self.value(v.name) for v in GAINS})
        channels = channels_from_values(
            {n: self.value(n) for n in self._fuzzy_names}, self.value("delta_l"), self.value("delta_gamma")
        )
        observer = ObserverGains(self.value("observer_bandwidth_l"), self.value("observer_bandwidth_gamma"))
        self.core = make_controller(
            self.params,
            gains,
            channels,
            use_fuzzy=bool(self.value("use_fuzzy")),
            nominal_model=int(self.value("nominal_model")),
            F_max=self.value("F_max"),
            tau_max=self.value("tau_max"),
            control_law=int(self.value("control_law")),
            observer=observer,
        )

    def refresh_outputs(self) -> None:
        values = self._values
        x = [values[vr] for vr in self._input_vrs]
        q_ref, dq_ref = reference_to_joint_space(self.params, x[0:4], x[4:8])
        out = self.core.evaluate(q_ref, dq_ref, x[8:12], x[12:16])
        d_hat = getattr(out, "d_hat", (0.0, 0.0, 0.0, 0.0))
        self.publish(self._output_vrs, (*out.u, *out.u_unsaturated, *out.e1, *out.F_ff, *d_hat))

    def step_model(self, t: float, dt: float) -> None:
        if self._inputs_changed:
            self._inputs_changed = False
            self.refresh_outputs()
        self.core.advance(dt)
        after = self.core.get_state()
        for key in ("x2d", "z"):  # the DSC filter; the observer (control_law = 1)
            values = after.get(key, ())
            if not all(math.isfinite(v) for v in values):  # do_step puts the state back
                raise ValueError(f"the controller state {key} would be {values!r}; the step is refused")

    def step_snapshot(self) -> Any:
        """The law's state as it is: a non-finite pending observer update must not stop the restore."""
        return None if self.core is None else self.core.snapshot()

    def restore_step_snapshot(self, snapshot: Any) -> None:
        if snapshot is not None and self.core is not None:
            self.core.restore(snapshot)
