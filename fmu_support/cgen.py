"""C text from Python tables, for the generated headers of the native cores (bit-identical constants).

Numbers are written with ``repr()``, which round-trips: the C compiler reads back the very double the
Python core holds (checked here: every literal is parsed back with ``float()`` and compared bit for bit).
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Iterable, Sequence
from dataclasses import fields
from pathlib import Path

_PLAIN_TEXT = re.compile(r"[A-Za-z0-9_ .,:;/*^+()'=-]*")


def c_double(value: float) -> str:
    """A C literal of the finite double ``value`` that the compiler reads back bit for bit (repr)."""
    number = float(value)
    text = repr(number)
    if text in ("inf", "-inf", "nan") or float(text).hex() != number.hex():
        raise ValueError(f"{value!r} has no C double literal")
    return text if any(c in text for c in ".e") else text + ".0"


def c_string(text: str) -> str:
    """A C string literal of plain ASCII ``text`` (letters, digits, blanks and punctuation, no escapes)."""
    if not _PLAIN_TEXT.fullmatch(text):
        raise ValueError(f"{text!r} is not plain text for a C string")
    return f'"{text}"'


def c_comment(text: str) -> str:
    """``text`` as a C comment (``*/`` is refused)."""
    if "*/" in text:
        raise ValueError(f"{text!r} would end the comment")
    return f"/* {text} */"


def initializer(name: str, items: Iterable[str], comment: str, width: int = 110) -> list[str]:
    """``#define name {item, item, ...}`` after its comment, wrapped at ``width`` with continuation lines."""
    lines = [c_comment(comment), f"#define {name} \\"]
    line = "    {"
    entries = list(items)
    for i, item in enumerate(entries):
        piece = item + ("," if i < len(entries) - 1 else "}")
        if len(line) + len(piece) + 3 > width:
            lines.append(line.rstrip() + " \\")
            line = "     "
        line += piece + " "
    lines.append(line.rstrip())
    return lines


def members(name: str, fields: Sequence[tuple[str, str]], comment: str) -> list[str]:
    """``#define name double field; /* comment */ ...``: struct members that several structs begin with."""
    width = max(len(field) for field, _ in fields)
    lines = [c_comment(comment), f"#define {name} \\"]
    lines += [f"    double {field + ';':<{width + 1}} {c_comment(text)} \\" for field, text in fields]
    lines[-1] = lines[-1][: -len(" \\")]
    return lines


def struct(name: str, fields: Sequence[tuple[str, str]], comment: str, first: str = "") -> list[str]:
    """``typedef struct name { [first] double field; /* comment */ ... } name;`` after its comment.

    ``first``: the name of a :func:`members` macro whose members come before ``fields``.
    """
    lines = [c_comment(comment), f"typedef struct {name} {{"]
    if first:
        lines.append(f"    {first}")
    if fields:
        width = max(len(field) for field, _ in fields)
        lines += [f"    double {field + ';':<{width + 1}} {c_comment(text)}" for field, text in fields]
    lines.append(f"}} {name};")
    return lines


def header(guard: str, comment: Sequence[str], body: Sequence[str], includes: Sequence[str] = ()) -> str:
    """A header file: the comment lines, the include guard, the includes and the body."""
    lines = ["/* " + comment[0]] + [" * " + line if line else " *" for line in comment[1:]]
    lines[-1] += " */"
    lines += [f"#ifndef {guard}", f"#define {guard}", ""]
    if includes:
        lines += [f"#include <{name}>" for name in includes] + [""]
    lines += list(body)
    lines += ["", "#endif", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- defaults
DEFAULTS_HEADERS: dict[str, tuple[tuple[str, str, tuple[str, ...]], ...]] = {
    "plant_fmu/native/plant_defaults.h": (
        ("FDSC_MEASUREMENT_NOISE_DEFAULTS", "plant_fmu.noise:MeasurementNoise", ()),
        ("FDSC_INTEGRATOR_SETTINGS_DEFAULTS", "plant_fmu.platform:IntegratorSettings", ()),
    ),
    "controller_fmu/native/controller_defaults.h": (
        ("FDSC_DSC_GAINS_DEFAULTS", "controller_fmu.dsc:DSCGains", ()),
        ("FDSC_REFERENCE_SETTINGS_DEFAULTS", "controller_fmu.reference:ReferenceSettings", ("table_file",)),
    ),
    "vehicle_fmu/native/vehicle_defaults.h": (
        ("FDSC_VEHICLE_PARAMETERS_DEFAULTS", "vehicle_fmu.parameters:VehicleParameters", ()),
        ("FDSC_DRIVER_SETTINGS_DEFAULTS", "vehicle_fmu.parameters:DriverSettings", ()),
        ("FDSC_MANOEUVRE_SETTINGS_DEFAULTS", "vehicle_fmu.parameters:ManoeuvreSettings", ("table_file",)),
    ),
    "cueing_fmu/native/cueing_defaults.h": (
        ("FDSC_MPC_WEIGHTS_DEFAULTS", "cueing_fmu.mpc:MpcWeights", ("steps",)),
        ("FDSC_CUEING_SETTINGS_DEFAULTS", "cueing_fmu.washout:CueingSettings", ()),
    ),
}
"""Per generated header (relative to the repository root): (initializer macro, dataclass ``module:Class``,
fields the C struct does not hold). Each macro is a designated initializer of the dataclass's defaults (the
C struct's members have the fields' names); ``python -m fmu_support.cgen`` rewrites the headers and
tests/test_generated_c.py checks that they are fresh."""


def c_value(value: object) -> str:
    """A C literal of a dataclass default: 1/0 for a bool, the integer, or :func:`c_double`."""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return c_double(value)
    raise TypeError(f"{value!r} has no C literal")


def defaults_initializer(name: str, cls: type, skip: Sequence[str] = ()) -> list[str]:
    """``#define name {.field = default, ...}``: the defaults of the dataclass ``cls`` (but ``skip``)."""
    instance = cls()
    items = [f".{f.name} = {c_value(getattr(instance, f.name))}" for f in fields(cls) if f.name not in skip]
    return initializer(name, items, f"{cls.__name__}() of {cls.__module__} (designated initializer).")


def defaults_header(path: str) -> str:
    """The text of one generated defaults header of :data:`DEFAULTS_HEADERS`."""
    body: list[str] = []
    for name, reference, skip in DEFAULTS_HEADERS[path]:
        module, attribute = reference.split(":")
        if body:
            body.append("")
        body += defaults_initializer(name, getattr(importlib.import_module(module), attribute), skip)
    guard = "FDSC_" + re.sub(r"\W", "_", Path(path).name).upper()
    comment = [
        f"The dataclass defaults of the native cores of {path.split('/')[0]}: generated by",
        "`python -m fmu_support.cgen` (fmu_support/cgen.py) from the Python cores; do not edit.",
        "tests/test_generated_c.py checks that it is fresh. Numbers are Python's repr() (they round-trip).",
    ]
    return header(guard, comment, body)


def main() -> None:
    """Write the generated defaults headers."""
    root = Path(__file__).resolve().parent.parent
    for path in DEFAULTS_HEADERS:
        (root / path).write_text(defaults_header(path))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
