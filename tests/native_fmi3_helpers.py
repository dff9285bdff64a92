"""The FMI 3.0 native FMUs through their raw fmi3 functions (ctypes), beside native_fmu_helpers' FMI 2.0 ones.

:class:`Slave3` has :class:`native_fmu_helpers.NativeSlave`'s interface (the table's type names ``Real``,
``Integer``, ``Boolean``, ``String``; statuses returned, messages recorded), so that a test drives both
flavours with the same calls. The FMI 3.0 logger has no varargs: ``(environment, status, category, message)``.
:func:`as_fmi3` turns an FMI 2.0 message into the words the FMI 3.0 build logs.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import builds
import numpy as np
from fmpy import read_model_description, simulate_fmu
from native_fmu_helpers import OK, FmiSlave

from fdsc_apps.scenario import CONNECTIONS

INSTANCES = {"reference": "MotionReference", "controller": "FuzzyDSCController", "plant": "Platform4DOF"}
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
_WORDS = (
    ("fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"),
    ("FMUstate", "FMUState"),
    ("fmi2Instantiate", "fmi3InstantiateCoSimulation"),
    ("GUID", "instantiationToken"),
    ("fmi2GetReal", "fmi3GetFloat64"),
    ("fmi2SetReal", "fmi3SetFloat64"),
    ("fmi2GetInteger", "fmi3GetInt32"),
    ("fmi2SetInteger", "fmi3SetInt32"),
    ("not a Real variable", "not a Float64 variable"),
    ("not a Integer variable", "not a Int32 variable"),
    ("fmi2", "fmi3"),
)


def as_fmi3(message: str) -> str:
    """An FMI 2.0 flavour's message in the FMI 3.0 flavour's words (function names, type names, token)."""
    for old, new in _WORDS:
        message = message.replace(old, new)
    return message


def build_native_fmi3(extra_flags: tuple[str, ...] = ()) -> Path:
    """Folder with every native FMU as FMI 3.0 for a flag set: the shared, read-only set of tests/builds.py."""
    return builds.native_fmus(tuple(extra_flags), fmi_version="3.0")


LOGGER3 = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)

_p, _int, _double, _size, _bool = (
    ctypes.c_void_p,
    ctypes.c_int,
    ctypes.c_double,
    ctypes.c_size_t,
    ctypes.c_bool,
)
_vrs = ctypes.POINTER(ctypes.c_uint)
_ptr = ctypes.POINTER
SIGNATURES: dict[str, tuple[Any, list[Any]]] = {
    "fmi3GetVersion": (ctypes.c_char_p, []),
    "fmi3SetDebugLogging": (_int, [_p, _bool, _size, _ptr(ctypes.c_char_p)]),
    "fmi3InstantiateCoSimulation": (
        _p,
        [
            ctypes.c_char_p,
            ctypes.c_char_p,
            ctypes.c_char_p,
            _bool,
            _bool,
            _bool,
            _bool,
            _vrs,
            _size,
            _p,
            LOGGER3,
            _p,
        ],
    ),
    "fmi3InstantiateModelExchange": (
        _p,
        [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, _bool, _bool, _p, LOGGER3],
    ),
    "fmi3InstantiateScheduledExecution": (
        _p,
        [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, _bool, _bool, _p, LOGGER3, _p, _p, _p],
    ),
    "fmi3FreeInstance": (None, [_p]),
    "fmi3EnterInitializationMode": (_int, [_p, _bool, _double, _double, _bool, _double]),
    "fmi3ExitInitializationMode": (_int, [_p]),
    "fmi3Terminate": (_int, [_p]),
    "fmi3Reset": (_int, [_p]),
    "fmi3DoStep": (_int, [_p, _double, _double, _bool, _ptr(_bool), _ptr(_bool), _ptr(_bool), _ptr(_double)]),
    "fmi3GetFloat64": (_int, [_p, _vrs, _size, _ptr(_double), _size]),
    "fmi3SetFloat64": (_int, [_p, _vrs, _size, _ptr(_double), _size]),
    "fmi3GetInt32": (_int, [_p, _vrs, _size, _ptr(ctypes.c_int32), _size]),
    "fmi3SetInt32": (_int, [_p, _vrs, _size, _ptr(ctypes.c_int32), _size]),
    "fmi3GetBoolean": (_int, [_p, _vrs, _size, _ptr(_bool), _size]),
    "fmi3SetBoolean": (_int, [_p, _vrs, _size, _ptr(_bool), _size]),
    "fmi3GetString": (_int, [_p, _vrs, _size, _ptr(ctypes.c_char_p), _size]),
    "fmi3SetString": (_int, [_p, _vrs, _size, _ptr(ctypes.c_char_p), _size]),
    "fmi3GetFMUState": (_int, [_p, _ptr(_p)]),
    "fmi3SetFMUState": (_int, [_p, _p]),
    "fmi3FreeFMUState": (_int, [_p, _ptr(_p)]),
    "fmi3SerializedFMUStateSize": (_int, [_p, _p, _ptr(_size)]),
    "fmi3SerializeFMUState": (_int, [_p, _p, ctypes.c_char_p, _size]),
    "fmi3DeserializeFMUState": (_int, [_p, ctypes.c_char_p, _size, _ptr(_p)]),
}
UNSUPPORTED = (
    "fmi3EnterEventMode",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3EvaluateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3EnterStepMode",
)
"""Functions of one argument (the instance) that the FMU refuses."""


class Library3:
    """An extracted FMI 3.0 FMU and its shared library with typed fmi3 functions."""

    def __init__(self, fmu: Path) -> None:
        """``fmu``: an .fmu archive (extracted into a temporary folder) or an extracted FMU folder."""
        self.fmu = Path(fmu)
        self.md = read_model_description(str(fmu))
        assert self.md.fmiVersion == "3.0"
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.owned = not self.fmu.is_dir()
        if self.owned:
            self.dir = Path(tempfile.mkdtemp(prefix=f"fmi3_{self.md.modelName}_"))
            with zipfile.ZipFile(fmu) as archive:
                archive.extractall(self.dir)
        else:
            self.dir = self.fmu
        identifier = self.md.coSimulation.modelIdentifier
        self.path = self.dir / "binaries" / "x86_64-linux" / f"{identifier}.so"
        self.dll = ctypes.CDLL(str(self.path))
        self.functions: dict[str, Any] = {}
        for name, (restype, argtypes) in SIGNATURES.items():
            function = getattr(self.dll, name)
            function.restype = restype
            function.argtypes = argtypes
            self.functions[name] = function
        for name in UNSUPPORTED:
            function = getattr(self.dll, name)
            function.restype, function.argtypes = _int, [_p]
            self.functions[name] = function

    @property
    def token(self) -> str:
        return self.md.instantiationToken

    def close(self) -> None:
        if self.owned:
            shutil.rmtree(self.dir, ignore_errors=True)


class Slave3(FmiSlave):
    """One instance of an FMI 3.0 co-simulation FMU, statuses returned, messages recorded."""

    API = "fmi3"
    STATE = "FMUState"
    DESERIALIZE = "Deserialize"

    def __init__(
        self,
        library: Library3,
        name: str = "instance",
        start: dict[str, Any] | None = None,
        initialize: bool = True,
        start_time: float = 0.0,
        token: str | None = None,
        logging_on: bool = True,
        event_mode: bool = False,
    ) -> None:
        self.lib = library
        self.f = library.functions
        self.vars = library.vars
        self.messages: list[tuple[int, str]] = []
        self._logger = LOGGER3(self._log)
        resources = str(library.dir / "resources") + "/"
        self.c = self.f["fmi3InstantiateCoSimulation"](
            name.encode(),
            (token if token is not None else library.token).encode(),
            resources.encode(),
            False,
            logging_on,
            event_mode,
            False,
            None,
            0,
            None,
            self._logger,
            None,
        )
        self.t = start_time
        self.statuses: list[int] = []
        self.last_successful_time = float("nan")
        if self.c and start:
            self.statuses.append(self.set(**start))
        if self.c and initialize:
            self.statuses += [self.enter(start_time), self.exit()]

    def _log(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        self.messages.append((status, (message or b"").decode("utf-8", "replace")))

    # ---------------------------------------------------------------- values
    def kind(self, type_: str) -> str:
        return {v: k for k, v in FMI3_TYPES.items()}[type_]

    def set_vr(self, kind: str, vrs: list[int], values: list[Any]) -> int:
        n = len(vrs)
        refs = (ctypes.c_uint * n)(*vrs)
        if kind == "Real":
            return self.f["fmi3SetFloat64"](self.c, refs, n, (ctypes.c_double * n)(*values), n)
        if kind == "Integer":
            return self.f["fmi3SetInt32"](self.c, refs, n, (ctypes.c_int32 * n)(*[int(v) for v in values]), n)
        if kind == "Boolean":
            return self.f["fmi3SetBoolean"](
                self.c, refs, n, (ctypes.c_bool * n)(*[bool(v) for v in values]), n
            )
        strings = (ctypes.c_char_p * n)(*[None if v is None else str(v).encode() for v in values])
        return self.f["fmi3SetString"](self.c, refs, n, strings, n)

    def get_vr(self, kind: str, vrs: list[int]) -> tuple[int, list[Any]]:
        n = len(vrs)
        refs = (ctypes.c_uint * n)(*vrs)
        arrays = {"Real": ctypes.c_double, "Integer": ctypes.c_int32, "Boolean": ctypes.c_bool}
        out = (arrays.get(kind, ctypes.c_char_p) * n)()
        status = self.f[f"fmi3Get{FMI3_TYPES[kind]}"](self.c, refs, n, out, n)
        values = list(out)
        if kind == "String":
            values = [v.decode() if v is not None else None for v in values]
        return status, values

    # ---------------------------------------------------------------- life cycle
    def enter(self, start_time: float = 0.0) -> int:
        self.t = start_time
        return self.f["fmi3EnterInitializationMode"](self.c, False, 0.0, start_time, False, 0.0)

    def exit(self) -> int:
        return self.f["fmi3ExitInitializationMode"](self.c)

    def initialize(self, start_time: float = 0.0) -> list[int]:
        return [self.enter(start_time), self.exit()]

    def step(self, dt: float = 1e-3, at: float | None = None) -> int:
        """doStep from the current time (or ``at``); the time advances only on fmi3OK."""
        flags = [ctypes.c_bool(True) for _ in range(3)]
        last = ctypes.c_double(float("nan"))
        status = self.f["fmi3DoStep"](
            self.c,
            self.t if at is None else at,
            dt,
            True,
            *(ctypes.byref(f) for f in flags),
            ctypes.byref(last),
        )
        assert not any(f.value for f in flags), "no events, no end, no early return"
        self.last_successful_time = last.value
        if status == OK:
            self.t = (self.t if at is None else at) + dt
        return status


# ---------------------------------------------------------------------------------------------- runs
def simulate_for_comparison(path: Path, fmu: str) -> np.ndarray:
    """fmpy.simulate_fmu of one FMU for 1 s at 1 ms, with inputs or start values that move its outputs."""
    options: dict = {"stop_time": 1.0, "step_size": 1e-3, "output_interval": 1e-3}
    if fmu == "Platform4DOF":
        from fmpy.util import read_csv

        from plant_fmu.reference_result import INPUT_FILE, START_VALUES

        options.update(input=read_csv(str(INPUT_FILE)), start_values=START_VALUES)
    elif fmu == "MotionReference":
        options.update(start_values={"pz_amplitude": 0.1, "pz_frequency": 2.0, "ramp_time": 0.1})
    elif fmu == "FuzzyDSCController":
        t = np.linspace(0.0, 1.0, 101)
        signal = np.array(
            list(zip(t, 0.5 + 0.01 * np.sin(7 * t), 0.07 * np.cos(7 * t))),
            dtype=[("time", float), ("l1", float), ("dl1", float)],
        )
        options.update(start_values={"use_fuzzy": False, "k1": 9.0}, input=signal)
    return simulate_fmu(str(path), **options)


def fmpy_loop(
    directory: Path, fmi_version: str, steps: int = 1500, dt: float = 1e-3, jacobi: bool = False
) -> np.ndarray:
    """The paper's loop stepped by hand with fmpy's FMU2Slave/FMU3Slave: Gauss-Seidel in the SSD's order, or
    Jacobi (every input from the values before the step). Rows: plant l1, l2, l3, gamma, dl1, controller F1,
    reference pz_ref at t = 0 and after every step."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    order = ("reference", "controller", "plant")
    slaves, vrs, unzipped = {}, {}, []
    for name in order:
        path = str(directory / f"{INSTANCES[name]}.fmu")
        md = read_model_description(path)
        folder = extract(path)
        unzipped.append(folder)
        vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
        if fmi_version == "3.0":
            s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=folder, modelIdentifier=INSTANCES[name])
            s.instantiate()
            s.enterInitializationMode(startTime=0.0)
        else:
            s = FMU2Slave(
                guid=md.guid, unzipDirectory=folder, modelIdentifier=INSTANCES[name], instanceName=name
            )
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        slaves[name] = s
    get = {n: (s.getFloat64 if fmi_version == "3.0" else s.getReal) for n, s in slaves.items()}
    put = {n: (s.setFloat64 if fmi_version == "3.0" else s.setReal) for n, s in slaves.items()}
    links = [(*a.split("."), *b.split(".")) for a, b in CONNECTIONS]

    def transfer(target: str | None) -> None:
        for a, va, b, vb in links:
            if target is None or b == target:
                put[b]([vrs[b][vb]], get[a]([vrs[a][va]]))

    transfer(None)
    for s in slaves.values():
        s.exitInitializationMode()
    record = [("plant", v) for v in ("l1", "l2", "l3", "gamma", "dl1")] + [
        ("controller", "F1"),
        ("reference", "pz_ref"),
    ]
    rows = []
    try:
        for k in range(steps + 1):
            rows.append([get[n]([vrs[n][v]])[0] for n, v in record])
            if k == steps:
                break
            if jacobi:
                transfer(None)
            for name in order:
                if not jacobi:
                    transfer(name)
                slaves[name].doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
    finally:
        for s in slaves.values():
            s.terminate()
            s.freeInstance()
        for folder in unzipped:
            shutil.rmtree(folder, ignore_errors=True)
    return np.array(rows)
