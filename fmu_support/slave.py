"""Base class for the fdsc FMI 2.0 co-simulation slaves, on top of pythonfmu.

What it adds to pythonfmu (whose C++ layer turns every Python exception into fmi2Fatal and then destroys
the Python instance, so that a later call can crash the host):

* no exception ever leaves an FMI callback: errors are logged through the FMI logger with status
  fmi2Error and the offending variable's name and value; ``doStep`` then returns fmi2Discard;
* causality and variability are enforced (pythonfmu writes them but does not check them);
* non-finite values are refused on every Real input and parameter;
* units (``UnitDefinitions``), descriptions and output ``dependencies`` in the modelDescription;
* value storage in one list indexed by value reference (fast batched get/set);
* FMU state get/set and serialization that restore bit-identical trajectories.

A model subclasses :class:`FdscSlave`, declares its variables in ``__init__`` and implements
``initialize_model`` (parameters are final), ``step_model`` and optionally ``refresh_outputs``.
"""

from __future__ import annotations

import json
import math
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from fmu_support.variables import DEFAULT_EXPERIMENT, UNIT_BASES, FmuTable

_KINDS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}

INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED = (
    "instantiated",
    "initialization mode",
    "step mode",
    "terminated",
    "failed",
)

TIME_TOLERANCE = 1e-9
"""Relative mismatch allowed between the master's communication point and the FMU's own time [-]."""


MAX_COMMUNICATION_STEP = 10.0
"""The largest communication step every fdsc FMU accepts [s] (fdsc_instance.c's FDSC_MAX_STEP): a larger
one fails like a refused step (the state kept, the same message as the C layer), so that no doStep works
unbounded (VehicleManoeuvre took 29 s
for doStep(0, 1e4))."""


class _Unit:
    """Mixin writing ``unit`` (and ``declaredType``-free attributes) onto the type element of a variable."""

    unit: str | None = None

    def to_xml(self) -> Element:
        element = super().to_xml()  # type: ignore[misc]
        if self.unit:
            element[0].set("unit", self.unit)
        return element


class RealWithUnit(_Unit, Real):
    """pythonfmu Real that also writes its unit."""


class FdscSlave(Fmi2Slave):
    """Common FMI glue: variable table, mode machine, validation, logging, state and XML extras."""

    table: FmuTable | None = None
    """The model's variable table (fmu_support.variables): a subclass that sets it gets the table's author,
    description, version and license as class attributes (which pythonfmu writes into the
    modelDescription), and every instance declares its variables (:meth:`declare_table`) on creation."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        table = cls.__dict__.get("table")
        if table is not None:
            for attribute in ("author", "description", "version", "license"):
                setattr(cls, attribute, getattr(table, attribute))

    default_experiment = DefaultExperiment(**DEFAULT_EXPERIMENT)
    """The modelDescription's DefaultExperiment (pythonfmu reads this class attribute)."""

    @property
    def output_dependencies(self) -> dict[str, tuple[str, ...]]:
        """{output name: input names it depends on directly}; missing outputs depend on nothing."""
        return {} if self.table is None else self.table.output_dependencies()

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._values: list[Any] = []
        self._spec: list[
            tuple[str, str, str, str, str | None]
        ] = []  # name, kind, causality, variability, unit
        self._by_name: dict[str, int] = {}
        self._kinds: list[str] = []  # kind of every value reference (fast type checks)
        self._real_inputs: set[int] = set()  # value references settable in step mode without checks
        self._checked_get: list[int] = []  # the last value-reference list get_real found all Real
        self._checked_set: list[int] = []  # the last value-reference list set_real found all inputs
        self._invalid: dict[int, str] = {}  # value reference -> reason, for refused input values
        self._mode = INSTANTIATED
        self._failure = ""
        self.time = 0.0
        self._inputs_changed = True
        if self.table is not None:
            self.declare_table()

    # ---------------------------------------------------------------- declaration
    def declare(
        self,
        name: str,
        kind: str,
        causality: str,
        start: Any,
        *,
        unit: str | None = None,
        description: str = "",
        variability: str | None = None,
    ) -> int:
        """Register one FMI variable and return its value reference."""
        if variability is None:
            variability = {
                "parameter": "fixed",
                "input": "continuous" if kind == "Real" else "discrete",
                "output": "continuous" if kind == "Real" else "discrete",
                "local": "continuous",
            }[causality]
        if kind != "Real" and variability == "continuous":
            variability = "discrete"
        initial = None
        if causality == "output":
            initial = Fmi2Initial.exact
        cls = RealWithUnit if kind == "Real" else _KINDS[kind]
        vr = len(self._values)
        self._values.append(start)
        self._spec.append((name, kind, causality, variability, unit))
        self._kinds.append(kind)
        if kind == "Real" and causality == "input":
            self._real_inputs.add(vr)
        self._by_name[name] = vr
        variable = cls(
            name,
            causality=Fmi2Causality[causality],
            variability=Fmi2Variability[variability],
            description=description or None,
            initial=initial,
            getter=lambda vr=vr: self._values[vr],
        )
        if kind == "Real":
            variable.unit = unit
        self.register_variable(variable, nested=False)
        return vr

    def declare_table(self) -> None:
        """Declare every variable of :attr:`table`, in table order (value reference = position)."""
        assert self.table is not None
        for v in self.table.variables:
            self.declare(
                v.name,
                v.type,
                v.causality,
                v.start,
                unit=v.unit,
                description=v.description,
                variability=v.variability,
            )

    def value(self, name: str) -> Any:
        """Current value of the variable ``name``."""
        return self._values[self._by_name[name]]

    def set_value(self, name: str, value: Any) -> None:
        """Set an output or local variable from the model code."""
        self._values[self._by_name[name]] = value

    def publish(self, vrs: list[int], values: Any) -> None:
        """Write computed outputs, all or none: raises ValueError naming the first non-finite one."""
        values = tuple(values)
        if not math.isfinite(sum(values)):  # one check for the common case; the sum can also overflow
            for vr, v in zip(vrs, values):
                if not math.isfinite(v):
                    raise ValueError(
                        f"output {self._spec[vr][0]} would be {v!r}; the outputs keep their last values"
                    )
        store = self._values
        for vr, v in zip(vrs, values):
            store[vr] = v

    # ---------------------------------------------------------------- model hooks
    def initialize_model(self) -> None:
        """Called when initialization ends: validate parameters (raise ValueError) and set up the core."""

    def step_model(self, t: float, dt: float) -> None:
        """Advance the model from t to t + dt [s]; raise ValueError or ArithmeticError to reject the step."""
        raise NotImplementedError

    def refresh_outputs(self) -> None:
        """Recompute outputs that depend directly on inputs (called lazily before outputs are read)."""

    core: Any = None
    """The model's FMI-free core; when it has get_state/set_state, the FMU state includes it."""

    def model_state(self) -> dict[str, Any]:
        """Internal state beyond the FMI variables, JSON-serialisable (floats round-trip exactly)."""
        return {} if self.core is None else self.core.get_state()

    def step_snapshot(self) -> Any:
        """What :meth:`do_step` puts back when a step fails (the native layer does the same): by default
        :meth:`model_state`; a model whose state checks would refuse its own non-finite values overrides it."""
        return self.model_state()

    def restore_step_snapshot(self, snapshot: Any) -> None:
        """Put back what :meth:`step_snapshot` returned."""
        self.restore_model_state(snapshot)

    def restore_model_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`model_state` returned (building the core first if needed)."""
        if state and self.core is None:
            self.initialize_model()
        if state:
            self.core.set_state(state)

    # ---------------------------------------------------------------- logging helpers
    def _error(self, message: str) -> None:
        self.log(message, Fmi2Status.error)

    def _fail(self, message: str) -> None:
        """Put the instance into the failed state: every later doStep is refused with this message."""
        self._failure = message
        self._mode = FAILED
        self._error(message)

    # ---------------------------------------------------------------- FMI life cycle
    def setup_experiment(
        self, start_time: float, stop_time: float | None = None, tolerance: float | None = None
    ) -> None:
        try:
            if self._mode != INSTANTIATED:
                self._error(f"fmi2SetupExperiment is only allowed after instantiation, not in {self._mode}")
                return
            if not math.isfinite(start_time):
                self._fail(f"startTime must be finite, got {start_time!r}")
                return
            self.time = float(start_time)
        except Exception as exc:  # noqa: BLE001 - never let an exception reach pythonfmu
            self._fail(f"fmi2SetupExperiment failed: {exc}")

    def enter_initialization_mode(self) -> None:
        if self._mode != INSTANTIATED:
            self._error(f"fmi2EnterInitializationMode is not allowed in {self._mode}")
            return
        self._mode = INITIALIZATION

    def exit_initialization_mode(self) -> None:
        if self._mode != INITIALIZATION:
            self._error(f"fmi2ExitInitializationMode is not allowed in {self._mode}")
            return
        if self._invalid:
            self._fail("; ".join(self._invalid.values()))
            return
        try:
            self.initialize_model()
        except Exception as exc:  # noqa: BLE001
            self._fail(f"initialization of {self.instance_name} failed: {exc}")
            return
        self._mode = STEPPING
        self._inputs_changed = True
        self._refresh()

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._mode != STEPPING:
            reason = f": {self._failure}" if self._mode == FAILED else ""
            self._error(f"fmi2DoStep is not allowed in {self._mode}{reason}")
            return False
        if not (math.isfinite(step_size) and step_size > 0.0):
            self._error(f"communication step size must be > 0 s and finite, got {step_size!r}")
            return False
        if not (
            math.isfinite(current_time)
            and abs(current_time - self.time) <= TIME_TOLERANCE * max(1.0, abs(self.time))
        ):
            self._error(f"doStep at t = {current_time!r} s does not continue the FMU's time {self.time!r} s")
            return False
        if self._invalid:
            self._error("; ".join(self._invalid.values()))
            return False
        values = list(self._values)
        inputs_changed = self._inputs_changed
        snapshot = self.step_snapshot()
        try:
            if step_size > MAX_COMMUNICATION_STEP:
                raise ValueError(
                    f"communication step size must be at most {MAX_COMMUNICATION_STEP!r} s (the largest this "
                    "FMU accepts, so that a step returns within a second)"
                )
            self.step_model(current_time, step_size)
        except Exception as exc:  # noqa: BLE001
            # a refused step leaves the FMU as it was: outputs, and the model's state (the core may have
            # advanced before a later part of the step, such as publishing the outputs, refused it)
            self._values = values
            self._inputs_changed = inputs_changed
            try:
                self.restore_step_snapshot(snapshot)
            except Exception as restore_exc:  # noqa: BLE001
                self._fail(
                    f"step from t = {current_time!r} s failed ({exc}) and the state could not be "
                    f"restored: {restore_exc}"
                )
                return False
            self._error(f"step from t = {current_time!r} s by {step_size!r} s failed: {exc}")
            return False
        self.time = current_time + step_size
        self._inputs_changed = True
        return True

    def terminate(self) -> None:
        self._mode = TERMINATED

    # ---------------------------------------------------------------- get / set
    def _refresh(self) -> None:
        if self._mode == INITIALIZATION:
            # parameters may still change: outputs come from a provisional model, rebuilt at exit
            try:
                self.initialize_model()
                self.refresh_outputs()
            except Exception as exc:  # noqa: BLE001
                self._error(f"computing the initial outputs of {self.instance_name} failed: {exc}")
        elif self._inputs_changed and self._mode == STEPPING:
            self._inputs_changed = False
            try:
                self.refresh_outputs()
            except Exception as exc:  # noqa: BLE001
                self._error(f"computing the outputs of {self.instance_name} failed: {exc}")

    def _get(self, vrs: list[int], kind: str, convert: Any) -> list[Any]:
        self._refresh()
        values = self._values
        spec = self._spec
        out = []
        for vr in vrs:
            if 0 <= vr < len(spec) and spec[vr][1] == kind:
                out.append(convert(values[vr]))
            else:
                self._error(f"value reference {vr} is not a {kind} variable of {self.modelName}")
                out.append(convert(_ZERO[kind]))
        return out

    def get_real(self, vrs: list[int]) -> list[float]:
        self._refresh()
        values = self._values
        if vrs == self._checked_get:  # fast path: a master asks for the same Real outputs at every step
            return [values[vr] for vr in vrs]
        kinds = self._kinds
        try:
            out = [values[vr] for vr in vrs if kinds[vr] == "Real"]
        except (IndexError, TypeError):
            out = []
        if len(out) == len(vrs):
            self._checked_get = list(vrs)
            return out
        return self._get(vrs, "Real", float)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get(vrs, "Integer", int)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get(vrs, "Boolean", bool)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get(vrs, "String", str)

    def _set(self, vrs: list[int], values: list[Any], kind: str) -> None:
        spec = self._spec
        mode = self._mode
        for vr, value in zip(vrs, values):
            if not 0 <= vr < len(spec) or spec[vr][1] != kind:
                self._error(f"value reference {vr} is not a {kind} variable of {self.modelName}")
                continue
            name, _, causality, variability, unit = spec[vr]
            if causality in ("output", "local"):
                self._error(f"{name} is an {causality} and cannot be set")
                continue
            if mode == TERMINATED:
                self._error(f"cannot set {name} after fmi2Terminate")
                continue
            if (
                causality == "parameter"
                and variability == "fixed"
                and mode not in (INSTANTIATED, INITIALIZATION)
            ):
                self._error(f"{name} is a fixed parameter and cannot be set in {mode}")
                continue
            if kind == "Real" and not math.isfinite(value):
                self._invalid[vr] = (
                    f"{name} = {value!r} {unit or ''} refused: the value must be finite".replace("  ", " ")
                )
                self._error(self._invalid[vr])
                continue
            if kind == "Integer" and not -(2**31) <= value <= 2**31 - 1:
                # pythonfmu hands over a C int, so only a Python host calling the slave directly gets here
                self._invalid[vr] = f"{name} = {value!r} refused: outside the FMI Integer range (32 bits)"
                self._error(self._invalid[vr])
                continue
            self._invalid.pop(vr, None)
            if causality == "parameter" and mode == STEPPING:
                if not self.accept_tunable(name, value):
                    continue
            self._values[vr] = value
            if causality == "input":
                self._inputs_changed = True

    def accept_tunable(self, name: str, value: Any) -> bool:
        """Hook for a tunable parameter changed during stepping; return False (after logging) to refuse."""
        return True

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if self._mode == STEPPING and not self._invalid and math.isfinite(sum(values)):
            # fast path: the same inputs as last time (checked then), all values finite
            if vrs == self._checked_set or all(vr in self._real_inputs for vr in vrs):
                self._checked_set = list(vrs)
                store = self._values
                for vr, v in zip(vrs, values):
                    store[vr] = v
                self._inputs_changed = True
                return
        self._set(vrs, values, "Real")

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(vrs, values, "Integer")

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(vrs, values, "Boolean")

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set(vrs, values, "String")

    # ---------------------------------------------------------------- state
    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            return {
                "values": list(self._values),
                "mode": self._mode,
                "time": self.time,
                "failure": self._failure,
                "invalid": {str(k): v for k, v in self._invalid.items()},
                "inputs_changed": self._inputs_changed,
                "model": self.model_state(),
            }
        except Exception as exc:  # noqa: BLE001
            self._error(f"fmi2GetFMUstate failed: {exc}")
            return {}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            if not state or len(state.get("values", ())) != len(self._values):
                self._error("fmi2SetFMUstate: the state does not belong to this FMU")
                return
            self._values = list(state["values"])
            self._mode = state["mode"]
            self.time = state["time"]
            self._failure = state["failure"]
            self._invalid = {int(k): v for k, v in state["invalid"].items()}
            self._inputs_changed = state["inputs_changed"]
            self.restore_model_state(state["model"])
        except Exception as exc:  # noqa: BLE001
            self._error(f"fmi2SetFMUstate failed: {exc}")

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(state, allow_nan=False).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        try:
            return json.loads(data.decode("utf-8"))
        except Exception:  # noqa: BLE001
            return {}

    # ---------------------------------------------------------------- XML
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        root = super().to_xml(model_options or {})
        units = sorted({unit for (_, kind, _, _, unit) in self._spec if kind == "Real" and unit})
        if units:
            definitions = Element("UnitDefinitions")
            for unit in units:
                element = SubElement(definitions, "Unit", name=unit)
                bases = UNIT_BASES.get(unit)
                if bases is None:
                    raise ValueError(f"unit {unit!r} has no SI definition in fmu_support.slave.UNIT_BASES")
                if bases:
                    SubElement(element, "BaseUnit", {k: str(v) for k, v in bases.items()})
            position = list(root).index(root.find("CoSimulation")) + 1
            root.insert(position, definitions)
        outputs = root.find("ModelStructure/Outputs")
        if outputs is not None:
            for unknown in outputs:
                vr = int(unknown.get("index")) - 1
                name = self._spec[vr][0]
                inputs = self.output_dependencies.get(name, ())
                unknown.set("dependencies", " ".join(str(self._by_name[i] + 1) for i in inputs))
                if inputs:
                    unknown.set("dependenciesKind", " ".join("dependent" for _ in inputs))
        return root


_ZERO = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}
