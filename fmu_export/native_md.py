"""The XML of the native FMUs: ``modelDescription.xml`` (FMI 2.0 or 3.0) and ``sources/buildDescription.xml``.

One writer per file, parameterised by the FMI version, from the same :class:`~fmu_support.variables.FmuTable`
as the Python flavour: the same names, causalities, variabilities, units, descriptions, start values
(Real/Float64 written ``{:.16g}`` as pythonfmu does), output dependencies, log categories and default
experiment. FMI 3.0 differs only where the standard does: typed elements (``Float64``, ``Int32``, ``Boolean``,
``String`` with a ``Start`` child), an ``instantiationToken`` instead of the ``guid``, the independent variable
``time`` (value reference :func:`time_value_reference`, after the table's), ``ModelStructure/Output`` by value
reference, and the build description instead of ``SourceFiles``.
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from fmu_support.variables import DEFAULT_EXPERIMENT, UNIT_BASES, FmuTable, Variable

FMI_VERSIONS = ("2.0", "3.0")
LOG_CATEGORY_NAMES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll")
"""The log categories of the Python flavour (pythonfmu's), which the native layer uses too."""
_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def log_categories(fmi_version: str = "2.0") -> dict[str, str]:
    """Log category names and their descriptions, in the words of the FMI version."""
    prefix = "fmi2" if fmi_version == "2.0" else "fmi3"
    statuses = ("Warning", "Discard", "Error", "Fatal")
    out = {
        name: f"Log messages with {prefix}{status} status."
        for name, status in zip(LOG_CATEGORY_NAMES, statuses)
    }
    out["logAll"] = "Log all messages."
    return out


LOG_CATEGORIES = log_categories("2.0")


def time_value_reference(table: FmuTable) -> int:
    """The value reference of FMI 3.0's independent variable ``time``: the first after the table's."""
    return len(table.variables)


def fmi3_type(variable: Variable) -> str:
    """The FMI 3.0 element of a table type (``Real`` -> ``Float64``, ``Integer`` -> ``Int32``)."""
    return _FMI3_TYPES[variable.type]


def _check_version(fmi_version: str) -> None:
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version must be one of {FMI_VERSIONS}, got {fmi_version!r}")


def real_start(value: float) -> str:
    """Start value as written by pythonfmu (``{:.16g}``), the text of the modelDescription."""
    return f"{float(value):.16g}"


def start_text(variable: Variable) -> str:
    """The ``start`` attribute of a variable (both FMI versions write it the same way)."""
    if variable.type == "Real":
        return real_start(variable.start)  # type: ignore[arg-type]
    if variable.type == "Boolean":
        return "true" if variable.start else "false"
    if variable.type == "Integer":
        return str(int(variable.start))
    return str(variable.start)


def _variable(parent: Element, vr: int, v: Variable, fmi_version: str) -> None:
    attributes = {"name": v.name, "valueReference": str(vr)}
    if v.description:
        attributes["description"] = v.description
    attributes["causality"] = v.causality
    attributes["variability"] = v.variability
    if v.causality == "output":
        attributes["initial"] = "exact"
    typed = {"start": start_text(v)} if v.type != "String" or fmi_version == "2.0" else {}
    if v.unit:
        typed["unit"] = v.unit
    if fmi_version == "2.0":
        SubElement(SubElement(parent, "ScalarVariable", attributes), v.type, typed)
        return
    element = SubElement(parent, fmi3_type(v), {**attributes, **typed})
    if v.type == "String":
        SubElement(element, "Start", value=str(v.start))


def model_description(
    table: FmuTable, guid: str, source_files: Sequence[str] = (), fmi_version: str = "2.0"
) -> str:
    """The modelDescription.xml of the native flavour (the Python flavour's variables and structure).

    ``guid``: the GUID (FMI 2.0) or instantiationToken (FMI 3.0); ``source_files``: FMI 2.0's SourceFiles
    (FMI 3.0 lists them in ``sources/buildDescription.xml``, see :func:`build_description`).
    """
    _check_version(fmi_version)
    fmi2 = fmi_version == "2.0"
    root = Element(
        "fmiModelDescription",
        {
            "fmiVersion": fmi_version,
            "modelName": table.model_name,
            "guid" if fmi2 else "instantiationToken": guid,
            "generationTool": "fdsc fmu_export.native_build",
            "variableNamingConvention": "structured",
            "description": table.description,
            "author": table.author,
            "license": table.license,
            "version": table.version,
        },
    )
    state = "FMUstate" if fmi2 else "FMUState"
    capabilities = {
        "modelIdentifier": table.model_name,
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs" if fmi2 else "canReturnEarlyAfterIntermediateUpdate": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        f"canGetAndSet{state}": "true",
        f"canSerialize{state}": "true",
    }
    if fmi2:
        capabilities["canNotUseMemoryManagementFunctions"] = "true"
    else:
        capabilities.update(hasEventMode="false", providesIntermediateUpdate="false")
    cosim = SubElement(root, "CoSimulation", capabilities)
    if fmi2:
        files = SubElement(cosim, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", name=name)
    units = table.units() if fmi2 else sorted({*table.units(), "s"})  # FMI 3.0: the unit of time too
    if units:
        definitions = SubElement(root, "UnitDefinitions")
        for unit in units:
            element = SubElement(definitions, "Unit", name=unit)
            bases = UNIT_BASES[unit]
            if bases:
                SubElement(element, "BaseUnit", {k: str(v) for k, v in bases.items()})
    categories = SubElement(root, "LogCategories")
    for name, text in log_categories(fmi_version).items():
        SubElement(categories, "Category", name=name, description=text)
    SubElement(
        root,
        "DefaultExperiment",
        {
            "startTime": str(DEFAULT_EXPERIMENT["start_time"]),
            "stopTime": str(DEFAULT_EXPERIMENT["stop_time"]),
            "stepSize": str(DEFAULT_EXPERIMENT["step_size"]),
        },
    )
    variables = SubElement(root, "ModelVariables")
    if not fmi2:
        SubElement(
            variables,
            "Float64",
            name="time",
            valueReference=str(time_value_reference(table)),
            causality="independent",
            variability="continuous",
            description="Simulation time",
            unit="s",
        )
    for vr, v in enumerate(table.variables):
        _variable(variables, vr, v, fmi_version)
    structure = SubElement(root, "ModelStructure")
    outputs = [vr for vr, v in enumerate(table.variables) if v.causality == "output"]
    node = SubElement(structure, "Outputs") if fmi2 and outputs else structure
    for vr in outputs:
        inputs = table.variables[vr].depends_on
        # FMI 2.0 counts variables from 1 in the order of ModelVariables, FMI 3.0 names value references
        offset = 1 if fmi2 else 0
        attributes = {
            "index" if fmi2 else "valueReference": str(vr + offset),
            "dependencies": " ".join(str(table.index[i] + offset) for i in inputs),
        }
        if inputs:
            attributes["dependenciesKind"] = " ".join("dependent" for _ in inputs)
        SubElement(node, "Unknown" if fmi2 else "Output", attributes)
    # outputs are initial="exact": no InitialUnknowns (nor, without states, derivatives or event indicators)
    indent(root, space="\t")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode") + "\n"


BUILD_PLATFORMS = (("x86_64-linux", True), ("aarch64-linux", True), ("x86_64-windows", False))
"""The build description's platforms (FMI 3.0 tuples) and whether each links the maths library ``m``."""


def build_description(table: FmuTable, c_files: Sequence[str]) -> str:
    """FMI 3.0's ``sources/buildDescription.xml``: one configuration per platform the FMU ships a binary
    for, each with the C99 files and the include folder; the Linux ones link libm, the Windows one links no
    maths library (the C runtime has the functions, and a Windows tool chain has no ``m``).

    The first configuration (x86_64-linux) is the one fmpy 0.3.32 reads; its CMake build (``fmpy compile``)
    reads only the source files and preprocessor definitions: a binary it builds does not link libm itself.
    """
    root = Element("fmiBuildDescription", fmiVersion="3.0")
    for platform, maths in BUILD_PLATFORMS:
        configuration = SubElement(
            root, "BuildConfiguration", modelIdentifier=table.model_name, platform=platform
        )
        files = SubElement(configuration, "SourceFileSet", language="C99")
        for name in c_files:
            SubElement(files, "SourceFile", name=name)
        SubElement(files, "IncludeDirectory", name=".")
        if maths:
            SubElement(
                configuration, "Library", name="m", external="true", description="the C maths library (libm)"
            )
    indent(root, space="\t")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode") + "\n"
