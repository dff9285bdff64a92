"""Build the native FMUs once per test session and drive them through their raw FMI 2.0 functions (ctypes).

The native FMUs log as ``logger(env, name, status, category, "%s", message)``: the message is data, never
the format. ctypes cannot declare a variadic callback, but on the Linux ABIs (x86-64 System V, AArch64) the
first variadic pointer arrives where a sixth fixed pointer argument would, so the logger here is declared
with six arguments and reads the message from the sixth when the format is ``"%s"`` (a pythonfmu FMU passes
its message as the format and no further argument: then the format is the message).

Every call returns its FMI status instead of raising, so that tests can assert status and message together.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import builds
import pytest
from fmpy import read_model_description

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
FMUS = ("Platform4DOF", "FuzzyDSCController", "MotionReference")
PITCH_FAILURE = {
    "plant.k_stop": 1.0,
    "plant.c_stop": 0.0,
    "reference.alpha_amplitude": 1.0,
    "reference.beta_amplitude": 1.0,
    "reference.ramp_time": 0.0,
}
"""Paper-loop parameters under which the plant refuses a step mid-run (the legs describe no pitch angle)."""


def build_native(extra_flags: tuple[str, ...] = ()) -> Path:
    """Folder with every native FMI 2.0 FMU for a flag set: the shared, read-only set of tests/builds.py."""
    return builds.native_fmus(tuple(extra_flags))


def libraries(kind: Callable[[Path], Any], folder: Path, names: Iterable[str]) -> Iterator[dict[str, Any]]:
    """A module fixture's body: ``folder/<name>.fmu`` of each name opened with ``kind`` (Library, Library3),
    yielded by name and closed afterwards."""
    out = {name: kind(folder / f"{name}.fmu") for name in names}
    yield out
    for lib in out.values():
        lib.close()


def description_root(fmu: Path) -> tuple[ET.Element, list[str]]:
    """The root of an FMU's modelDescription.xml and the names of the archive's members."""
    with zipfile.ZipFile(fmu) as archive:
        return ET.fromstring(archive.read("modelDescription.xml")), archive.namelist()


def run_each_ssp(
    ssps: dict[str, Path], folder: Path, stop: str, parameter_set: str | None = None
) -> dict[str, Any]:
    """``fdsc run`` of each SSP for ``stop`` seconds (with ``parameter_set``): its CSV results, by flavour."""
    from cosim.results import read_csv
    from fdsc.cli import main as fdsc

    results = {}
    for flavour, ssp in ssps.items():
        output = folder / f"{flavour}.csv"
        args = ["run", str(ssp), "--stop-time", stop, "--output", str(output), "--quiet"]
        if parameter_set:
            args += ["--parameter-set", parameter_set]
        assert fdsc(args) == 0
        results[flavour] = read_csv(output)
    return results


def ecos_simulation() -> Any:
    """ecospy's EcosSimulation, or the test is skipped (ecospy missing, or its library cannot be loaded)."""
    try:
        from ecospy import EcosSimulation
    except ImportError as exc:
        pytest.skip(f"ecospy is not installed ({exc}): pip install ecospy")
    except OSError as exc:  # libecosc.so needs Debian's libtbb12
        pytest.skip(f"ecospy's library cannot be loaded ({exc}): apt-get install libtbb12")
    return EcosSimulation


def ecos_leg_rows(sim: Any, steps: int) -> Any:
    """Initialize the Ecos simulation ``sim``, step it ``steps`` times and free it: the plant's l1, l2, l3 and
    gamma after every step (a numpy array, one row per step)."""
    import numpy as np

    try:
        sim.init()
        rows = np.empty((steps, 4))
        for k in range(steps):
            sim.step(1)
            rows[k] = [sim.get_real(f"plant::{v}") for v in ("l1", "l2", "l3", "gamma")]
        sim.terminate()
    finally:
        sim.free()
    return rows


LOGGER = ctypes.CFUNCTYPE(
    None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_void_p
)
ALLOCATE = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
STEP_FINISHED = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)


class Callbacks(ctypes.Structure):
    _fields_ = [
        ("logger", LOGGER),
        ("allocateMemory", ALLOCATE),
        ("freeMemory", FREE),
        ("stepFinished", STEP_FINISHED),
        ("componentEnvironment", ctypes.c_void_p),
    ]


def decode_log(format_: bytes | None, argument: int | None) -> str:
    """The message of one logger call (see the module docstring)."""
    if format_ == b"%s" and argument:
        return ctypes.string_at(argument).decode("utf-8", "replace")
    return (format_ or b"").decode("utf-8", "replace")


class Library:
    """An extracted FMU and its shared library with typed FMI 2.0 functions."""

    def __init__(self, fmu: Path) -> None:
        """``fmu``: an .fmu archive (extracted into a temporary folder) or an extracted FMU folder."""
        self.fmu = Path(fmu)
        self.md = read_model_description(str(fmu))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.owned = not self.fmu.is_dir()
        if self.owned:
            self.dir = Path(tempfile.mkdtemp(prefix=f"native_{self.md.modelName}_"))
            with zipfile.ZipFile(fmu) as archive:
                archive.extractall(self.dir)
        else:
            self.dir = self.fmu
        identifier = self.md.coSimulation.modelIdentifier
        self.path = self.dir / "binaries" / "linux64" / f"{identifier}.so"
        self.dll = ctypes.CDLL(str(self.path))
        p, c_int, c_double, c_size_t = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_size_t
        vrs = ctypes.POINTER(ctypes.c_uint)
        signatures = {
            "fmi2Instantiate": (
                p,
                [ctypes.c_char_p, c_int, ctypes.c_char_p, ctypes.c_char_p, p, c_int, c_int],
            ),
            "fmi2FreeInstance": (None, [p]),
            "fmi2SetupExperiment": (c_int, [p, c_int, c_double, c_double, c_int, c_double]),
            "fmi2EnterInitializationMode": (c_int, [p]),
            "fmi2ExitInitializationMode": (c_int, [p]),
            "fmi2Terminate": (c_int, [p]),
            "fmi2Reset": (c_int, [p]),
            "fmi2DoStep": (c_int, [p, c_double, c_double, c_int]),
            "fmi2GetReal": (c_int, [p, vrs, c_size_t, ctypes.POINTER(c_double)]),
            "fmi2SetReal": (c_int, [p, vrs, c_size_t, ctypes.POINTER(c_double)]),
            "fmi2GetInteger": (c_int, [p, vrs, c_size_t, ctypes.POINTER(c_int)]),
            "fmi2SetInteger": (c_int, [p, vrs, c_size_t, ctypes.POINTER(c_int)]),
            "fmi2GetBoolean": (c_int, [p, vrs, c_size_t, ctypes.POINTER(c_int)]),
            "fmi2SetBoolean": (c_int, [p, vrs, c_size_t, ctypes.POINTER(c_int)]),
            "fmi2GetString": (c_int, [p, vrs, c_size_t, ctypes.POINTER(ctypes.c_char_p)]),
            "fmi2SetString": (c_int, [p, vrs, c_size_t, ctypes.POINTER(ctypes.c_char_p)]),
            "fmi2GetFMUstate": (c_int, [p, ctypes.POINTER(p)]),
            "fmi2SetFMUstate": (c_int, [p, p]),
            "fmi2FreeFMUstate": (c_int, [p, ctypes.POINTER(p)]),
            "fmi2SerializedFMUstateSize": (c_int, [p, p, ctypes.POINTER(c_size_t)]),
            "fmi2SerializeFMUstate": (c_int, [p, p, ctypes.c_char_p, c_size_t]),
            "fmi2DeSerializeFMUstate": (c_int, [p, ctypes.c_char_p, c_size_t, ctypes.POINTER(p)]),
            "fmi2SetDebugLogging": (c_int, [p, c_int, c_size_t, ctypes.POINTER(ctypes.c_char_p)]),
            "fmi2GetRealOutputDerivatives": (
                c_int,
                [p, vrs, c_size_t, ctypes.POINTER(c_int), ctypes.POINTER(c_double)],
            ),
            "fmi2SetRealInputDerivatives": (
                c_int,
                [p, vrs, c_size_t, ctypes.POINTER(c_int), ctypes.POINTER(c_double)],
            ),
            "fmi2GetDirectionalDerivative": (c_int, [p, vrs, c_size_t, vrs, c_size_t, p, p]),
            "fmi2CancelStep": (c_int, [p]),
            "fmi2GetStatus": (c_int, [p, c_int, ctypes.POINTER(c_int)]),
            "fmi2GetRealStatus": (c_int, [p, c_int, ctypes.POINTER(c_double)]),
            "fmi2GetBooleanStatus": (c_int, [p, c_int, ctypes.POINTER(c_int)]),
            "fmi2GetVersion": (ctypes.c_char_p, []),
            "fmi2GetTypesPlatform": (ctypes.c_char_p, []),
        }
        self.functions: dict[str, Any] = {}
        for name, (restype, argtypes) in signatures.items():
            function = getattr(self.dll, name)
            function.restype = restype
            function.argtypes = argtypes
            self.functions[name] = function

    def close(self) -> None:
        if self.owned:
            shutil.rmtree(self.dir, ignore_errors=True)


class FmiSlave:
    """What :class:`NativeSlave` (FMI 2.0) and ``native_fmi3_helpers.Slave3`` (FMI 3.0) share: statuses
    returned, messages recorded, the state functions named by ``API``, ``STATE`` and ``DESERIALIZE``."""

    API = "fmi2"
    STATE = "FMUstate"
    DESERIALIZE = "DeSerialize"
    f: dict[str, Any]
    vars: dict[str, Any]
    messages: list[tuple[int, str]]
    c: Any
    t: float

    def errors(self) -> str:
        """All messages logged with status error or worse, joined."""
        return " | ".join(m for s, m in self.messages if s >= 3)

    def last(self) -> tuple[int, str]:
        return self.messages[-1] if self.messages else (-1, "")

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def call(self, name: str, *args: Any) -> int:
        return self.f[name](self.c, *args)

    # ---------------------------------------------------------------- values
    def kind(self, type_: str) -> str:
        """The table's type name (Real, Integer, Boolean, String) of a model description's variable type."""
        return type_

    def set_vr(self, kind: str, vrs: list[int], values: list[Any]) -> int:
        raise NotImplementedError

    def get_vr(self, kind: str, vrs: list[int]) -> tuple[int, list[Any]]:
        raise NotImplementedError

    def set(self, **values: Any) -> int:
        """Set variables by name (one call per variable); the worst status."""
        worst = 0
        for name, value in values.items():
            variable = self.vars[name]
            worst = max(worst, self.set_vr(self.kind(variable.type), [variable.valueReference], [value]))
        return worst

    def get(self, *names: str) -> list[Any]:
        """Values by name (statuses ignored: see get_vr)."""
        return [self.get_vr(self.kind(self.vars[n].type), [self.vr(n)])[1][0] for n in names]

    def reals(self, vrs: list[int]) -> list[float]:
        return self.get_vr("Real", vrs)[1]

    def reset(self) -> int:
        self.t = 0.0
        return self.f[f"{self.API}Reset"](self.c)

    # ---------------------------------------------------------------- state
    def get_state(self) -> Any:
        state = ctypes.c_void_p()
        assert self.f[f"{self.API}Get{self.STATE}"](self.c, ctypes.byref(state)) == OK
        return state

    def set_state(self, state: Any) -> int:
        return self.f[f"{self.API}Set{self.STATE}"](self.c, state)

    def free_state(self, state: Any) -> int:
        return self.f[f"{self.API}Free{self.STATE}"](self.c, ctypes.byref(state))

    def serialize(self, state: Any) -> bytes:
        size = ctypes.c_size_t()
        assert self.f[f"{self.API}Serialized{self.STATE}Size"](self.c, state, ctypes.byref(size)) == OK
        buffer = ctypes.create_string_buffer(size.value)
        assert self.f[f"{self.API}Serialize{self.STATE}"](self.c, state, buffer, size.value) == OK
        return buffer.raw

    def deserialize(self, blob: bytes) -> tuple[int, Any]:
        state = ctypes.c_void_p()
        status = self.f[f"{self.API}{self.DESERIALIZE}{self.STATE}"](
            self.c, blob, len(blob), ctypes.byref(state)
        )
        return status, state

    def close(self) -> None:
        if self.c:
            self.f[f"{self.API}FreeInstance"](self.c)
            self.c = None

    def __enter__(self: _Slave) -> _Slave:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


_Slave = TypeVar("_Slave", bound=FmiSlave)


class NativeSlave(FmiSlave):
    """One instance of a native (or any FMI 2.0 co-simulation) FMU, statuses returned, messages recorded."""

    def __init__(
        self,
        library: Library,
        name: str = "instance",
        start: dict[str, Any] | None = None,
        initialize: bool = True,
        start_time: float = 0.0,
        guid: str | None = None,
        logging_on: bool = True,
    ) -> None:
        self.lib = library
        self.f = library.functions
        self.vars = library.vars
        self.messages: list[tuple[int, str]] = []
        self._logger = LOGGER(self._log)
        self.callbacks = Callbacks()
        self.callbacks.logger = self._logger
        uri = (library.dir / "resources").as_uri()
        self.c = self.f["fmi2Instantiate"](
            name.encode(),
            1,
            (guid if guid is not None else library.md.guid).encode(),
            uri.encode(),
            ctypes.cast(ctypes.pointer(self.callbacks), ctypes.c_void_p),
            0,
            1 if logging_on else 0,
        )
        self.t = start_time
        self.statuses: list[int] = []
        if self.c and start:
            self.statuses.append(self.set(**start))
        if self.c and initialize:
            self.statuses.append(self.f["fmi2SetupExperiment"](self.c, 0, 0.0, start_time, 0, 0.0))
            self.statuses.append(self.f["fmi2EnterInitializationMode"](self.c))
            self.statuses.append(self.f["fmi2ExitInitializationMode"](self.c))

    def _log(
        self, env: Any, instance: bytes, status: int, category: bytes, format_: bytes, argument: int
    ) -> None:
        self.messages.append((status, decode_log(format_, argument)))

    # ---------------------------------------------------------------- values
    def set_vr(self, kind: str, vrs: list[int], values: list[Any]) -> int:
        n = len(vrs)
        refs = (ctypes.c_uint * n)(*vrs)
        if kind == "Real":
            return self.f["fmi2SetReal"](self.c, refs, n, (ctypes.c_double * n)(*values))
        if kind in ("Integer", "Boolean"):
            return self.f[f"fmi2Set{kind}"](self.c, refs, n, (ctypes.c_int * n)(*[int(v) for v in values]))
        strings = (ctypes.c_char_p * n)(*[None if v is None else str(v).encode() for v in values])
        return self.f["fmi2SetString"](self.c, refs, n, strings)

    def get_vr(self, kind: str, vrs: list[int]) -> tuple[int, list[Any]]:
        n = len(vrs)
        refs = (ctypes.c_uint * n)(*vrs)
        if kind == "Real":
            out = (ctypes.c_double * n)()
        elif kind in ("Integer", "Boolean"):
            out = (ctypes.c_int * n)()
        else:
            out = (ctypes.c_char_p * n)()
        status = self.f[f"fmi2Get{kind}"](self.c, refs, n, out)
        values = list(out)
        if kind == "Boolean":
            values = [bool(v) for v in values]
        if kind == "String":
            values = [v.decode() if v is not None else None for v in values]
        return status, values

    # ---------------------------------------------------------------- life cycle
    def setup(self, start_time: float = 0.0) -> int:
        return self.f["fmi2SetupExperiment"](self.c, 0, 0.0, start_time, 0, 0.0)

    def enter(self) -> int:
        return self.f["fmi2EnterInitializationMode"](self.c)

    def exit(self) -> int:
        return self.f["fmi2ExitInitializationMode"](self.c)

    def initialize(self, start_time: float = 0.0) -> list[int]:
        self.t = start_time
        return [self.setup(start_time), self.enter(), self.exit()]

    def step(self, dt: float = 1e-3, at: float | None = None) -> int:
        """doStep from the current time (or ``at``); the time advances only on fmi2OK."""
        status = self.f["fmi2DoStep"](self.c, self.t if at is None else at, dt, 1)
        if status == OK:
            self.t = (self.t if at is None else at) + dt
        return status


# ---------------------------------------------------------------------------------------------- fuzzing
def fuzz(fmu: Path, cases: int) -> dict[str, int]:
    """tests/test_fuzzing.py's hypothesis fuzzing on a native FMU, with the native flavour's statuses.

    Per case (derandomized hypothesis, ``cases`` examples): fmi2Reset, up to four values set (any input or
    parameter, any double including NaN and inf) in one phase (instantiated, initialization, stepping),
    initialization, four steps with every Real output read after each. Oracle: a set answers fmi2Error
    exactly when a non-finite Real or a fixed parameter in step mode is refused; a failed initialization
    answers fmi2Error and so does every later step; otherwise a step is fmi2OK or fmi2Discard (logged);
    outputs stay finite; refused names appear in the log; the FMU state round-trips and a damaged copy of
    it is refused; a case takes less than 10 s. Raises
    AssertionError on a finding (sanitizer findings abort the process).
    """
    import math
    import time
    from collections import Counter

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    library = Library(fmu)
    slave = NativeSlave(library, name="fuzz", initialize=False)
    settable = [v for v in library.md.modelVariables if v.causality in ("input", "parameter")]
    outputs = [
        v.valueReference for v in library.md.modelVariables if v.causality == "output" and v.type == "Real"
    ]
    counts: Counter = Counter()
    special = [1e300, -1e300, math.nan, math.inf, -math.inf, 0.0, -1.0, 1e-300]
    reals = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.sampled_from(special))
    integers = st.integers(min_value=-(2**31), max_value=2**31 - 1)
    strategy = st.tuples(
        st.sampled_from(("instantiated", "initialization", "stepping")),
        st.lists(
            st.tuples(st.integers(min_value=0, max_value=10**6), st.one_of(reals, integers.map(float))),
            min_size=1,
            max_size=4,
        ),
    )

    def apply(assignments: list, stepping: bool) -> set[str]:
        refused = set()
        for variable, value in assignments:
            status = slave.set_vr(variable.type, [variable.valueReference], [value])
            fixed = variable.causality == "parameter" and variable.variability in ("fixed", None)
            bad = variable.type == "Real" and not math.isfinite(value)
            expected = ERROR if (stepping and fixed) or bad else OK
            assert status == expected, (
                f"set {variable.name} = {value!r}: status {status}, expected {expected}"
            )
            if bad and not (stepping and fixed):
                refused.add(variable.name)
            counts["values set"] += 1
        return refused

    @settings(
        max_examples=cases,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(case=strategy)
    def run(case) -> None:
        phase, picks = case
        assignments = []
        for index, value in picks:
            variable = settable[index % len(settable)]
            if variable.type == "Integer":
                value = int(value) if math.isfinite(value) and abs(value) < 2**31 else 0
            elif variable.type == "Boolean":
                value = bool(value)
            elif variable.type == "String":
                value = f"/nonexistent/{value}.csv"
            assignments.append((variable, value))
        counts[f"phase {phase}"] += 1
        started = time.perf_counter()
        slave.messages.clear()
        assert slave.reset() == OK
        refused: set[str] = set()
        if phase == "instantiated":
            refused |= apply(assignments, False)
        assert slave.setup() == OK and slave.enter() == OK
        if phase == "initialization":
            refused |= apply(assignments, False)
        logged = len(slave.messages)
        initialized = slave.exit()
        assert initialized in (OK, ERROR), f"fmi2ExitInitializationMode: {initialized}"
        if initialized == ERROR:
            why = slave.messages[logged][1] if len(slave.messages) > logged else ""
            if why.startswith("computing the outputs of fuzz failed: "):  # in step mode, outputs not finite
                initialized = OK
                counts["initial outputs refused"] += 1
            else:
                assert why.startswith("initialization of fuzz failed: ") or "refused" in why, why
                counts["failed initializations"] += 1
        statuses = []
        for k in range(4):
            if phase == "stepping" and k == 1:
                refused |= apply(assignments, initialized == OK)
            statuses.append(slave.step(1e-3))
            status, values = slave.get_vr("Real", outputs)
            assert status in (OK, ERROR) and (status == OK or slave.errors())
            bad = [v for v, x in zip(outputs, values) if not math.isfinite(x)]
            assert not bad, f"non-finite outputs {bad} after {assignments!r} in {phase}"
        if initialized == ERROR:
            assert statuses == [ERROR] * 4, statuses
        else:
            assert set(statuses) <= {OK, DISCARD}, statuses
        if DISCARD in statuses:
            assert slave.errors(), "a discarded step must log why"
            counts["cases with a refused step"] += 1
        elif initialized == OK:
            counts["cases that ran"] += 1
        for name in refused:
            assert name in slave.errors(), f"refused {name} without naming it"
        # the FMU state of whatever mode the case ended in: round trip, and a damaged copy is refused
        before = slave.get_vr("Real", outputs)[1]
        state = slave.get_state()
        blob = slave.serialize(state)
        damaged = bytearray(blob)
        damaged[(7919 * len(picks) + len(slave.messages)) % len(blob)] ^= 0x20
        status, copy = slave.deserialize(bytes(damaged))
        assert status == ERROR and not copy.value, "a damaged state was accepted"
        status, copy = slave.deserialize(blob)
        assert status == OK and slave.set_state(copy) == OK
        assert slave.get_vr("Real", outputs)[1] == before
        assert slave.free_state(copy) == OK and slave.free_state(state) == OK
        counts["state round trips"] += 1
        counts["refused values"] += len(refused)
        counts["cases"] += 1
        assert time.perf_counter() - started < 10.0, "one case took more than 10 s"

    try:
        run()
    finally:
        slave.close()
        library.close()
    return dict(counts)


if __name__ == "__main__":
    import json
    import sys

    if len(sys.argv) != 4 or sys.argv[1] != "fuzz":
        sys.exit("usage: python native_fmu_helpers.py fuzz FMU CASES")
    print(json.dumps(fuzz(Path(sys.argv[2]), int(sys.argv[3]))))
