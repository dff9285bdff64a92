"""The closed loop as one FMI 2.0 co-simulation FMU, built with fmpy's container-FMU builder.

``build_container`` nests MotionReference, FuzzyDSCController and Platform4DOF in
``FuzzyDSCPlatformSystem.fmu`` (``fmpy.container_fmu``: ``resources/container.json`` plus fmpy's prebuilt
``container_fmu`` binary) with the connections of :data:`CONNECTIONS` (the SSD's) inside.

How fmpy 0.3.32's container steps (its Rust source, ``native/container-fmu/container-fmu/src/lib.rs``):

* ``fmi2DoStep(t, h)`` runs ``round(h / fixedStepSize)`` internal steps (``h`` must be a whole multiple);
  each internal step calls ``fmi2DoStep(t, fixedStepSize)`` on every component in the order of
  ``components`` (all from the inputs of the previous communication point: Jacobi stepping), then
  updates the connections one by one in the order of ``connections`` (get the source, set the target).
  Direct feedthrough is not analysed; ``parallelDoStep`` runs the doSteps on a thread pool.
* ``fmi2ExitInitializationMode`` updates the connections once in the same order (still in initialization
  mode), then exits every component.
* Because a connection's source is read only after the connections before it have been set, an FMU that
  evaluates a feedthrough output when it is read (our controller) sees the inputs set earlier in the same
  update. With the connections in dependency order (reference -> controller, plant -> controller, then
  controller -> plant, as in ``CONNECTIONS``) the update is exactly the master's ``gauss-seidel``
  propagation; with the controller -> plant connections first it is exactly the master's ``jacobi``.

Container variables: value reference 0 is ``time`` (the container answers it itself); the exposed
variables follow from 1, named ``<component>.<variable>`` (``variableNamingConvention="structured"``).
"""

from __future__ import annotations

import shutil
import tempfile
import uuid
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from fmpy.container_fmu.cli import create_container_fmu
from fmpy.container_fmu.config import Component, Configuration, Connection
from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable, Unknown

from cosim.errors import SystemDefinitionError
from cosim.fmu_info import FmuInfo, connection_problem, feed, read_fmu_info
from cosim.paths import SSD_NAME, require_fmus
from cosim.ssp import read_loop
from cosim.system import split_name

from .paths import FMU_DIR, ssp_source_dir

COMPONENTS, CONNECTIONS = read_loop(ssp_source_dir() / SSD_NAME)
"""The paper loop of the SSP sources (``ssp/SystemStructure.ssd``): (instance, FMU file stem) and
(source, target), in document order, the order the container updates the connections in."""

CONTAINER_NAME = "FuzzyDSCPlatformSystem"
FIXED_STEP = 1e-3
"""Internal step of the container [s]; every communication step must be a whole multiple of it."""

PARAMETERS: tuple[str, ...] = (
    "controller.use_fuzzy",
    "controller.k1",
    "controller.k2",
    "controller.tau",
    "plant.m_h",
    "plant.x_h",
)
"""Parameters the container exposes, each mapped to one component parameter."""

OUTPUTS: tuple[str, ...] = (
    *(f"plant.{n}" for n in ("l1", "l2", "l3", "gamma", "pz", "alpha", "beta")),
    *(f"controller.{n}" for n in ("F1", "F2", "F3", "tau_gamma", "e_l1", "e_l2", "e_l3", "e_gamma")),
    *(f"reference.{n}_ref" for n in ("pz", "alpha", "beta", "gamma")),
)
"""Outputs the container exposes, each an alias of one component output."""

_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def _connector(variable: ModelVariable) -> ModelVariable:
    """A stand-in for a connection end: fmpy 0.3.32's ``write_configuration`` writes a connection's
    ``variableType`` as the FMI 2 type name (``Real``), which the container binary rejects (it expects
    ``Float64``, ``Int32``, ...); only ``type``, ``shape`` and ``valueReference`` are read."""
    return ModelVariable(
        name=variable.name,
        valueReference=variable.valueReference,
        type=_TYPES.get(variable.type, variable.type),
        shape=variable.shape,
    )


def _start_literal(variable: ModelVariable) -> str | None:
    """The component's start value as the container writes it (Rust parses ``true``/``false``)."""
    if variable.start is None:
        return None
    text = str(variable.start).strip()
    if variable.type == "Boolean":
        return "true" if text.lower() in ("true", "1") else "false"
    return text


def container_configuration(
    fmu_dir: Path | str = FMU_DIR,
    connections: Sequence[tuple[str, str]] = CONNECTIONS,
    parameters: Iterable[str] = PARAMETERS,
    outputs: Iterable[str] = OUTPUTS,
    fixed_step: float = FIXED_STEP,
) -> Configuration:
    """The fmpy container configuration of the closed loop built from the FMUs in ``fmu_dir``."""
    paths = require_fmus(fmu_dir, [stem for _, stem in COMPONENTS])
    components: dict[str, Component] = {}
    infos: dict[str, FmuInfo] = {}
    for instance, stem in COMPONENTS:
        infos[instance] = read_fmu_info(paths[stem], instance)
        md = infos[instance].model_description
        components[instance] = Component(name=instance, filename=paths[stem], modelDescription=md)
    variables = {
        instance: {v.name: v for v in component.modelDescription.modelVariables}
        for instance, component in components.items()
    }

    def resolve(name: str) -> tuple[Component, ModelVariable]:
        instance, variable = split_name(name)
        if instance not in components:
            raise SystemDefinitionError(
                f"{name}: unknown component {instance!r}; components: {', '.join(components)}"
            )
        infos[instance].variable(variable, instance)
        return components[instance], variables[instance][variable]

    model_variables = [
        ModelVariable(
            name="time",
            type="Real",
            causality="independent",
            variability="continuous",
            description="Simulation time",
        )
    ]
    mappings: dict[ModelVariable, list[tuple[Component, ModelVariable]]] = {}
    exposed_outputs: list[ModelVariable] = []
    units: set[str] = set()
    exposed = [*((name, "parameter") for name in parameters), *((name, "output") for name in outputs)]
    for name, causality in exposed:
        component, source = resolve(name)
        if source.causality != causality:
            article = "an" if causality == "output" else "a"
            raise SystemDefinitionError(f"{name} is a {source.causality}, not {article} {causality}")
        variable = ModelVariable(
            name=name,
            type=source.type,
            causality=causality,
            variability=source.variability,
            initial="exact" if causality == "parameter" else "calculated",
            start=_start_literal(source) if causality == "parameter" else None,
            unit=source.unit,
            description=source.description,
        )
        model_variables.append(variable)
        mappings[variable] = [(component, source)]
        if causality == "output":
            exposed_outputs.append(variable)
        units.add(source.unit)

    links = []
    fed: dict[str, str] = {}
    for source_name, target_name in connections:
        source_component, source = resolve(source_name)
        target_component, target = resolve(target_name)
        problem = connection_problem(
            infos[source_component.name].variables[source.name],
            infos[target_component.name].variables[target.name],
            source_name,
            target_name,
        ) or feed(fed, source_name, target_name)
        if problem:
            raise SystemDefinitionError(f"connection {source_name} -> {target_name}: {problem}")
        links.append(
            Connection(source_component, [_connector(source)], target_component, [_connector(target)])
        )

    unit_definitions: dict[str, Any] = {}
    for component in components.values():
        for unit in component.modelDescription.unitDefinitions:
            if unit.name in units:
                unit_definitions.setdefault(unit.name, unit)
    token = uuid.uuid5(
        uuid.NAMESPACE_URL,
        "fdsc:"
        + CONTAINER_NAME
        + ":"
        + ":".join(c.modelDescription.guid for c in components.values())
        + ":"
        + ":".join(f"{s}>{t}" for s, t in connections)
        + f":{fixed_step!r}:"
        + ",".join(v.name for v in model_variables),
    )
    description = ModelDescription(
        fmiVersion="2.0",
        modelName=CONTAINER_NAME,
        instantiationToken="{" + str(token) + "}",
        description="Fuzzy-DSC 4-DOF driving-simulator platform closed loop (reference, controller, plant) "
        "as one co-simulation FMU; fmpy container, internal fixed step "
        f"{fixed_step:g} s",
        author="fdsc developers",
        version="0.1.0",
        license="MIT",
        generationTool="fdsc fmu_export.container (fmpy.container_fmu)",
        variableNamingConvention="structured",
        defaultExperiment=DefaultExperiment(startTime="0", stopTime="10", stepSize=repr(fixed_step)),
        coSimulation=CoSimulation(
            modelIdentifier="container_fmu", fixedInternalStepSize=fixed_step, needsExecutionTool=True
        ),
        unitDefinitions=sorted(unit_definitions.values(), key=lambda u: u.name),
        modelVariables=model_variables,
    )
    description.outputs = [Unknown(variable=v, dependencies=[]) for v in exposed_outputs]
    description.initialUnknowns = [Unknown(variable=v) for v in exposed_outputs]
    return Configuration(
        parallelDoStep=False,
        modelDescription=description,
        components=list(components.values()),
        connections=links,
        variableMappings=mappings,
    )


def build_container(
    target: Path | str, fmu_dir: Path | str = FMU_DIR, connections: Sequence[tuple[str, str]] = CONNECTIONS
) -> Path:
    """Write the container FMU ``target`` from the FMUs in ``fmu_dir`` and return its path.

    ``connections`` (default :data:`CONNECTIONS`) also fixes the order in which the
    container updates them after each step, which decides its coupling scheme (see the module docstring).
    """
    target = Path(target).resolve()
    target.parent.mkdir(parents=True, exist_ok=True)
    config = container_configuration(fmu_dir, connections)
    # create_container_fmu deletes and refills unzipdir, zips it and renames the zip to ``filename``:
    # work next to the target so that the rename stays on one file system
    work = Path(tempfile.mkdtemp(prefix=f".{target.stem}_", dir=target.parent))
    try:
        archive = work / "archive.fmu"
        unzipdir = work / "content"
        unzipdir.mkdir()
        create_container_fmu(config, unzipdir, archive)
        # shutil.make_archive writes Container.zip inside the folder it zips; drop it if it got in
        with zipfile.ZipFile(archive) as source:
            names = [n for n in source.namelist() if n != "Container.zip"]
            if len(names) != len(source.namelist()):
                cleaned = work / "cleaned.fmu"
                with zipfile.ZipFile(cleaned, "w", zipfile.ZIP_DEFLATED) as out:
                    for name in names:
                        out.writestr(source.getinfo(name), source.read(name))
                archive = cleaned
        archive.replace(target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target
