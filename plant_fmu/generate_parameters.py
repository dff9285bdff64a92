"""Generate fmu_support/native/common/platform_parameters.h from PlatformParameters (run as a module).

The native cores' parameter structs (the robot's fields for the controller and the reference, all fields
for the plant), their defaults, names, units, offsets, the validation order of ``_POSITIVE`` and
``_NON_NEGATIVE`` and the packing into the dynamics' parameter vector (``PARAMETER_ORDER``) come from the
dataclass and its tables, so the C cannot drift from the Python core. The header is committed;
tests/test_generated_c.py checks that it is fresh (``python -m plant_fmu.generate_parameters`` rewrites it).
"""

from __future__ import annotations

from dataclasses import MISSING, fields
from pathlib import Path

from fmu_support import cgen
from plant_fmu import parameters
from plant_fmu.dynamics_generated import PARAMETER_ORDER

TARGET = (
    Path(__file__).resolve().parent.parent / "fmu_support" / "native" / "common" / "platform_parameters.h"
)
"""Where the header goes: shared by the plant (all fields) and the controller and reference (the robot's)."""


def _defaults() -> dict[str, float]:
    out = {}
    for f in fields(parameters.PlatformParameters):
        if f.default is MISSING:
            raise ValueError(f"PlatformParameters.{f.name} has no default")
        out[f.name] = float(f.default)
    return out


def _pack_robot() -> list[str]:
    robot = [n for n in PARAMETER_ORDER if n in parameters.ROBOT_FIELDS]
    lines = [
        cgen.c_comment(
            "dynamics.pack_parameters' robot entries of P from p (an FdscRobot or FdscPlatformParameters)."
        ),
        "#define FDSC_PACK_ROBOT(P, p) \\",
        "    do { \\",
    ]
    lines += [f"        (P)[{PARAMETER_ORDER.index(n)}] = (p)->{n}; \\" for n in robot]
    return lines + ["    } while (0)"]


def _pack(function: str, struct: str, names: list[str], comment: str) -> list[str]:
    lines = [cgen.c_comment(comment), f"static inline void {function}(const {struct} *p, double *P) {{"]
    lines.append("    FDSC_PACK_ROBOT(P, p);")
    lines += [f"    P[{PARAMETER_ORDER.index(name)}] = p->{name};" for name in names]
    return lines + ["}"]


def header_text() -> str:
    """The text of platform_parameters.h."""
    defaults = _defaults()
    names = list(defaults)
    robot = list(parameters.ROBOT_FIELDS)
    if names[: len(robot)] != robot:
        raise ValueError("ROBOT_FIELDS must be the first fields of PlatformParameters, in their order")
    units = parameters.UNITS
    descriptions = parameters.DESCRIPTIONS

    def described(name: str) -> tuple[str, str]:
        return name, f"{descriptions[name]} [{units[name]}]"

    def indices(group: tuple[str, ...], within: list[str]) -> list[str]:
        return [str(within.index(name)) for name in group if name in within]

    body = [
        f"#define FDSC_ROBOT_FIELDS {len(robot)}",
        f"#define FDSC_PLATFORM_PARAMETER_COUNT {len(names)}",
        f"#define FDSC_PACKED_PARAMETER_COUNT {len(PARAMETER_ORDER)} /* FDSC_MODEL_PARAMETER_COUNT */",
        "",
        *cgen.members(
            "FDSC_ROBOT_MEMBERS",
            [described(n) for n in robot],
            "The robot fields (ROBOT_FIELDS), in their order: the members both structs begin with.",
        ),
        "",
        *cgen.struct(
            "FdscRobot", [], "What the controller and the reference know of the robot.", "FDSC_ROBOT_MEMBERS"
        ),
        "",
        *cgen.struct(
            "FdscPlatformParameters",
            [described(n) for n in names[len(robot) :]],
            "Every field of PlatformParameters, in declaration order (the plant FMU's parameter order).",
            "FDSC_ROBOT_MEMBERS",
        ),
        "",
        *cgen.initializer(
            "FDSC_PLATFORM_PARAMETER_DEFAULTS",
            [cgen.c_double(defaults[n]) for n in names],
            "PlatformParameters() (an FdscPlatformParameters initializer); its first FDSC_ROBOT_FIELDS are "
            "FdscRobot's.",
        ),
        "",
        *cgen.initializer("FDSC_PLATFORM_PARAMETER_NAMES", [cgen.c_string(n) for n in names], "Field names."),
        "",
        *cgen.initializer(
            "FDSC_PLATFORM_PARAMETER_UNITS", [cgen.c_string(units[n]) for n in names], "Field units (UNITS)."
        ),
        "",
        *cgen.initializer(
            "FDSC_PLATFORM_PARAMETER_OFFSETS",
            [f"offsetof(FdscPlatformParameters, {n})" for n in names],
            "offsetof of each field of FdscPlatformParameters.",
        ),
        "",
        *cgen.initializer(
            "FDSC_ROBOT_OFFSETS",
            [f"offsetof(FdscRobot, {n})" for n in robot],
            "offsetof of each field of FdscRobot.",
        ),
        "",
        *cgen.initializer(
            "FDSC_PLATFORM_POSITIVE",
            indices(parameters._POSITIVE, names),
            "_POSITIVE as field indices, in its order (validate_parameters checks them in this order).",
        ),
        "",
        *cgen.initializer(
            "FDSC_PLATFORM_NON_NEGATIVE",
            indices(parameters._NON_NEGATIVE, names),
            "_NON_NEGATIVE as field indices.",
        ),
        "",
        *cgen.initializer(
            "FDSC_ROBOT_POSITIVE", indices(parameters._POSITIVE, robot), "The robot fields among _POSITIVE."
        ),
        "",
        "/* parameters.MAX_MAGNITUDE: the largest magnitude of a field flagged in the BOUNDED tables */",
        f"#define FDSC_PLATFORM_MAX_MAGNITUDE {parameters.MAX_MAGNITUDE!r}",
        "",
        *cgen.initializer(
            "FDSC_PLATFORM_BOUNDED",
            [str(int(n in parameters.BOUNDED)) for n in names],
            "1 for the fields of parameters.BOUNDED (masses and inertias), per field of FdscPlatformParameters.",
        ),
        "",
        *cgen.initializer(
            "FDSC_ROBOT_BOUNDED",
            [str(int(n in parameters.BOUNDED)) for n in robot],
            "1 for the fields of parameters.BOUNDED, per field of FdscRobot.",
        ),
        "",
        *cgen.initializer(
            "FDSC_ROBOT_NON_NEGATIVE",
            indices(parameters._NON_NEGATIVE, robot),
            "The robot fields among _NON_NEGATIVE.",
        ),
        "",
        *_pack_robot(),
        "",
        *_pack(
            "fdsc_robot_pack",
            "FdscRobot",
            [],
            "dynamics.pack_parameters: the robot's entries of P (PARAMETER_ORDER); the person's are not set.",
        ),
        "",
        *_pack(
            "fdsc_platform_pack",
            "FdscPlatformParameters",
            [n for n in PARAMETER_ORDER if n not in parameters.ROBOT_FIELDS],
            "dynamics.pack_parameters: P[FDSC_PACKED_PARAMETER_COUNT] in PARAMETER_ORDER.",
        ),
    ]
    comment = [
        "PlatformParameters (plant_fmu/parameters.py) for the native cores: generated by",
        "`python -m plant_fmu.generate_parameters` (fmu_support/cgen.py) from the dataclass; do not edit.",
        "tests/test_generated_c.py checks that it is fresh. Numbers are Python's repr() (they round-trip).",
    ]
    return cgen.header("FDSC_PLATFORM_PARAMETERS_H", comment, body, includes=("stddef.h",))


def main() -> None:
    """Write the header."""
    TARGET.write_text(header_text())
    print(f"wrote {TARGET}")


if __name__ == "__main__":
    main()
