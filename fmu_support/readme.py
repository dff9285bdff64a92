"""The variable tables of the FMU packages' READMEs, generated from their FmuTables.

A README marks each table with ``<!-- fdsc-variables module:attribute -->`` ... ``<!-- /fdsc-variables -->``;
:func:`render` rewrites what stands between (inputs, outputs, parameters, locals: name, type, unit, start,
description), ``python -m fmu_support.readme`` rewrites the READMEs of the FMU packages, and
tests/test_readme_variables.py checks that they are fresh.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

from fmu_support.variables import FmuTable, Variable

ROOT = Path(__file__).resolve().parent.parent
READMES = tuple(
    ROOT / package / "README.md" for package in ("plant_fmu", "controller_fmu", "vehicle_fmu", "cueing_fmu")
)
"""The READMEs that hold variable tables."""

_BLOCK = re.compile(r"(<!-- fdsc-variables (\S+) -->\n)(.*?)(<!-- /fdsc-variables -->)", re.S)
_GROUPS = (("input", "inputs"), ("output", "outputs"), ("parameter", "parameters"), ("local", "locals"))


def start_text(variable: Variable) -> str:
    """The start value as the README shows it: repr of a Real without a trailing ``.0``, true/false, text."""
    if variable.type == "Boolean":
        return "true" if variable.start else "false"
    if variable.type == "Real":
        text = repr(float(variable.start))
        return text[:-2] if text.endswith(".0") else text
    return str(variable.start)


def variables_markdown(table: FmuTable) -> str:
    """The Markdown tables of ``table``'s variables, one per causality (locals only when there are any)."""
    parts = []
    for causality, title in _GROUPS:
        group = [v for v in table.variables if v.causality == causality]
        if causality == "local" and not group:
            continue
        lines = [
            f"**{title}** ({len(group)})",
            "",
            "| name | type | unit | start | description |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| `{v.name}` | {v.type} | {v.unit or ''} | {start_text(v)} | {v.description} |" for v in group
        ]
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def load_table(reference: str) -> FmuTable:
    """The FmuTable ``module:attribute``."""
    module, attribute = reference.split(":")
    table = getattr(importlib.import_module(module), attribute)
    if not isinstance(table, FmuTable):
        raise TypeError(f"{reference} is not an FmuTable")
    return table


def tables_in(text: str) -> list[str]:
    """The ``module:attribute`` of every marked table of a README, in order."""
    return [match.group(2) for match in _BLOCK.finditer(text)]


def render(text: str) -> str:
    """``text`` with every marked variable table generated afresh."""
    return _BLOCK.sub(
        lambda m: m.group(1) + "\n" + variables_markdown(load_table(m.group(2))) + "\n" + m.group(4), text
    )


def main() -> None:
    """Rewrite the variable tables of the FMU packages' READMEs."""
    for path in READMES:
        text = path.read_text()
        fresh = render(text)
        if fresh != text:
            path.write_text(fresh)
            print(f"updated {path}")


if __name__ == "__main__":
    main()
