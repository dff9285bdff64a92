"""One FMU instance driven through fmpy: extraction, checked FMI calls, batched transfers, states, clean-up.

:class:`FmuInstance` holds what does not depend on the FMI version (the log buffer, status checks, timers,
typed parameter setting, the extraction folder); :class:`Fmi2Instance` is the FMI 2.0 co-simulation
flavour over fmpy's ``FMU2Slave``, :class:`Fmi3Instance` the FMI 3.0 one over ``FMU3Slave``.
:func:`open_instance` picks the class from the FMU's ``fmiVersion`` (:data:`INSTANCE_TYPES`); the master's run
loop does not depend on the version (systems may mix both): it only calls the methods below.

The hot path is :meth:`FmuInstance.do_step` and :meth:`FmuInstance.transfer`: raw ctypes calls on
preallocated :class:`Port` buffers, one batched get or set per variable type. :meth:`native_handles` gives
a compiled stepping loop what it needs to make the same calls without Python.
"""

from __future__ import annotations

import ctypes
import logging
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2StepFinishedTYPE,
)
from fmpy.fmi3 import FMU3Slave

from .errors import MasterError, SystemDefinitionError
from .fmi_logger import logger_callback
from .fmu_check import binary_member, check_binary_file, identifier_problem
from .fmu_info import FmuInfo, FmuVariable, convert_value, read_fmu_info, setting_problem
from .ssp.archive import extract_archive

FMU_LOG = logging.getLogger("cosim.fmu")
"""Where the FMUs' own log messages go (level from the FMI status: ok -> DEBUG, warning -> WARNING ...)."""

STATUS_NAMES = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
_LOG_LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING}
NOT_INSTANTIATED, INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED = (
    "not instantiated",
    "instantiated",
    "initialization mode",
    "step mode",
    "terminated",
    "failed",
)
"""The FMI 2.0 / 3.0 co-simulation states the master tracks (FMI 2.0: slaveInitialized is step mode; an
fmi2Error or fmi3Error makes the instance failed: only a reset or fmi2FreeInstance may follow)."""
_CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}
_DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32}


class Port:
    """A preallocated buffer for one batched get or set: one instance, one variable type, one direction.

    ``view`` is a numpy view of ``values`` that the couplings and the recorder read and write in place.
    """

    __slots__ = ("type", "names", "size", "value_references", "values", "view", "function", "call")

    def __init__(
        self,
        type_name: str,
        names: list[str],
        value_references: list[int],
        function: Any,
        call: str,
        ctype: Any = None,
        dtype: Any = None,
    ) -> None:
        ctype = _CTYPES[type_name] if ctype is None else ctype
        self.type = type_name
        self.names = list(names)
        self.size = len(value_references)
        self.value_references = (ctypes.c_uint * max(1, self.size))(*value_references)
        self.values = (ctype * max(1, self.size))()
        self.view = np.frombuffer(self.values, dtype=_DTYPES[type_name] if dtype is None else dtype)[
            : self.size
        ]
        self.function = function
        self.call = call


class FmuInstance:
    """An FMU extracted and loaded under an instance name, with its log buffer and timers.

    ``max_messages`` bounds the log buffer (None: keep every message). ``extracted``: use this folder
    (already holding the extracted FMU) instead of extracting into a private one; it is then not removed.
    """

    fmi_version: ClassVar[str] = ""
    prefix: ClassVar[str] = ""
    """Prefix of the FMI function names in messages (``fmi2``, ``fmi3``)."""
    setters: ClassVar[dict[str, str]] = {}
    """fmpy's high-level setter per variable type (the method name on :attr:`slave`)."""
    slave: Any
    """fmpy's FMU object (``FMU2Slave``, ``FMU3Slave``)."""
    _handle: Any = None
    """The FMI instance handle (``fmi2Component``, ``fmi3Instance``) while instantiated."""

    def __init__(
        self,
        path: Path | str,
        name: str,
        *,
        info: FmuInfo | None = None,
        extracted: Path | str | None = None,
        max_messages: int | None = 200,
    ) -> None:
        self.name = name
        self.path = Path(path)
        self.info = info if info is not None else read_fmu_info(self.path, name)
        if self.info.model_identifier is None:
            raise SystemDefinitionError(
                f"FMU {self.path} of component {name!r} has no co-simulation interface"
            )
        self.messages: list[tuple[int, str]] = []
        self.max_messages = max_messages
        self.error_logged = False
        self.error_flag = ctypes.c_int(0)  # error_logged for a compiled loop (cosim.native_loop) to read
        self.instantiated = False
        self.mode = NOT_INSTANTIATED
        """Where the instance is in the FMI state machine: the clean-up terminates only from step mode."""
        self.fatal = False
        self.step_time = 0.0
        self.io_time = 0.0
        self.owns_folder = extracted is None
        safe = name if identifier_problem(name) is None else "component"
        self.unzip_dir = tempfile.mkdtemp(prefix=f"fdsc_{safe}_") if extracted is None else str(extracted)
        try:
            if self.owns_folder:
                extract_archive(self.path, Path(self.unzip_dir), kind="FMU")
            check_binary_file(
                Path(self.unzip_dir) / binary_member(self.info.fmi_version, self.info.model_identifier),
                self.info.fmi_version,
                f"FMU {self.path} of component {name!r}",
            )
            self._load()
        except Exception:
            self._remove_folder()
            raise

    # ------------------------------------------------------------------ FMI-version specific
    def _load(self) -> None:
        """Load the binary (no instance yet)."""
        raise NotImplementedError

    def _instantiate(self, logging_on: bool) -> None:
        raise NotImplementedError

    def _reset(self, t: float) -> None:
        self.call(f"{self.prefix}Reset", t, self.slave.reset)

    def _setter(self, type_name: str) -> Callable[[list[int], list[Any]], Any] | None:
        """fmpy's high-level setter of one type (None: not settable through this instance)."""
        name = self.setters.get(type_name)
        return None if name is None else getattr(self.slave, name)

    def enter_initialization(self, start_time: float, stop_time: float | None) -> None:
        """Set up the experiment and enter initialization mode."""
        self._enter_initialization(start_time, stop_time)
        self.mode = INITIALIZATION

    def exit_initialization(self, t: float) -> None:
        """Leave initialization mode: step mode (FMI 2.0: slaveInitialized)."""
        self._exit_initialization(t)
        self.mode = STEPPING

    def _enter_initialization(self, start_time: float, stop_time: float | None) -> None:
        raise NotImplementedError

    def _exit_initialization(self, t: float) -> None:
        raise NotImplementedError

    def make_port(self, type_name: str, names: list[str], direction: str) -> Port:
        """A buffer to ``"get"`` or ``"set"`` the variables ``names`` (all of type ``type_name``)."""
        raise NotImplementedError

    def transfer(self, ports: Iterable[Port], t: float) -> None:
        """Get or set the ports' values (one batched call per port), checked and timed."""
        raise NotImplementedError

    def do_step(self, t: float, step: float) -> None:
        """Advance from communication point ``t`` by ``step`` [s], checked and timed."""
        raise NotImplementedError

    def save_state(self, t: float) -> bytes:
        """The serialized FMU state."""
        raise NotImplementedError

    def restore_state(self, blob: bytes, t: float) -> None:
        raise NotImplementedError

    def _terminate(self) -> None:
        self.slave.terminate()

    def _free(self) -> None:
        """Free the instance (when instantiated) and unload the binary."""
        if self.instantiated:
            self.slave.freeInstance()
        else:
            self.slave.freeLibrary()
        self._handle = None

    def native_handles(self) -> dict[str, int]:
        """Addresses of the instance handle and the FMI functions, for a compiled stepping loop."""
        raise NotImplementedError

    # ------------------------------------------------------------------ logging
    def _on_log(self, env: Any, instance_name: bytes, status: int, category: bytes, message: bytes) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append((status, text))
        if self.max_messages is not None and len(self.messages) > self.max_messages:
            del self.messages[: self.max_messages // 2]
        if status >= 3:
            self.error_logged = True
            self.error_flag.value = 1
        FMU_LOG.log(_LOG_LEVELS.get(status, logging.ERROR), "[%s] %s", self.name, text)

    def log_text(self, last: int = 5) -> str:
        """The FMU's most recent log messages, newest last."""
        return " | ".join(text.strip() for _, text in self.messages[-last:])

    def errors(self) -> str:
        """Every buffered message logged with status error or worse, joined."""
        return " | ".join(text for status, text in self.messages if status >= 3)

    # ------------------------------------------------------------------ checked calls
    def variable(self, name: str) -> FmuVariable:
        """The variable ``name`` of this FMU, or a clear error listing close names."""
        return self.info.variable(name, self.name)

    def check(self, status: int, call: str, t: float | None) -> None:
        """Raise :class:`MasterError` for a status worse than warning or a logged error."""
        if status > 1 or self.error_logged:
            if status == 4:
                self.fatal = True
            if status >= 3:  # after fmi2Error/fmi3Error only a reset or freeing the instance is allowed
                self.mode = FAILED
            what = STATUS_NAMES.get(status, str(status)) if status > 1 else "ok, but it logged an error"
            when = "" if t is None else f" at t = {t:.9g} s"
            text = self.log_text()
            raise MasterError(
                f"{self.name}: {call} returned {what}{when}: {text or 'no log message'}",
                instance=self.name,
                call=call,
                time=t,
                log_text=text,
            )

    def call(self, call: str, t: float | None, function: Callable[[], Any]) -> None:
        """Run an fmpy high-level call, turning its exception into a :class:`MasterError`."""
        try:
            function()
        except FMICallException as exc:
            self.check(exc.status, call, t)
        self.check(0, call, t)

    def begin(self, t: float, logging_on: bool = True) -> None:
        """Start a run: instantiate (or reset a kept instance), with an empty log and zeroed timers."""
        self.messages.clear()
        self.error_logged = False
        self.error_flag.value = 0
        self.step_time = self.io_time = 0.0
        if self.instantiated:
            self._reset(t)
            self.mode = INSTANTIATED
        else:
            self.instantiate(logging_on, t)

    def instantiate(self, logging_on: bool = True, t: float | None = None, check: bool = True) -> None:
        """Instantiate (checked unless ``check`` is False: test helpers look at the log themselves)."""
        self._instantiate(logging_on)
        self.instantiated = True
        self.mode = INSTANTIATED
        if check:
            self.check(0, f"{self.prefix}Instantiate", t)

    def set_values(self, values: Mapping[str, Any], t: float | None) -> None:
        """Set named start/parameter values, converted to each variable's type."""
        for name, value in values.items():
            variable = self.variable(name)
            full = f"{self.name}.{name}"
            problem = setting_problem(variable, full)
            setter = self._setter(variable.type)
            if problem is None and setter is None:
                problem = f"{full} has type {variable.type}, which the master does not set"
            if problem is not None:
                raise SystemDefinitionError(problem)
            converted = convert_value(value, variable.type, full)
            vr = variable.value_reference
            self.call(
                f"{self.prefix}Set{variable.fmi_type or variable.type}({name})",
                t,
                lambda setter=setter, vr=vr, converted=converted: setter([vr], [converted]),  # type: ignore[misc]
            )

    def terminate(self) -> None:
        """Terminate but keep the instance for a reset (a failure here shows at the next reset), once, and
        only from step mode: FMI 2.0 and 3.0 allow no terminate from the instantiated state, initialization
        mode or after an error status (then only a reset or freeing the instance)."""
        if self.instantiated and self.mode == STEPPING:
            self.mode = TERMINATED
            try:
                self._terminate()
            except Exception:  # noqa: BLE001 - the next reset reports a broken instance
                pass

    def close(self) -> None:
        """Terminate (from step mode, see :meth:`terminate`), free the instance and remove the extracted
        files."""
        try:
            if not self.fatal:
                self.terminate()
            self._free()
        finally:
            self.instantiated = False
            self.mode = NOT_INSTANTIATED
            self._remove_folder()

    def _remove_folder(self) -> None:
        if self.owns_folder:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Fmi2Instance(FmuInstance):
    """An FMI 2.0 co-simulation instance over fmpy's ``FMU2Slave`` (``slave``), called through raw ctypes
    functions on the hot path."""

    fmi_version = "2.0"
    prefix = "fmi2"
    setters = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean", "String": "setString"}

    def _load(self) -> None:
        self.slave = FMU2Slave(
            guid=self.info.guid,
            unzipDirectory=self.unzip_dir,
            modelIdentifier=self.info.model_identifier,
            instanceName=self.name,
        )
        # the instance's own callbacks: fmpy's variadic logger proxy is process-global, so it is not used
        # (messages arrive unformatted, which is what pythonfmu sends anyway)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = logger_callback(self._on_log)  # also native FMUs' "%s" messages
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks.stepFinished = fmi2StepFinishedTYPE()
        self.functions = self.slave._functions
        self.do_step_function = self.functions["fmi2DoStep"]

    def _instantiate(self, logging_on: bool) -> None:
        self.slave.instantiate(loggingOn=logging_on, callbacks=self.callbacks)
        self._handle = self.slave.component

    def _enter_initialization(self, start_time: float, stop_time: float | None) -> None:
        slave = self.slave
        self.call(
            "fmi2SetupExperiment",
            start_time,
            lambda: slave.setupExperiment(startTime=start_time, stopTime=stop_time),
        )
        self.call("fmi2EnterInitializationMode", start_time, slave.enterInitializationMode)

    def _exit_initialization(self, t: float) -> None:
        self.call("fmi2ExitInitializationMode", t, self.slave.exitInitializationMode)

    def make_port(self, type_name: str, names: list[str], direction: str) -> Port:
        if direction not in ("get", "set"):
            raise ValueError(f"direction must be 'get' or 'set', got {direction!r}")
        call = f"fmi2{direction.capitalize()}{type_name}"
        vrs = [self.info.variables[name].value_reference for name in names]
        return Port(type_name, names, vrs, self.functions[call], call)

    def transfer(self, ports: Iterable[Port], t: float) -> None:
        started = time.perf_counter()
        component = self._handle
        for port in ports:
            status = port.function(component, port.value_references, port.size, port.values)
            if status > 1 or self.error_logged:
                self.check(status, port.call, t)
        self.io_time += time.perf_counter() - started

    def do_step(self, t: float, step: float) -> None:
        started = time.perf_counter()
        status = self.do_step_function(self._handle, t, step, 1)
        self.step_time += time.perf_counter() - started
        if status > 1 or self.error_logged:
            self.check(status, "fmi2DoStep", t)

    def save_state(self, t: float) -> bytes:
        state = self.slave.getFMUstate()
        try:
            blob = bytes(self.slave.serializeFMUstate(state))
        finally:
            self.slave.freeFMUstate(state)
        self.check(0, "fmi2SerializeFMUstate", t)
        return blob

    def restore_state(self, blob: bytes, t: float) -> None:
        state = self.slave.deSerializeFMUstate(blob)
        self.slave.setFMUstate(state)
        self.slave.freeFMUstate(state)
        self.check(0, "fmi2SetFMUstate", t)

    def native_handles(self) -> dict[str, int]:
        return _native_handles(
            self, ("GetReal", "SetReal", "GetInteger", "SetInteger", "GetBoolean", "SetBoolean")
        )


_FMI3_NAMES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
_FMI3_CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int32, "Boolean": ctypes.c_bool}
_FMI3_DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_}


class Fmi3Instance(FmuInstance):
    """An FMI 3.0 co-simulation instance over fmpy's ``FMU3Slave`` (``slave``): the same methods as
    :class:`Fmi2Instance`, with FMI 3.0's calls (``fmi3GetFloat64`` ..., one-byte ``fmi3Boolean``, the
    logger without varargs, ``fmi3DoStep``'s flags). No event mode, no early return."""

    fmi_version = "3.0"
    prefix = "fmi3"
    setters = {"Real": "setFloat64", "Integer": "setInt32", "Boolean": "setBoolean", "String": "setString"}

    def _load(self) -> None:
        self.slave = FMU3Slave(
            guid=self.info.guid,
            unzipDirectory=self.unzip_dir,
            modelIdentifier=self.info.model_identifier,
            instanceName=self.name,
        )
        self.functions = self.slave._functions
        self.do_step_function = self.functions["fmi3DoStep"]
        self._flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
        self._flag_refs = tuple(ctypes.byref(flag) for flag in self._flags)

    def _log3(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        self._on_log(env, self.name.encode(), status, category, message)

    def _instantiate(self, logging_on: bool) -> None:
        try:
            self.slave.instantiate(loggingOn=logging_on, logMessage=self._log3)
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception for a NULL instance
            self.check(3, "fmi3InstantiateCoSimulation", None)
            raise
        self._handle = self.slave.component

    def _enter_initialization(self, start_time: float, stop_time: float | None) -> None:
        slave = self.slave
        self.call(
            "fmi3EnterInitializationMode",
            start_time,
            lambda: slave.enterInitializationMode(startTime=start_time, stopTime=stop_time),
        )

    def _exit_initialization(self, t: float) -> None:
        self.call("fmi3ExitInitializationMode", t, self.slave.exitInitializationMode)

    def make_port(self, type_name: str, names: list[str], direction: str) -> Port:
        if direction not in ("get", "set"):
            raise ValueError(f"direction must be 'get' or 'set', got {direction!r}")
        call = f"fmi3{direction.capitalize()}{_FMI3_NAMES[type_name]}"
        vrs = [self.info.variables[name].value_reference for name in names]
        return Port(
            type_name,
            names,
            vrs,
            self.functions[call],
            call,
            _FMI3_CTYPES[type_name],
            _FMI3_DTYPES[type_name],
        )

    def transfer(self, ports: Iterable[Port], t: float) -> None:
        started = time.perf_counter()
        instance = self._handle
        for port in ports:
            status = port.function(instance, port.value_references, port.size, port.values, port.size)
            if status > 1 or self.error_logged:
                self.check(status, port.call, t)
        self.io_time += time.perf_counter() - started

    def do_step(self, t: float, step: float) -> None:
        started = time.perf_counter()
        status = self.do_step_function(self._handle, t, step, True, *self._flag_refs)
        self.step_time += time.perf_counter() - started
        if status > 1 or self.error_logged:
            self.check(status, "fmi3DoStep", t)
        if self._flags[1].value:
            raise self.termination_error(t)

    def termination_error(self, t: float) -> MasterError:
        """The error of an ``fmi3DoStep`` from ``t`` [s] that set ``terminateSimulation``."""
        text = self.log_text()
        return MasterError(
            f"{self.name}: fmi3DoStep asked to terminate the simulation at t = {t:.9g} s: "
            f"{text or 'no log message'}",
            instance=self.name,
            call="fmi3DoStep",
            time=t,
            log_text=text,
        )

    def save_state(self, t: float) -> bytes:
        blob = b""

        def save() -> None:
            nonlocal blob
            state = self.slave.getFMUState()
            try:
                blob = bytes(self.slave.serializeFMUState(state))
            finally:
                self.slave.freeFMUState(state)

        self.call("fmi3SerializeFMUState", t, save)
        return blob

    def restore_state(self, blob: bytes, t: float) -> None:
        def restore() -> None:
            state = self.slave.deserializeFMUState(blob)
            try:
                self.slave.setFMUState(state)
            finally:
                self.slave.freeFMUState(state)

        self.call("fmi3SetFMUState", t, restore)

    def native_handles(self) -> dict[str, int]:
        return _native_handles(
            self, ("GetFloat64", "SetFloat64", "GetInt32", "SetInt32", "GetBoolean", "SetBoolean")
        )


def _native_handles(instance: Fmi2Instance | Fmi3Instance, kinds: tuple[str, ...]) -> dict[str, int]:
    """The instance handle, the ``DoStep`` the Python path calls (:attr:`do_step_function`) and the get/set
    functions ``kinds``, as addresses (``component``, ``fmi2DoStep`` / ``fmi3DoStep``, ...)."""
    prefix = instance.prefix
    handles = {
        "component": ctypes.cast(instance._handle, ctypes.c_void_p).value or 0,
        f"{prefix}DoStep": ctypes.cast(instance.do_step_function, ctypes.c_void_p).value or 0,
    }
    for kind in kinds:
        handles[f"{prefix}{kind}"] = (
            ctypes.cast(instance.functions[f"{prefix}{kind}"], ctypes.c_void_p).value or 0
        )
    return handles


INSTANCE_TYPES: dict[str, type[FmuInstance]] = {"2.0": Fmi2Instance, "3.0": Fmi3Instance}
"""The instance class per ``fmiVersion``."""


def open_instance(path: Path | str, name: str, **options: Any) -> FmuInstance:
    """Load the FMU ``path`` as the instance ``name`` with the class of its FMI version."""
    info = read_fmu_info(path, name)
    cls = INSTANCE_TYPES.get(info.fmi_version)
    if cls is None:
        supported = ", ".join(f"FMI {version}" for version in INSTANCE_TYPES) or "none"
        raise SystemDefinitionError(
            f"FMU {path} of component {name!r} is FMI {info.fmi_version}, which the master cannot drive "
            f"(co-simulation FMUs it drives: {supported})"
        )
    return cls(path, name, info=info, **options)
