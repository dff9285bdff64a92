"""What fdsc knows about an FMU's variables, read once from its modelDescription.xml and cached per file.

:func:`read_fmu_info` is the one place that reads a model description (fmpy's reader), for the master, the
SSP reader, the sweeps, the container builder and ``fdsc validate``/``fdsc info``. The cache key is the
file's path, modification time and size, so a rebuilt FMU is read again. The rules that depend on the
variables are written here once: in which mode a variable may be set, how a value is converted to its FMI
type, what makes a connection valid, and the did-you-mean hint for a misspelt name.
"""

from __future__ import annotations

import difflib
import functools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from stat import S_ISREG
from typing import Any

from fmpy import read_model_description

from .errors import SystemDefinitionError
from .fmu_check import check_model_identifier

TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
"""FMI 2.0 variable types (FMI 3.0 names are mapped onto them by :data:`VALUE_TYPE`)."""
TRANSFER_TYPES = ("Real", "Integer", "Boolean")
"""Types the master moves along connections (through preallocated numeric buffers)."""
FMI3_KINDS = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}
"""FMI 3.0 types that are FMI 2.0 types under another name: an FMI 3.0 variable of one of them gets the FMI
2.0 name as its :attr:`FmuVariable.type`, so that connections, ports and setters treat both versions alike."""
VALUE_TYPE = {
    "Float64": "Real",
    "Float32": "Real",
    **{f"{sign}Int{bits}": "Integer" for sign in ("", "U") for bits in (8, 16, 32, 64)},
}
"""FMI 3.0 type -> the FMI 2.0 type whose value conversion applies."""
FMI_VERSIONS = ("2.0", "3.0")
"""The FMI versions of the co-simulation FMUs that fdsc drives (and that may be mixed in one system)."""
MODES = ("instantiated", "initialization", "step")
"""FMI states in which a variable may be set: after instantiation, in initialization mode, in step mode."""


@dataclass(frozen=True)
class FmuVariable:
    """One model variable: name, value reference, FMI type, causality, variability, unit, start value.

    ``type`` is the FMI 2.0 name (an FMI 3.0 ``Float64`` is ``Real``, see :data:`FMI3_KINDS`); ``fmi_type``
    is the type as the model description spells it (``Float64``), or None when the two are the same.
    """

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    initial: str | None = None
    unit: str | None = None
    start: Any = None
    description: str = ""
    fmi_type: str | None = None

    def may_set(self, mode: str = "instantiated") -> bool:
        """Whether FMI 2.0 allows setting this variable in ``mode`` (one of :data:`MODES`)."""
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        if self.variability == "constant":
            return False
        if mode == "step":
            return self.causality == "input" or (
                self.causality == "parameter" and self.variability == "tunable"
            )
        return self.causality in ("parameter", "input")


@dataclass(frozen=True)
class FmuInfo:
    """An FMU's identity and variables, as read from its model description."""

    path: Path
    fmi_version: str
    model_name: str
    guid: str
    model_identifier: str | None
    """Model identifier of the co-simulation interface (None: the FMU has none)."""
    variables: dict[str, FmuVariable]
    output_dependencies: dict[str, tuple[str, ...] | None]
    """Per output, the inputs it depends on directly; None: not declared (it may depend on every input)."""
    description: str = ""
    generation_tool: str = ""
    can_get_and_set_state: bool = False
    can_serialize_state: bool = False
    model_description: Any = field(default=None, repr=False, compare=False)
    """fmpy's ModelDescription, for the few users that need more (container builder, test helpers)."""

    def variable(self, name: str, owner: str, context: str = "") -> FmuVariable:
        """The variable ``name`` of the instance ``owner``, or a :class:`SystemDefinitionError` that names
        close matches; ``context`` goes right after the variable's name in the message."""
        try:
            return self.variables[name]
        except KeyError:
            message = unknown_variable(owner, self.model_name, name, self.variables, context)
            raise SystemDefinitionError(message) from None

    def names(self, causality: str | None = None) -> list[str]:
        """Variable names, in declaration order, optionally of one causality."""
        return [v.name for v in self.variables.values() if causality is None or v.causality == causality]


def read_fmu_info(path: Path | str, owner: str | None = None) -> FmuInfo:
    """The :class:`FmuInfo` of the FMU file ``path``, read once per (path, modification time, size).

    Raises :class:`SystemDefinitionError` when the file does not exist or is not a readable FMU; ``owner``
    (the instance name) goes into the message.
    """
    path = Path(path)
    of = f" of component {owner!r}" if owner else ""
    try:
        stat = path.stat()
    except OSError:
        raise SystemDefinitionError(f"FMU {path}{of} does not exist") from None
    if not S_ISREG(stat.st_mode):
        raise SystemDefinitionError(f"FMU {path}{of} is not a regular file")
    try:
        info = _read(str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    except _Unreadable as exc:
        raise SystemDefinitionError(f"FMU {path}{of}: cannot read the model description: {exc}") from None
    if info.model_identifier is not None:
        check_model_identifier(info.model_identifier, f"FMU {path}{of}")
    return info


class _Unreadable(Exception):
    """fmpy could not read the model description (the text is fmpy's)."""


@functools.lru_cache(maxsize=128)
def _read(path: str, mtime_ns: int, size: int) -> FmuInfo:
    """The model description of ``path`` as it was at (``mtime_ns``, ``size``): the cache key."""
    try:
        md = read_model_description(path, validate=False)
    except Exception as exc:  # noqa: BLE001 - any reader failure is a broken FMU
        raise _Unreadable(str(exc)) from None
    variables = {}
    fmi3 = str(md.fmiVersion).startswith("3")
    for v in md.modelVariables:
        unit = v.unit if v.unit else (v.declaredType.unit if v.declaredType is not None else None)
        if fmi3:
            variable_type = FMI3_KINDS.get(v.type, v.type)
        else:
            variable_type = v.type if v.type in TYPES or v.type in VALUE_TYPE else "Enumeration"
        variables[v.name] = FmuVariable(
            v.name,
            v.valueReference,
            variable_type,
            v.causality,
            v.variability,
            v.initial,
            unit,
            v.start,
            v.description or "",
            v.type if variable_type != v.type else None,
        )
    dependencies: dict[str, tuple[str, ...] | None] = {}
    for unknown in md.outputs:
        deps = unknown.dependencies
        dependencies[unknown.variable.name] = None if deps is None else tuple(d.name for d in deps)
    cs = md.coSimulation
    return FmuInfo(
        path=Path(path),
        fmi_version=str(md.fmiVersion),
        model_name=md.modelName,
        guid=md.guid if md.guid is not None else (getattr(md, "instantiationToken", None) or ""),
        model_identifier=None if cs is None else cs.modelIdentifier,
        variables=variables,
        output_dependencies=dependencies,
        description=md.description or "",
        generation_tool=md.generationTool or "",
        can_get_and_set_state=bool(cs is not None and cs.canGetAndSetFMUstate),
        can_serialize_state=bool(cs is not None and cs.canSerializeFMUstate),
        model_description=md,
    )


def clear_cache() -> None:
    """Forget every cached model description (tests that rewrite an FMU within one timestamp tick)."""
    _read.cache_clear()


# ------------------------------------------------------------------------------------------ messages
def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """``"; did you mean a, b?"`` listing up to three close matches of ``name``, or ``""``."""
    close = difflib.get_close_matches(name, list(candidates), n=3)
    return f"; did you mean {', '.join(close)}?" if close else ""


def unknown_variable(
    owner: str, model_name: str, name: str, candidates: Iterable[str], context: str = ""
) -> str:
    """The message for a variable ``name`` that the instance ``owner`` (of model ``model_name``) lacks."""
    return f"component {owner!r} ({model_name}) has no variable {name!r}{context}{did_you_mean(name, candidates)}"


def setting_problem(variable: FmuVariable, full_name: str, mode: str = "instantiated") -> str | None:
    """Why ``full_name`` cannot be given a value in ``mode`` (None: it can)."""
    if not variable.may_set(mode):
        return f"{full_name} is {variable.causality}/{variable.variability} and cannot be set"
    if variable.type == "Enumeration":
        return f"{full_name} has type Enumeration, which the master does not set"
    return None


def connection_problem(
    source: FmuVariable,
    target: FmuVariable,
    source_name: str,
    target_name: str,
    transformed: bool = False,
    source_unit: str | None = None,
    target_unit: str | None = None,
    unit_hint: str = "",
) -> str | None:
    """Why ``source_name -> target_name`` is not a valid connection (None: it is).

    ``transformed``: the connection has a linear transformation (factor, offset), which may change the unit.
    ``source_unit``/``target_unit`` override the variables' units (an SSP connector may state its own);
    ``unit_hint`` is appended to a unit mismatch.
    """
    if source.causality != "output":
        return f"{source_name} is a(n) {source.causality}, not an output"
    if target.causality != "input":
        return f"{target_name} is a(n) {target.causality}, not an input"
    if source.type not in TRANSFER_TYPES or target.type not in TRANSFER_TYPES:
        return f"{source.type} -> {target.type} connections are not supported"
    if source.type != target.type:
        return f"type {source.type} of {source_name} does not match type {target.type} of {target_name}"
    if transformed and source.type != "Real":
        return "a linear transformation (factor, offset) applies to Real connections only"
    from_unit, to_unit = source_unit or source.unit, target_unit or target.unit
    if from_unit and to_unit and from_unit != to_unit and not transformed:
        return f"unit {from_unit} does not match {to_unit}; add a linear transformation (factor, offset){unit_hint}"
    return None


def feed(fed: dict[str, str], source: str, target: str) -> str | None:
    """Note that ``source`` feeds the input ``target``; the problem when ``target`` is fed already."""
    if target in fed:
        return f"input {target} is connected twice (from {fed[target]} and {source})"
    fed[target] = source
    return None


# ------------------------------------------------------------------------------------------ values
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
"""The FMI Integer range (fmi2Integer and fmi3Int32 are 32-bit)."""


def convert_value(value: Any, type_name: str, name: str) -> Any:
    """Convert a value (number, or text from the command line or an SSV) to the FMI type ``type_name``."""
    kind = VALUE_TYPE.get(type_name, type_name)
    out_of_range = False
    try:
        if kind == "Real":
            out = float(value)
            if not math.isfinite(out):
                raise ValueError
            return out
        if kind == "Integer":
            if isinstance(value, str):
                value = value.strip()
            if isinstance(value, str):
                number = int(value) if value.lstrip("+-").isdigit() else float(value)
            else:
                number = value
            if isinstance(number, float) and number != int(number):
                raise ValueError
            number = int(number)
            if INT32_MIN <= number <= INT32_MAX:
                return number
            out_of_range = True
        if kind == "Boolean":
            if isinstance(value, str):
                lowered = value.strip().lower()
                if lowered in ("true", "1"):
                    return True
                if lowered in ("false", "0"):
                    return False
                raise ValueError
            if isinstance(value, (bool, int)) and value in (0, 1):
                return bool(value)
            raise ValueError
        if kind == "String":
            return str(value)
    except (TypeError, ValueError, OverflowError):
        pass
    if out_of_range:
        raise SystemDefinitionError(
            f"{name}: {value!r} is outside the FMI Integer range [{INT32_MIN}, {INT32_MAX}]"
        )
    raise SystemDefinitionError(f"{name}: {value!r} is not a valid {type_name} value")
