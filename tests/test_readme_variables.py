"""The FMU packages' READMEs show their variable tables as the FmuTables define them (fmu_support/readme.py)."""

from __future__ import annotations

import re

import pytest

from controller_fmu.variables import CONTROLLER, REFERENCE
from cueing_fmu.variables import MOTION_CUEING
from fmu_support import readme
from fmu_support.variables import FmuTable
from plant_fmu.variables import PLATFORM
from vehicle_fmu.variables import VEHICLE_MANOEUVRE

TABLES = {
    "plant_fmu": [PLATFORM],
    "controller_fmu": [CONTROLLER, REFERENCE],
    "vehicle_fmu": [VEHICLE_MANOEUVRE],
    "cueing_fmu": [MOTION_CUEING],
}
_ROW = re.compile(r"^\| `([^`]+)` \| (\w+) \| ([^|]*) \| ([^|]*) \| (.*) \|$")
_GROUP = re.compile(r"^\*\*(inputs|outputs|parameters|locals)\*\* \((\d+)\)$")
_CAUSALITY = {"inputs": "input", "outputs": "output", "parameters": "parameter", "locals": "local"}


def _rows(block: str) -> list[tuple[str, str, str, str, str]]:
    """(name, type, causality, unit, start) of every row of one marked block, with its group's causality."""
    rows = []
    causality = ""
    counts: dict[str, int] = {}
    for line in block.splitlines():
        group = _GROUP.match(line)
        if group:
            causality = _CAUSALITY[group.group(1)]
            counts[causality] = int(group.group(2))
            continue
        row = _ROW.match(line)
        if row:
            rows.append((row.group(1), row.group(2), causality, row.group(3).strip(), row.group(4).strip()))
    for name, count in counts.items():
        assert count == sum(1 for r in rows if r[2] == name), f"{name}: the count does not match the rows"
    return rows


def _blocks(text: str) -> dict[str, str]:
    pattern = re.compile(r"<!-- fdsc-variables (\S+) -->\n(.*?)<!-- /fdsc-variables -->", re.S)
    return {m.group(1): m.group(2) for m in pattern.finditer(text)}


@pytest.mark.parametrize("package", sorted(TABLES))
def test_readme_variable_tables_are_fresh(package: str) -> None:
    path = readme.ROOT / package / "README.md"
    text = path.read_text()
    assert readme.render(text) == text, f"{path} is stale: run `python -m fmu_support.readme`"


@pytest.mark.parametrize("package", sorted(TABLES))
def test_readme_rows_are_the_table_variables(package: str) -> None:
    blocks = _blocks((readme.ROOT / package / "README.md").read_text())
    shown = {readme.load_table(reference).model_name: block for reference, block in blocks.items()}
    tables: list[FmuTable] = TABLES[package]
    assert sorted(shown) == sorted(t.model_name for t in tables)  # every FMU of the package, once
    for table in tables:
        expected = [
            (v.name, v.type, v.causality, v.unit or "", readme.start_text(v)) for v in table.variables
        ]
        assert sorted(_rows(shown[table.model_name])) == sorted(expected)


def test_start_text_round_trips_reals() -> None:
    for table in (PLATFORM, CONTROLLER, REFERENCE, VEHICLE_MANOEUVRE, MOTION_CUEING):
        for v in table.variables:
            if v.type == "Real":
                assert float(readme.start_text(v)) == float(v.start), v.name
