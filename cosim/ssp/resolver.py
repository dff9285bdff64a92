"""An SSP checked against its FMUs and turned into a master :class:`~cosim.system.System`.

The FMUs' variables come from :mod:`cosim.fmu_info` (read once, after a hardened look at each
modelDescription.xml), and the connections are checked with its one connection rule. Parameter sets are
applied in the SSP's order: component-level bindings, system-level bindings, then a set picked by name (every
binding of a set of that name, or an unbound .ssv file at the system level). A String parameter ``*_file``
given in the SSP names a file inside the package (:mod:`cosim.ssp.files`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SspError, SystemDefinitionError
from ..fmu_check import archive_problems
from ..fmu_info import (
    FMI_VERSIONS,
    FmuInfo,
    FmuVariable,
    connection_problem,
    convert_value,
    feed,
    read_fmu_info,
    setting_problem,
)
from ..system import System
from .archive import (
    MAX_COMPONENTS,
    MAX_CONNECTIONS,
    MAX_TOTAL_BYTES,
    MAX_TOTAL_FILES,
    SspPackage,
    archive_totals,
    open_package,
)
from .files import names_a_file, resolve_file_parameter
from .model import Binding, Connector, ParameterSet, Ssd, all_bindings, default_set_names, set_stem
from .reader import inside, list_parameter_sets, read_ssd
from .xmlsafety import check_fmu_xml


def _unit_hint(ssd: Ssd, source_unit: str | None, target_unit: str | None) -> str:
    """The linear transformation between two units of the SSD, or why there is none."""
    source, target = ssd.units.get(source_unit or ""), ssd.units.get(target_unit or "")
    if source is None or target is None:
        return ""
    if source[0] != target[0]:
        return f"; {source_unit} and {target_unit} are of different dimensions"
    factor = source[1] / target[1]
    offset = (source[2] - target[2]) / target[1]
    return f'; same dimension: add <ssc:LinearTransformation factor="{factor:.17g}" offset="{offset:.17g}"/>'


def _read_fmu(path: Path, display: str) -> FmuInfo:
    """The FMU's variables, after a hardened look at its modelDescription.xml; FMI 2.0 or 3.0 co-simulation."""
    check_fmu_xml(path, display)
    try:
        info = read_fmu_info(path)
    except SystemDefinitionError as exc:
        raise SspError(f"{display}: {exc}") from None
    if info.fmi_version not in FMI_VERSIONS or info.model_identifier is None:
        raise SspError(
            f"{display}: not an FMI {' or '.join(FMI_VERSIONS)} co-simulation FMU (fmiVersion {info.fmi_version})"
        )
    problems = archive_problems(path, info.fmi_version, info.model_identifier)
    if problems:
        raise SspError(f"{display}: {problems[0].split(': ', 1)[1]}")
    return info


@dataclass
class Resolved:
    system: System
    unconnected_inputs: list[str]


class Resolver:
    """Checks an :class:`Ssd` against its FMUs and turns it into a master System."""

    def __init__(self, package: SspPackage, ssd: Ssd, allow_external_files: bool = False) -> None:
        self.package = package
        self.ssd = ssd
        self.allow_external_files = allow_external_files
        self.fmus: dict[str, Path] = {}
        self.infos: dict[str, FmuInfo] = {}
        self._check_limits()
        for name, component in ssd.components.items():
            path = inside(
                package, package.ssd_path.parent, component.source, component.where, "component source"
            )
            if path.suffix.lower() != ".fmu":
                raise SspError(
                    f"{component.where}: component source {component.source!r} is not an .fmu file"
                )
            self.fmus[name] = path
            self.infos[name] = _read_fmu(path, package.display(path))
        self._check_connectors()
        self.fed = self._check_connections()

    def _check_limits(self) -> None:
        """Refuse, before any FMU is read or extracted, an SSP beyond the documented limits
        (:mod:`cosim.ssp.archive`): components, connections, and the bytes and files the SSP and each
        component's FMU extract together."""
        display = self.package.display(self.package.ssd_path)
        components, connections = len(self.ssd.components), len(self.ssd.connections)
        if components > MAX_COMPONENTS:
            raise SspError(f"{display}: {components} components, more than the limit of {MAX_COMPONENTS}")
        if connections > MAX_CONNECTIONS:
            raise SspError(f"{display}: {connections} connections, more than the limit of {MAX_CONNECTIONS}")
        total_bytes, total_files = 0, 0
        if self.package.owned:
            total_bytes, total_files = archive_totals(self.package.source, "SSP")
        sizes: dict[Path, tuple[int, int]] = {}
        for component in self.ssd.components.values():
            path = inside(
                self.package,
                self.package.ssd_path.parent,
                component.source,
                component.where,
                "component source",
            )
            if path not in sizes:
                sizes[path] = archive_totals(path, "FMU") if path.suffix.lower() == ".fmu" else (0, 0)
            total_bytes += sizes[path][0]
            total_files += sizes[path][1]
        if total_bytes > MAX_TOTAL_BYTES:
            raise SspError(
                f"{display}: the SSP and its components' FMUs expand to {total_bytes} bytes together, more "
                f"than the limit of {MAX_TOTAL_BYTES}"
            )
        if total_files > MAX_TOTAL_FILES:
            raise SspError(
                f"{display}: the SSP and its components' FMUs hold {total_files} files together, more than "
                f"the limit of {MAX_TOTAL_FILES}"
            )

    def _check_connectors(self) -> None:
        for name, component in self.ssd.components.items():
            variables = self.infos[name].variables
            for connector in component.connectors.values():
                variable = variables.get(connector.name)
                if variable is None:
                    raise SspError(
                        f"{connector.where}: the FMU {component.source} of {name!r} has no variable "
                        f"{connector.name!r}"
                    )
                declares = f"{component.source} declares {connector.name}"
                if connector.causality != variable.causality:
                    raise SspError(
                        f"{connector.where}: connector kind {connector.causality!r} but {declares} with "
                        f"causality {variable.causality!r}"
                    )
                if connector.type is not None and connector.type != variable.type:
                    raise SspError(
                        f"{connector.where}: connector type ssc:{connector.type} but {declares} as {variable.type}"
                    )
                if (
                    connector.unit is not None
                    and variable.unit is not None
                    and connector.unit != variable.unit
                ):
                    raise SspError(
                        f"{connector.where}: connector unit {connector.unit!r} but {declares} in {variable.unit!r}"
                    )

    def _connector(self, element: str, name: str, location: str) -> tuple[Connector, FmuVariable]:
        component = self.ssd.components.get(element)
        if component is None:
            raise SspError(
                f"{location}: no component named {element!r} (components: {', '.join(self.ssd.components)})"
            )
        connector = component.connectors.get(name)
        if connector is None:
            raise SspError(f"{location}: component {element!r} has no connector {name!r}")
        return connector, self.infos[element].variables[name]

    def _check_connections(self) -> dict[str, str]:
        fed: dict[str, str] = {}
        for connection in self.ssd.connections:
            location = connection.where
            start, source = self._connector(connection.start_element, connection.start_connector, location)
            end, target = self._connector(connection.end_element, connection.end_connector, location)
            from_unit, to_unit = start.unit or source.unit, end.unit or target.unit
            problem = connection_problem(
                source,
                target,
                connection.source,
                connection.target,
                transformed=connection.transformed,
                source_unit=start.unit,
                target_unit=end.unit,
                unit_hint=_unit_hint(self.ssd, from_unit, to_unit),
            ) or feed(fed, connection.source, connection.target)
            if problem:
                raise SspError(f"{location}: {problem}")
        return fed

    def _split(
        self, name: str, binding_where: str, parameter_set: ParameterSet, line: int
    ) -> tuple[str, str]:
        best = None
        for component in self.ssd.components:
            if name.startswith(component + ".") and (best is None or len(component) > len(best)):
                best = component
        if best is None:
            raise SspError(
                f'{parameter_set.display}, line {line}, <ssv:Parameter name="{name}">: applied at the system '
                f"level ({binding_where}), so the name must start with a component name and a dot "
                f"({', '.join(c + '.' for c in self.ssd.components)})"
            )
        return best, name[len(best) + 1 :]

    def apply(
        self,
        values: dict[tuple[str, str], Any],
        parameter_set: ParameterSet,
        element: str | None,
        prefix: str,
        context: str,
    ) -> None:
        """Apply ``parameter_set`` to ``element`` (None: the system) with ``prefix``; later values win."""
        for parameter in parameter_set.parameters:
            name = prefix + parameter.name
            location = (
                f'{parameter_set.display}, line {parameter.line}, <ssv:Parameter name="{parameter.name}">'
            )
            if element is None:
                component, variable_name = self._split(name, context, parameter_set, parameter.line)
            else:
                component, variable_name = element, name
            full = f"{component}.{variable_name}"
            try:
                variable = self.infos[component].variable(variable_name, component, f" (applied {context})")
            except SystemDefinitionError as exc:
                raise SspError(f"{location}: {exc}") from None
            problem = setting_problem(variable, full)
            if problem is None and parameter.type != variable.type:
                problem = f"an ssv:{parameter.type} value for {full}, which is {variable.type}"
            if problem is None and parameter.unit is not None and variable.unit is not None:
                if parameter.unit != variable.unit:
                    problem = f"unit {parameter.unit!r} but {full} is in {variable.unit!r}"
            if problem is not None:
                raise SspError(f"{location}: {problem}")
            try:
                value = convert_value(parameter.value, parameter.type, full)
            except SystemDefinitionError as exc:
                raise SspError(f"{location}: {exc}") from None
            if names_a_file(variable_name, variable.type):
                value = resolve_file_parameter(
                    self.package, self.fmus[component], full, value, location, self.allow_external_files
                )
            values[(component, variable_name)] = value

    def _pick(
        self, parameter_set: str, available: dict[str, list[ParameterSet]]
    ) -> list[Binding] | ParameterSet:
        """The bindings of the sets named (or stored as) ``parameter_set``, else the one unbound set of that
        name (applied at the system level)."""
        bound = [
            b
            for b in all_bindings(self.ssd)
            if parameter_set in (b.parameter_set.name, set_stem(b.parameter_set))
        ]
        if bound:
            return bound
        candidates = available.get(parameter_set)
        if not candidates:
            names = sorted(available)
            raise SspError(
                f"{self.package.display()}: no parameter set named {parameter_set!r}; the sets are "
                f"{', '.join(names) if names else '(none)'}"
            )
        if len(candidates) > 1:
            raise SspError(
                f"{self.package.display()}: the name {parameter_set!r} is ambiguous: "
                f"{', '.join(p.display for p in candidates)}"
            )
        return candidates[0]

    def _values(self, chosen: list[Binding] | ParameterSet | None) -> dict[str, dict[str, Any]]:
        """Per component, the parameter values of the bindings and then of the chosen set."""
        values: dict[tuple[str, str], Any] = {}
        for component in self.ssd.components.values():
            for binding in component.bindings:
                context = f"as bound to {component.name!r} at {binding.display}"
                self.apply(values, binding.parameter_set, component.name, binding.prefix, context)
        for binding in self.ssd.system_bindings:
            context = f"as bound to the system at {binding.display}"
            self.apply(values, binding.parameter_set, None, binding.prefix, context)
        if isinstance(chosen, ParameterSet):
            self.apply(values, chosen, None, "", "at the system level, as picked by name")
        elif chosen is not None:
            for binding in chosen:
                self.apply(
                    values,
                    binding.parameter_set,
                    binding.element,
                    binding.prefix,
                    f"as bound at {binding.display}",
                )
        parameters: dict[str, dict[str, Any]] = {name: {} for name in self.ssd.components}
        for (owner, variable), value in values.items():
            parameters[owner][variable] = value
        return parameters

    def _unconnected(self, parameters: dict[str, dict[str, Any]]) -> list[str]:
        """Inputs no connection feeds (each needs a start value or a parameter value)."""
        unconnected = []
        for name in self.ssd.components:
            for variable in self.infos[name].variables.values():
                full = f"{name}.{variable.name}"
                if variable.causality != "input" or full in self.fed:
                    continue
                if variable.start is None and variable.name not in parameters[name]:
                    raise SspError(
                        f"{self.ssd.components[name].where}: input {full} is not connected and has no "
                        "start value (connect it or give it a value in a parameter set)"
                    )
                unconnected.append(full)
        return unconnected

    def build(self, parameter_set: str | None, available: dict[str, list[ParameterSet]]) -> Resolved:
        """The System with the SSD's bindings and then the set named ``parameter_set`` (if any) applied."""
        chosen = self._pick(parameter_set, available) if parameter_set else None
        parameters = self._values(chosen)
        unconnected = self._unconnected(parameters)
        system = System(self.ssd.system_name)
        for name in self.ssd.components:
            system.add(name, self.fmus[name], parameters[name])
        for connection in self.ssd.connections:
            system.connect(connection.source, connection.target, connection.factor, connection.offset)
        default_names = default_set_names(self.ssd)
        system.metadata.update(
            {
                "ssp": str(self.package.source),
                "component_sources": {name: c.source for name, c in self.ssd.components.items()},
                "ssp_package": self.package,
                "default_experiment": dict(self.ssd.default_experiment),
                "parameter_set": parameter_set if chosen is not None else ("+".join(default_names) or None),
                "parameter_sets": sorted({p.name for sets in available.values() for p in sets}),
                "unconnected_inputs": unconnected,
            }
        )
        return Resolved(system, unconnected)


def load_ssp(
    path: Path | str, parameter_set: str | None = None, allow_external_files: bool = False
) -> System:
    """Read an SSP (``.ssp`` archive, unpacked folder or ``.ssd`` file) into a master :class:`System`.

    The SSD's parameter bindings are applied (component level, then system level, each in document order;
    the binding's ``prefix`` is prepended to the names), then the set ``parameter_set`` (a ParameterSet name or
    an SSV file stem): every binding of a set of that name (so a set may span components, as Ecos reads it),
    or, when no binding names it, the one .ssv file of that name at the system level.  A file named by a
    String parameter ``*_file`` must be inside the package (:mod:`cosim.ssp.files`), unless
    ``allow_external_files``.  Connections keep their
    ``ssc:LinearTransformation`` as ``factor``/``offset``.  ``metadata`` holds ``ssp`` (the path given),
    ``default_experiment`` (start, stop, step), ``parameter_set``, ``parameter_sets``, ``unconnected_inputs``
    and ``ssp_package`` (the :class:`SspPackage` that keeps an extracted archive's folder alive; not written
    to result sidecars).  Raises :class:`SspError` naming the file and element of any problem.
    """
    package = open_package(path)
    try:
        ssd = read_ssd(package)
        resolver = Resolver(package, ssd, allow_external_files)
        return resolver.build(parameter_set, list_parameter_sets(package, ssd)).system
    except BaseException:
        package.cleanup()
        raise
