"""A flat SSD read as plain tuples: its components and connections in document order.

What a system defined once in an SSD needs when it is built without the SSP reader (a system of a folder of
FMUs, the container FMU): the same components and connections the SSP that other tools load holds.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path, PurePosixPath

from ..errors import SystemDefinitionError

_SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"

Loop = tuple[tuple[tuple[str, str], ...], tuple[tuple[str, str], ...]]
"""(components as (instance, FMU file stem), connections as (source, target))."""


def read_loop(ssd: Path) -> Loop:
    """(components as (instance, FMU file stem), connections as (source, target)) of a flat SSD, in
    document order; the SSD must not transform values (no ``ssc:LinearTransformation``)."""
    system = ElementTree.parse(ssd).getroot().find(f"{_SSD}System")
    if system is None:
        raise SystemDefinitionError(f"{ssd}: no ssd:System element")
    components = tuple(
        (str(c.get("name")), PurePosixPath(str(c.get("source"))).stem)
        for c in system.iterfind(f"{_SSD}Elements/{_SSD}Component")
    )
    connections = []
    for c in system.iterfind(f"{_SSD}Connections/{_SSD}Connection"):
        if len(c):
            raise SystemDefinitionError(f"{ssd}: the loop's connections carry no transformation")
        connections.append(
            (
                f"{c.get('startElement')}.{c.get('startConnector')}",
                f"{c.get('endElement')}.{c.get('endConnector')}",
            )
        )
    return components, tuple(connections)
