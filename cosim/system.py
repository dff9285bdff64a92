"""The system model: FMU instances with parameter values and the connections between them.

Plain data with no FMI or fmpy dependency: a :class:`System` is built by hand, by
:func:`fdsc_apps.scenario.paper_system` or read from an SSP (:func:`cosim.ssp.load_ssp`), and handed to the
master (:func:`cosim.master.simulate`), which checks it against the FMUs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import SystemDefinitionError


@dataclass
class Component:
    """One FMU instance of a system."""

    name: str
    fmu: Path
    parameters: dict[str, Any] = field(default_factory=dict)
    step_multiple: int = 1


@dataclass
class Connection:
    """``source`` output -> ``target`` input, as ``instance.variable``; target = factor*source + offset."""

    source: str
    target: str
    factor: float = 1.0
    offset: float = 0.0

    @property
    def transformed(self) -> bool:
        """Whether the connection changes the value (factor != 1 or offset != 0)."""
        return (self.factor, self.offset) != (1.0, 0.0)


@dataclass
class System:
    """A set of FMU instances with parameter values and connections, built by hand or read from an SSP."""

    name: str = "system"
    components: dict[str, Component] = field(default_factory=dict)
    connections: list[Connection] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)

    def add(
        self, name: str, fmu: Path | str, parameters: dict[str, Any] | None = None, step_multiple: int = 1
    ) -> System:
        """Add an FMU instance named ``name``."""
        if name in self.components:
            raise SystemDefinitionError(f"component {name!r} is already in system {self.name!r}")
        if not isinstance(step_multiple, int) or step_multiple < 1:
            raise SystemDefinitionError(
                f"step_multiple of {name!r} must be an integer >= 1, got {step_multiple!r}"
            )
        self.components[name] = Component(name, Path(fmu), dict(parameters or {}), step_multiple)
        return self

    def connect(self, source: str, target: str, factor: float = 1.0, offset: float = 0.0) -> System:
        """Connect ``instance.output`` to ``instance.input``."""
        for end in (source, target):
            split_name(end)
        self.connections.append(Connection(source, target, float(factor), float(offset)))
        return self

    def set(self, name: str, value: Any) -> System:
        """Set a start/parameter value ``instance.variable`` = value."""
        instance, variable = split_name(name)
        if instance not in self.components:
            raise SystemDefinitionError(
                f"unknown component {instance!r} in {name!r}; components: {', '.join(self.components)}"
            )
        self.components[instance].parameters[variable] = value
        return self


def split_name(name: str) -> tuple[str, str]:
    """Split ``instance.variable`` at the first dot."""
    if not isinstance(name, str) or "." not in name or name.startswith(".") or name.endswith("."):
        raise SystemDefinitionError(f"expected 'instance.variable', got {name!r}")
    instance, variable = name.split(".", 1)
    return instance, variable


def is_name(name: Any) -> bool:
    """Whether ``name`` is ``instance.variable`` with no surrounding blanks."""
    try:
        instance, variable = split_name(name)
    except SystemDefinitionError:
        return False
    return bool(instance.strip()) and bool(variable.strip()) and name == name.strip()
