"""Validation and description of FMUs and SSPs for ``fdsc validate`` and ``fdsc info``."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from fmpy.validation import validate_fmu

from .errors import MissingFileError, SystemDefinitionError
from .fmu_check import archive_problems
from .fmu_info import read_fmu_info
from .ssp import describe_ssp, validate_ssp
from .ssp.archive import check_regular_file


def validate_fmu_file(path: Path) -> list[str]:
    """Problems fmpy's validator finds in an FMU (empty when it is valid)."""
    if not path.exists():
        return [f"{path} does not exist"]
    try:
        check_regular_file(path, "FMU")
        problems = [str(p) for p in validate_fmu(str(path))]
    except Exception as exc:  # noqa: BLE001 - a broken archive is a problem, not a crash
        return [f"cannot read {path}: {exc}"]
    try:
        info = read_fmu_info(path)
    except SystemDefinitionError as exc:
        return [*problems, str(exc)]
    if info.model_identifier is not None:
        problems += archive_problems(path, info.fmi_version, info.model_identifier)
    return problems


def validate_paths(paths: Iterable[Path]) -> list[tuple[Path, list[str]]]:
    """Validate FMUs (fmpy) and SSPs (SSP 1.0 schemas, references) and list the problems per file."""
    out = []
    for path in paths:
        if path.suffix == ".fmu":
            out.append((path, validate_fmu_file(path)))
        elif path.suffix == ".ssp" or path.is_dir():
            out.append((path, validate_ssp(path)))
        else:
            out.append((path, [f"{path}: not an .fmu or .ssp file"]))
    return out


def describe(path: Path) -> str:
    """Human-readable summary of an FMU (variables with causality and unit) or an SSP (components, sets)."""
    if not path.exists():
        raise MissingFileError(f"{path} does not exist")
    if path.suffix != ".fmu":
        return describe_ssp(path)
    info = read_fmu_info(path)
    lines = [f"{info.model_name} (FMI {info.fmi_version}, {info.generation_tool})", info.description]
    independent = [v.name for v in info.variables.values() if v.causality == "independent"]
    if independent:
        lines.append(f"independent variable: {', '.join(independent)} [s]")
    for causality in ("input", "output", "parameter"):
        variables = [v for v in info.variables.values() if v.causality == causality]
        lines.append(f"{causality}s ({len(variables)}):")
        for v in variables:
            unit = f" [{v.unit}]" if v.unit else ""
            lines.append(f"  {v.name}{unit} {v.fmi_type or v.type} start={v.start} - {v.description}")
    return "\n".join(lines)
