"""The compiled stepping path: a coupling whose :meth:`advance` runs the whole chunk of steps in C.

:func:`compiled_coupling` derives from a coupling class (``GaussSeidel``, ``Jacobi``, ``FmpySsp``) a
subclass whose ``advance`` hands the plan of the Python coupling to ``fdsc_loop.c``: the steps of
:meth:`Coupling.step_all`, the coupling's :meth:`~cosim.couplings.Coupling.exchange_program` (the copies
and batched get/set calls of ``exchange_after_step``, as data) and the recorder's plan, over the very port
buffers, value references and fmi2/fmi3 functions of the instances fmpy loaded. Initialization, ``start``,
checkpoints and pacing stay in Python; the master calls ``advance`` chunk by chunk as before.

:func:`compiled_problem` says why a system cannot use it (None: it can): every FMU must be an FMI 2.0 or
FMI 3.0 instance (the two may be mixed) that needs no execution tool (a native FMU, not a pythonfmu one),
and the coupling must express its exchange as a program. A failed call raises the
:class:`~cosim.errors.MasterError` of the Python path (same instance, call, time, text), with the rows
recorded before it kept; so does an ``fmi3DoStep`` that asks to terminate the simulation.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..couplings import Coupling, Operation
from ..instance import Fmi2Instance, Fmi3Instance, FmuInstance, Port
from ..recorder import Recorder
from ..wiring import CopyPlan
from .library import load_library

_c_int, _c_double, _c_size, _c_void, _c_long = (
    ctypes.c_int,
    ctypes.c_double,
    ctypes.c_size_t,
    ctypes.c_void_p,
    ctypes.c_longlong,
)

REAL, INTEGER, BOOLEAN = 0, 1, 2
"""Buffer types: float64, int32 (FMI 2.0 Integer and Boolean, FMI 3.0 Int32), one byte (fmi3Boolean)."""
INTEGER_TO_BOOLEAN, BOOLEAN_TO_INTEGER = 3, 4
"""Copies between the two Boolean buffers (an FMI 2.0 Boolean output into an FMI 3.0 input, and back)."""
CALLS = {
    "fmi2GetReal": 0,
    "fmi2SetReal": 1,
    "fmi2GetInteger": 2,
    "fmi2SetInteger": 3,
    "fmi2GetBoolean": 4,
    "fmi2SetBoolean": 5,
    "fmi3GetFloat64": 6,
    "fmi3SetFloat64": 7,
    "fmi3GetInt32": 8,
    "fmi3SetInt32": 9,
    "fmi3GetBoolean": 10,
    "fmi3SetBoolean": 11,
}
STEP, TRANSFER, COPY = 0, 1, 2
DONE, FAILED, BAD_PLAN, TERMINATED = 0, 1, 2, 3
ABI_VERSION = 2
MAX_C_STEPS = 50_000
"""Communication steps per C call at most (a fraction of a second with native FMUs)."""


class _Instance(ctypes.Structure):
    _fields_ = [
        ("component", _c_void),
        ("do_step", _c_void),
        ("error_logged", _c_void),
        ("step_time", _c_double),
        ("io_time", _c_double),
        ("fmi3", _c_int),
    ]


class _Port(ctypes.Structure):
    _fields_ = [
        ("instance", _c_int),
        ("call", _c_int),
        ("function", _c_void),
        ("value_references", _c_void),
        ("size", _c_size),
        ("values", _c_void),
    ]


class _Copy(ctypes.Structure):
    _fields_ = [
        ("type", _c_int),
        ("source", _c_void),
        ("source_indices", _c_void),
        ("target", _c_void),
        ("target_indices", _c_void),
        ("size", _c_size),
        ("factor", _c_void),
        ("offset", _c_void),
    ]


class _Op(ctypes.Structure):
    _fields_ = [
        ("code", _c_int),
        ("multiple", _c_int),
        ("first", _c_int),
        ("count", _c_int),
        ("step", _c_double),
    ]


class _Record(ctypes.Structure):
    _fields_ = [
        ("type", _c_int),
        ("source", _c_void),
        ("source_indices", _c_void),
        ("columns", _c_void),
        ("size", _c_size),
    ]


class _Plan(ctypes.Structure):
    _fields_ = [
        ("instances", _c_void),
        ("n_instances", _c_size),
        ("ports", _c_void),
        ("n_ports", _c_size),
        ("copies", _c_void),
        ("n_copies", _c_size),
        ("step_ops", _c_void),
        ("n_step_ops", _c_size),
        ("after_ops", _c_void),
        ("n_after_ops", _c_size),
        ("records", _c_void),
        ("n_records", _c_size),
        ("start_time", _c_double),
        ("step", _c_double),
        ("stamp_lag", _c_double),
        ("due", _c_void),
        ("n_points", _c_long),
        ("rows", _c_void),
        ("row_capacity", _c_long),
        ("n_columns", _c_long),
        ("timing", _c_int),
    ]


class _Outcome(ctypes.Structure):
    _fields_ = [
        ("position", _c_long),
        ("rows", _c_long),
        ("status", _c_int),
        ("instance", _c_int),
        ("port", _c_int),
        ("point", _c_long),
    ]


_STRUCTURES = (_Instance, _Port, _Copy, _Op, _Record, _Plan, _Outcome)


def _bind(library: ctypes.CDLL) -> Any:
    """The library's ``fdsc_loop_advance``, after checking that its structures are the ones declared here."""
    abi = library.fdsc_loop_abi
    abi.argtypes = [ctypes.POINTER(_c_size), _c_size]
    abi.restype = _c_int
    sizes = (_c_size * 10)()
    version = abi(sizes, 10)
    expected = [ctypes.sizeof(s) for s in _STRUCTURES] + [
        ctypes.sizeof(ctypes.c_uint),  # fmi2ValueReference
        ctypes.sizeof(ctypes.c_uint),  # fmi3ValueReference
        ctypes.sizeof(ctypes.c_bool),  # fmi3Boolean
    ]
    if version != ABI_VERSION or list(sizes) != expected:
        raise RuntimeError(
            f"the stepping loop library does not match cosim.native_loop: version {version}, structure "
            f"sizes {list(sizes)}, expected version {ABI_VERSION}, sizes {expected}"
        )
    advance = library.fdsc_loop_advance
    advance.argtypes = [ctypes.POINTER(_Plan), _c_long, _c_long, ctypes.POINTER(_Outcome)]
    advance.restype = _c_int
    return advance


def _address(array: np.ndarray) -> int:
    return int(array.ctypes.data)


def _buffer_type(view: np.ndarray) -> int:
    if view.dtype == np.float64:
        return REAL
    if view.dtype == np.int32:
        return INTEGER
    if view.dtype == np.bool_:
        return BOOLEAN
    raise TypeError(f"the stepping loop moves float64, int32 and bool buffers, not {view.dtype}")


_COPY_TYPES = {
    (REAL, REAL): REAL,
    (INTEGER, INTEGER): INTEGER,
    (BOOLEAN, BOOLEAN): BOOLEAN,
    (INTEGER, BOOLEAN): INTEGER_TO_BOOLEAN,
    (BOOLEAN, INTEGER): BOOLEAN_TO_INTEGER,
}
"""The C copy per (source buffer type, target buffer type): numpy's casts (``v != 0`` into a bool)."""


def compiled_problem(instances: Mapping[str, FmuInstance], coupling: type[Coupling]) -> str | None:
    """Why the system of ``instances`` coupled by ``coupling`` cannot use the compiled loop (None: it can)."""
    for name, instance in instances.items():
        if not isinstance(instance, (Fmi2Instance, Fmi3Instance)):
            return (
                f"{name} is an FMI {instance.fmi_version} instance of {type(instance).__name__} (the loop "
                "calls the functions of Fmi2Instance and Fmi3Instance)"
            )
        if instance.info.model_description.coSimulation.needsExecutionTool:
            return f"{name} needs an execution tool (a Python FMU); the loop gains nothing there"
    if coupling.advance is not Coupling.advance or coupling.step_all is not Coupling.step_all:
        return f"the coupling {coupling.name!r} steps in its own way (it overrides advance or step_all)"
    if coupling.exchange_program is Coupling.exchange_program:
        return f"the coupling {coupling.name!r} gives no exchange program"
    return None


class NativeLoop:
    """The C plan of one coupling: structures built once, the component handles bound per run."""

    def __init__(self, coupling: Coupling) -> None:
        self.advance_function = _bind(load_library())
        self.coupling = coupling
        self._keep: list[Any] = []  # numpy index arrays the C structures point into
        self.instances: list[FmuInstance] = []
        self._index: dict[int, int] = {}
        for instance, _, _ in coupling.steppers:
            self._instance_index(instance)
        self.ports: list[Port] = []
        self._port_owner: list[int] = []  # per C port, its instance
        self._copies: list[_Copy] = []
        step_ops = [
            _Op(STEP, multiple, self._instance_index(instance), 1, step)
            for instance, multiple, step in coupling.steppers
        ]
        program = coupling.exchange_program()
        if program is None:
            raise RuntimeError(f"the coupling {coupling.name!r} gives no exchange program")
        after_ops = [op for operation in program for op in self._operation(operation)]
        self.c_instances = (_Instance * max(1, len(self.instances)))()
        self.c_ports = (_Port * max(1, len(self.ports)))()
        for i, port in enumerate(self.ports):
            owner = self._port_owner[i]
            self.c_ports[i] = _Port(
                owner,
                CALLS[port.call],
                ctypes.cast(port.function, _c_void).value,
                ctypes.addressof(port.value_references),
                port.size,
                ctypes.addressof(port.values),
            )
        self.c_copies = (_Copy * max(1, len(self._copies)))(*self._copies)
        self.c_step_ops = (_Op * max(1, len(step_ops)))(*step_ops)
        self.c_after_ops = (_Op * max(1, len(after_ops)))(*after_ops)
        plan = _Plan()
        plan.instances = ctypes.addressof(self.c_instances)
        plan.n_instances = len(self.instances)
        plan.ports = ctypes.addressof(self.c_ports)
        plan.n_ports = len(self.ports)
        plan.copies = ctypes.addressof(self.c_copies)
        plan.n_copies = len(self._copies)
        plan.step_ops = ctypes.addressof(self.c_step_ops)
        plan.n_step_ops = len(step_ops)
        plan.after_ops = ctypes.addressof(self.c_after_ops)
        plan.n_after_ops = len(after_ops)
        plan.start_time = coupling.start_time
        plan.step = coupling.step
        plan.stamp_lag = coupling.stamp_lag
        plan.timing = 1
        self.plan = plan
        self._recorder: Recorder | None = None
        self._recorder_keep: list[Any] = []

    # ------------------------------------------------------------------ building the plan
    def _instance_index(self, instance: FmuInstance) -> int:
        index = self._index.get(id(instance))
        if index is None:
            index = self._index[id(instance)] = len(self.instances)
            self.instances.append(instance)
        return index

    def _ports(self, instance: FmuInstance, ports: Sequence[Port]) -> int:
        """Register ``ports`` (of ``instance``) as consecutive C ports; return the first index."""
        first = len(self.ports)
        owner = self._instance_index(instance)
        for port in ports:
            self.ports.append(port)
            self._port_owner.append(owner)
        return first

    def _copy_plan(self, plan: CopyPlan) -> int:
        first = len(self._copies)
        for source_view, source_indices, target_view, target_indices, factor, offset in plan:
            kind = _COPY_TYPES.get((_buffer_type(source_view), _buffer_type(target_view)))
            if kind is None or (factor is not None and kind != REAL):
                raise TypeError(
                    "the stepping loop copies between buffers of one type or between the two Boolean buffers "
                    f"(Real for a factor), not {source_view.dtype} -> {target_view.dtype}"
                )
            source_index = np.ascontiguousarray(source_indices, dtype=np.int32)
            target_index = np.ascontiguousarray(target_indices, dtype=np.int32)
            arrays: list[np.ndarray] = [source_index, target_index]
            copy = _Copy(
                kind,
                _address(source_view),
                _address(source_index),
                _address(target_view),
                _address(target_index),
                len(source_index),
            )
            if factor is not None:
                factors = np.ascontiguousarray(factor, dtype=np.float64)
                offsets = np.ascontiguousarray(offset, dtype=np.float64)
                arrays += [factors, offsets]
                copy.factor, copy.offset = _address(factors), _address(offsets)
            self._keep.extend(arrays)
            self._copies.append(copy)
        return first

    def _operation(self, operation: Operation) -> list[_Op]:
        kind = operation[0]
        if kind == "copy":
            plan = operation[1]
            first = self._copy_plan(plan)
            return [_Op(COPY, 1, first, len(plan), 0.0)] if plan else []
        if kind == "transfer":
            _, instance, ports, multiple = operation
            if not ports:
                return []
            return [_Op(TRANSFER, multiple, self._ports(instance, ports), len(ports), 0.0)]
        raise ValueError(f"unknown operation {kind!r} in an exchange program")

    # ------------------------------------------------------------------ per run
    def bind(self) -> None:
        """Point the plan at the instances' current components (after instantiation or fmi2Reset)."""
        for i, instance in enumerate(self.instances):
            handles = instance.native_handles()
            if not handles["component"]:
                raise RuntimeError(f"{instance.name} is not instantiated")
            self.c_instances[i] = _Instance(
                handles["component"],
                handles[f"{instance.prefix}DoStep"],
                ctypes.addressof(instance.error_flag),
                0.0,
                0.0,
                int(instance.prefix == "fmi3"),
            )

    def _bind_recorder(self, recorder: Recorder) -> None:
        records = []
        keep: list[Any] = []
        for view, source, target in recorder.plan:
            source_index = np.ascontiguousarray(source, dtype=np.int32)
            columns = np.ascontiguousarray(target, dtype=np.int32)
            keep += [source_index, columns]
            records.append(
                _Record(
                    _buffer_type(view),
                    _address(view),
                    _address(source_index),
                    _address(columns),
                    len(columns),
                )
            )
        c_records = (_Record * max(1, len(records)))(*records)
        due = (ctypes.c_ubyte * len(recorder.due)).from_buffer(recorder.due)
        rows = recorder.rows
        if rows.dtype != np.float64 or not rows.flags.c_contiguous:
            raise TypeError("the recorder's rows must be a C-contiguous float64 array")
        plan = self.plan
        plan.records = ctypes.addressof(c_records)
        plan.n_records = len(records)
        plan.due = ctypes.addressof(due)
        plan.n_points = len(recorder.due)
        plan.rows = _address(rows)
        plan.row_capacity = rows.shape[0]
        plan.n_columns = rows.shape[1]
        self._recorder_keep = [keep, c_records, due, rows]
        self._recorder = recorder

    def advance(self, k: int, count: int, recorder: Recorder) -> None:
        """Take ``count`` steps from point ``k`` in C; raise the Python path's MasterError on a failure."""
        if recorder is not self._recorder:
            self._bind_recorder(recorder)
        outcome = _Outcome()
        outcome.rows = recorder.count
        done = self.advance_function(ctypes.byref(self.plan), k, count, ctypes.byref(outcome))
        recorder.count = int(outcome.rows)
        self.coupling.position = int(outcome.position)
        for i, instance in enumerate(self.instances):
            entry = self.c_instances[i]
            instance.step_time += entry.step_time
            instance.io_time += entry.io_time
            entry.step_time = entry.io_time = 0.0
        if done == DONE:
            return
        coupling = self.coupling
        if done == TERMINATED:
            instance = self.instances[outcome.instance]
            if isinstance(instance, Fmi3Instance):
                raise instance.termination_error(coupling.start_time + outcome.point * coupling.step)
        if done == FAILED:
            instance = self.instances[outcome.instance]
            call = f"{instance.prefix}DoStep" if outcome.port < 0 else self.ports[outcome.port].call
            instance.check(outcome.status, call, coupling.start_time + outcome.point * coupling.step)
            raise RuntimeError(
                f"the stepping loop stopped at {instance.name}: {call} (status {outcome.status}), which "
                "the Python check accepts"
            )
        raise RuntimeError(f"the stepping loop refused its plan (steps {k}..{k + count}, code {done})")


class CompiledCoupling(Coupling):
    """Mixin base of the compiled couplings: ``advance`` in C, everything else from the coupling class."""

    compiled = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.loop = NativeLoop(self)

    def start(self, k: int, t: float, resumed: bool) -> None:
        super().start(k, t, resumed)
        self.loop.bind()

    def advance(self, k: int, count: int, recorder: Recorder) -> None:
        # in slices, so that Ctrl-C (handled between C calls) stops a long run within a fraction of a second
        for start in range(k, k + count, MAX_C_STEPS):
            self.loop.advance(start, min(MAX_C_STEPS, k + count - start), recorder)


_CLASSES: dict[type[Coupling], type[Coupling]] = {}


def compiled_coupling(coupling: type[Coupling]) -> type[Coupling]:
    """The compiled variant of a coupling class (same name, same plan, ``advance`` in C)."""
    cls = _CLASSES.get(coupling)
    if cls is None:
        cls = _CLASSES[coupling] = type(f"Compiled{coupling.__name__}", (CompiledCoupling, coupling), {})
    return cls
