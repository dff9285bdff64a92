"""Build the native (C) flavour of the project's FMUs from the same variable tables as the Python flavour.

Per FMU, from its :class:`~fmu_support.variables.FmuTable`: a config header ``fdsc_config.h`` (value
references ``vr_<name>``, types, causalities, variabilities, start values, names, units) for the shared FMI
layer of ``fmu_support/native``, and a ``modelDescription.xml`` with the Python flavour's variables, units,
descriptions, start values and output dependencies (no ``needsExecutionTool``, FMU state supported,
``SourceFiles``). The C sources go into ``sources/`` (flat, with the FMI 2.0 headers), so that an importer
can rebuild ``binaries/`` from them alone (``fmpy compile``); here gcc compiles
``binaries/<platform>/<id>.so`` from exactly those files.

Every function takes ``fmi_version`` (``"2.0"``, the default, or ``"3.0"``): the FMI 3.0 flavour is the same
model over ``fmi3Functions.c``, with the FMI 3.0 headers, ``binaries/x86_64-linux`` and
``sources/buildDescription.xml`` (the XML writers are in :mod:`cosim.native_md`).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import logging
import os
import shutil
import stat
import subprocess
import tempfile
import uuid
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import fmpy

from fmu_support.variables import FmuTable

from .native_md import build_description, model_description, time_value_reference
from .paths import NATIVE_FMU_DIR

ROOT = Path(__file__).resolve().parent.parent
FMI_LAYER = ROOT / "fmu_support" / "native"
LAYER_SOURCES = ("fdsc_repr.c", "fdsc_instance.c", "fmi2Functions.c")
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
FMI3_WORDS = {
    "FDSC_API": "fmi3",
    "FDSC_REAL_NAME": "Float64",
    "FDSC_INTEGER_NAME": "Int32",
    "FDSC_STATE_NAME": "FMUState",
    "FDSC_DESERIALIZE_NAME": "Deserialize",
    "FDSC_STATE_TAG": "FDS3",
    "FDSC_TOKEN_NAME": "instantiationToken",
    "FDSC_INSTANTIATE_NAME": "fmi3InstantiateCoSimulation",
}
"""The FMI 3.0 words of the shared layer's messages (fdsc_instance.c defaults to FMI 2.0's)."""
CFLAGS = (
    "-std=c99",
    "-O2",
    "-ffp-contract=off",
    "-fvisibility=hidden",
    "-fPIC",
    "-Wall",
    "-Wextra",
    "-pedantic",
)
LDFLAGS = ("-shared", "-Wl,-z,defs", "-lm")
GUID_NAMESPACE = uuid.UUID("5b0f3c2e-4d1a-5e8b-9c57-fd5c0a7e1f11")
"""Namespace of the uuid5 GUIDs: a GUID is a function of the variable table and the C sources."""

log = logging.getLogger(__name__)

_C_TYPES = {
    "Real": "FDSC_REAL",
    "Integer": "FDSC_INTEGER",
    "Boolean": "FDSC_BOOLEAN",
    "String": "FDSC_STRING",
}
_C_CAUSALITIES = {
    "parameter": "FDSC_PARAMETER",
    "input": "FDSC_INPUT",
    "output": "FDSC_OUTPUT",
    "local": "FDSC_LOCAL",
}
_C_VARIABILITIES = {
    "fixed": "FDSC_FIXED",
    "tunable": "FDSC_TUNABLE",
    "discrete": "FDSC_DISCRETE",
    "continuous": "FDSC_CONTINUOUS",
    "constant": "FDSC_CONSTANT",
}


@dataclass(frozen=True)
class NativeRecipe:
    """One native FMU: its variable table (``module:attribute``) and the C sources of its core and adapter."""

    name: str
    table: str | FmuTable
    """The FmuTable, or where to import it from (``module:attribute``)."""
    sources: tuple[str, ...]
    """C files relative to the repository root (the layer's files are added); their folders' headers go too."""

    def load_table(self) -> FmuTable:
        """The FmuTable of :attr:`table` (imported when it is named)."""

        if isinstance(self.table, FmuTable):
            return self.table
        module, attribute = self.table.split(":")
        return getattr(importlib.import_module(module), attribute)

    def source_paths(self, fmi_version: str = "2.0") -> list[Path]:
        """Every C source and header that goes into ``sources/``, layer first, without duplicates."""
        files = [FMI_LAYER / "fdsc_fp.h", FMI_LAYER / "fdsc_repr.h", FMI_LAYER / "fdsc_instance.h"]
        files += [FMI_LAYER / s for s in layer_sources(fmi_version)]
        folders: list[Path] = []
        for source in self.sources:
            path = ROOT / source
            files.append(path)
            if path.parent not in folders:
                folders.append(path.parent)
        for folder in folders:
            files += sorted(folder.glob("*.h"))
        unique: list[Path] = []
        for path in files:
            if path not in unique:
                unique.append(path)
        names = [p.name for p in unique]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"{self.name}: sources/ is flat, but these names occur twice: {duplicates}")
        return unique


def layer_sources(fmi_version: str = "2.0") -> tuple[str, ...]:
    """The shared layer's C files for an FMI version (fmi2Functions.c or fmi3Functions.c)."""
    if fmi_version not in ("2.0", "3.0"):
        raise ValueError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    return LAYER_SOURCES if fmi_version == "2.0" else (*LAYER_SOURCES[:-1], "fmi3Functions.c")


RECIPES: tuple[NativeRecipe, ...] = (
    NativeRecipe(
        "Platform4DOF",
        "plant_fmu.variables:PLATFORM",
        (
            "plant_fmu/native/dynamics_generated.c",
            "fmu_support/native/common/kinematics.c",
            "plant_fmu/native/platform.c",
            "plant_fmu/native/noise.c",
            "plant_fmu/native/model.c",
        ),
    ),
    NativeRecipe(
        "FuzzyDSCController",
        "controller_fmu.variables:CONTROLLER",
        (
            "plant_fmu/native/dynamics_generated.c",
            "fmu_support/native/common/kinematics.c",
            "fmu_support/native/common/fdsc_message.c",
            "controller_fmu/native/robot.c",
            "controller_fmu/native/fuzzy.c",
            "controller_fmu/native/dsc_core.c",
            "controller_fmu/native/dsc.c",
            "controller_fmu/native/observer_dsc.c",
            "controller_fmu/native/controller_model.c",
        ),
    ),
    NativeRecipe(
        "MotionReference",
        "controller_fmu.variables:REFERENCE",
        (
            "fmu_support/native/common/kinematics.c",
            "fmu_support/native/common/fdsc_message.c",
            "controller_fmu/native/robot.c",
            "fmu_support/native/common/csv_table.c",
            "controller_fmu/native/reference.c",
            "controller_fmu/native/reference_model.c",
        ),
    ),
    NativeRecipe(
        "VehicleManoeuvre",
        "vehicle_fmu.variables:VEHICLE_MANOEUVRE",
        (
            "fmu_support/native/common/fdsc_message.c",
            "fmu_support/native/common/csv_table.c",
            "vehicle_fmu/native/vehicle_parameters.c",
            "vehicle_fmu/native/single_track.c",
            "vehicle_fmu/native/manoeuvres.c",
            "vehicle_fmu/native/signal_table.c",
            "vehicle_fmu/native/vehicle_core.c",
            "vehicle_fmu/native/vehicle_model.c",
        ),
    ),
    NativeRecipe(
        "MotionCueing",
        "cueing_fmu.variables:MOTION_CUEING",
        (
            "fmu_support/native/common/kinematics.c",
            "fmu_support/native/common/fdsc_message.c",
            "cueing_fmu/native/linear.c",
            "cueing_fmu/native/perception.c",
            "cueing_fmu/native/mpc.c",
            "cueing_fmu/native/washout.c",
            "cueing_fmu/native/cueing_model.c",
        ),
    ),
)


# ---------------------------------------------------------------------------------------------- text
def _c_string(text: str) -> str:
    """A C string literal of ``text`` (ASCII; other bytes as octal escapes)."""
    out = []
    for byte in text.encode("utf-8"):
        char = chr(byte)
        if char in '"\\':
            out.append("\\" + char)
        elif 32 <= byte < 127 and char != "?":  # no '?' (trigraphs)
            out.append(char)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def c_identifier(name: str) -> str:
    """The value-reference constant of a variable: ``vr_`` + its name with other characters as ``_``."""
    return "vr_" + "".join(c if c.isalnum() or c == "_" else "_" for c in name)


def table_digest(table: FmuTable) -> dict:
    """Everything of a table that reaches the FMU, as plain data (the GUID hashes it)."""
    return {
        "model_name": table.model_name,
        "description": table.description,
        "author": table.author,
        "version": table.version,
        "license": table.license,
        "variables": [
            [
                v.name,
                v.type,
                v.causality,
                v.variability,
                float(v.start).hex() if v.type == "Real" else v.start,
                v.unit,
                v.description,
                list(v.depends_on),
            ]
            for v in table.variables
        ],
    }


def native_guid(table: FmuTable, sources: Sequence[Path] = (), fmi_version: str = "2.0") -> str:
    """Deterministic GUID (FMI 3.0: instantiationToken): uuid5 of the table and the content of the C sources."""
    digest = hashlib.sha256(json.dumps(table_digest(table), sort_keys=True).encode())
    if fmi_version != "2.0":
        digest.update(f"fmi {fmi_version}".encode())
    for path in sources:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return "{" + str(uuid.uuid5(GUID_NAMESPACE, digest.hexdigest())) + "}"


def config_header(table: FmuTable, guid: str, fmi_version: str = "2.0") -> str:
    """The C config header (``fdsc_config.h``) of the shared FMI layer for one FMU.

    ``guid``: the GUID, or for FMI 3.0 the instantiationToken (then the header also names the FMI 3.0 words
    of the layer's messages and the value reference of ``time``).
    """
    lines = [
        f"/* {table.model_name}: generated by cosim/native_build.py from its FmuTable; do not edit. */",
        "#ifndef FDSC_CONFIG_H",
        "#define FDSC_CONFIG_H",
        "",
        f"#define FDSC_MODEL_NAME {_c_string(table.model_name)}",
        f"#define FDSC_GUID {_c_string(guid)}",
        f"#define FDSC_N_VARIABLES {len(table.variables)}",
        "",
    ]
    if fmi_version != "2.0":
        lines += [f"/* FMI {fmi_version} */"]
        lines += [f"#define {name} {_c_string(text)}" for name, text in FMI3_WORDS.items()]
        lines += [
            f"#define FDSC_TIME_VR {time_value_reference(table)}u /* the independent variable time */",
            "",
        ]
    lines += [
        "/* value references */",
        "enum {",
    ]
    identifiers: set[str] = set()
    for vr, v in enumerate(table.variables):
        identifier = c_identifier(v.name)
        if identifier in identifiers:
            raise ValueError(f"{table.model_name}: two variables map to the C name {identifier}")
        identifiers.add(identifier)
        unit = f" [{v.unit}]" if v.unit else ""
        lines.append(f"    {identifier} = {vr}, /* {v.type} {v.causality}{unit} */")
    lines += [
        "};",
        "",
        "/* name, type, causality, variability, unit, Real start, Integer/Boolean start, String start */",
    ]
    rows = []
    for v in table.variables:
        real = float(v.start).hex() if v.type == "Real" else "0.0"
        integer = int(v.start) if v.type in ("Integer", "Boolean") else 0
        string = _c_string(str(v.start)) if v.type == "String" else "0"
        rows.append(
            f"    {{{_c_string(v.name)}, {_C_TYPES[v.type]}, {_C_CAUSALITIES[v.causality]}, "
            f"{_C_VARIABILITIES[v.variability]}, {_c_string(v.unit or '')}, {real}, {integer}, {string}}}"
        )
    lines.append("#define FDSC_VARIABLE_TABLE \\")
    lines.append("    { \\")
    lines += [row + ", \\" for row in rows[:-1]] + [rows[-1] + " \\"]
    lines += ["    }", "", "#endif", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- build
def fmi2_header_dir() -> Path:
    """The FMI 2.0 headers (fmpy ships them in ``fmpy/c-code``)."""
    return fmi_header_dir("2.0")


def fmi_header_dir(fmi_version: str = "2.0") -> Path:
    """The folder of the FMI 2.0 or 3.0 headers (fmpy ships both in ``fmpy/c-code``)."""
    directory = Path(fmpy.__file__).parent / "c-code"
    headers = FMI2_HEADERS if fmi_version == "2.0" else FMI3_HEADERS
    missing = [h for h in headers if not (directory / h).is_file()]
    if missing:
        raise FileNotFoundError(
            f"fmpy {fmpy.__version__} ships no FMI {fmi_version} headers {missing} in {directory}"
        )
    return directory


def platform_folder(fmi_version: str = "2.0") -> tuple[str, str]:
    """The binaries folder of this platform and its shared-library suffix.

    FMI 2.0: ``linux64``, FMI 3.0: ``x86_64-linux`` (the platform tuple); ``.so``.
    """
    folder = fmpy.platform if fmi_version == "2.0" else fmpy.platform_tuple
    return folder, fmpy.sharedLibraryExtension


def stage_sources(
    recipe: NativeRecipe, sources_dir: Path, fmi_version: str = "2.0"
) -> tuple[FmuTable, str, list[str]]:
    """Copy the recipe's C files, the FMI headers and the generated config into ``sources_dir``.

    Returns the table, the GUID (FMI 3.0: instantiationToken) and the names of the .c files (FMI 2.0's
    SourceFiles; FMI 3.0 also gets ``buildDescription.xml`` listing them).
    """
    table = recipe.load_table()
    paths = recipe.source_paths(fmi_version)
    missing = [str(p.relative_to(ROOT)) for p in paths if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"{recipe.name}: C sources missing: {', '.join(missing)}")
    guid = native_guid(table, paths, fmi_version)
    sources_dir.mkdir(parents=True, exist_ok=True)
    for path in paths:
        shutil.copyfile(path, sources_dir / path.name)
    headers = fmi_header_dir(fmi_version)
    for name in FMI2_HEADERS if fmi_version == "2.0" else FMI3_HEADERS:
        shutil.copyfile(headers / name, sources_dir / name)
    (sources_dir / "fdsc_config.h").write_text(config_header(table, guid, fmi_version))
    c_files = [p.name for p in paths if p.suffix == ".c"]
    if fmi_version != "2.0":
        (sources_dir / "buildDescription.xml").write_text(build_description(table, c_files))
    return table, guid, c_files


def compile_binary(
    sources_dir: Path, c_files: Sequence[str], target: Path, extra_flags: Sequence[str] = ()
) -> Path:
    """Compile ``c_files`` of ``sources_dir`` into the shared library ``target`` (gcc, or $CC)."""
    compiler = os.environ.get("CC", "gcc")
    if shutil.which(compiler) is None:
        raise FileNotFoundError(f"C compiler {compiler!r} not found (set CC)")
    target.parent.mkdir(parents=True, exist_ok=True)
    command = [
        compiler,
        *CFLAGS,
        *extra_flags,
        f"-I{sources_dir}",
        "-o",
        str(target),
        *(str(sources_dir / c) for c in c_files),
        *LDFLAGS,
    ]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"compiling {target.name} failed:\n{done.stderr}")
    if done.stderr.strip():
        log.warning("compiler warnings for %s:\n%s", target.name, done.stderr)
    return target


def _zip_folder(folder: Path, target: Path) -> None:
    partial = target.with_name(target.name + ".partial")
    try:
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(p for p in folder.rglob("*") if p.is_file()):
                info = zipfile.ZipInfo(path.relative_to(folder).as_posix(), date_time=(2020, 1, 1, 0, 0, 0))
                mode = 0o755 if path.suffix in (".so", ".dylib", ".dll") else 0o644
                info.external_attr = (stat.S_IFREG | mode) << 16
                info.compress_type = zipfile.ZIP_DEFLATED
                archive.writestr(info, path.read_bytes())
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)


def build_native_fmu(
    recipe: NativeRecipe,
    dest: Path = NATIVE_FMU_DIR,
    extra_flags: Sequence[str] = (),
    binary: bool = True,
    fmi_version: str = "2.0",
) -> Path:
    """Generate, compile and zip one native FMU (FMI 2.0 or 3.0) into ``dest/<name>.fmu``; return its path.

    ``extra_flags`` go to the compiler (e.g. sanitizers for tests); ``binary=False`` ships sources only.
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / f"{recipe.name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"fdsc_native_{recipe.name}_") as stage_name:
        stage = Path(stage_name)
        table, guid, c_files = stage_sources(recipe, stage / "sources", fmi_version)
        description = model_description(table, guid, c_files, fmi_version)
        (stage / "modelDescription.xml").write_text(description)
        if binary:
            folder, suffix = platform_folder(fmi_version)
            compile_binary(
                stage / "sources",
                c_files,
                stage / "binaries" / folder / f"{recipe.name}{suffix}",
                extra_flags,
            )
        _zip_folder(stage, target)
    log.info("built %s", target)
    return target


def build_native_fmus(
    dest: Path = NATIVE_FMU_DIR, extra_flags: Sequence[str] = (), fmi_version: str = "2.0"
) -> list[Path]:
    """Build every native FMU of the project (FMI 2.0 or 3.0) into ``dest``."""
    return [build_native_fmu(r, dest, extra_flags, fmi_version=fmi_version) for r in RECIPES]
