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
``sources/buildDescription.xml`` (the XML writers are in :mod:`fmu_export.native_md`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import stat
import subprocess
import tempfile
import uuid
import zipfile
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import fmpy

from cosim.native_loop.library import CFLAGS, FMI2_HEADERS, LDFLAGS
from fmu_support.recipe import ROOT, FmuRecipe
from fmu_support.variables import FmuTable

from .native_md import build_description, model_description, time_value_reference
from .paths import NATIVE_FMU_DIR
from .recipes import RECIPES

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
GUID_NAMESPACE = uuid.UUID("5b0f3c2e-4d1a-5e8b-9c57-fd5c0a7e1f11")
"""Namespace of the uuid5 GUIDs: a GUID is a function of the variable table and the C sources."""

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Platform:
    """A platform the native FMUs carry a binary for: its folders, compiler and link flags."""

    name: str
    """The FMI 3.0 platform tuple (``x86_64-linux``): the FMI 3.0 binaries folder and the platform's name."""
    fmi2_folder: str
    """The FMI 2.0 binaries folder (FMI 2.0.4: the FMI 3.0 tuple where FMI 2.0 names none)."""
    compiler: str
    """The C compiler (the host platform: ``$CC`` when set)."""
    package: str
    """The Debian package of the compiler (what to install when it is missing)."""
    suffix: str
    """The shared-library suffix."""
    ldflags: tuple[str, ...]
    """The link flags (after the sources)."""

    def folder(self, fmi_version: str = "2.0") -> str:
        """The binaries folder of this platform in an FMU of ``fmi_version``."""
        return self.fmi2_folder if fmi_version == "2.0" else self.name

    def compiler_command(self) -> str:
        """The compiler to run (``$CC`` for the host platform when set)."""
        if self.name == HOST_PLATFORM:
            return os.environ.get("CC", self.compiler)
        return self.compiler


HOST_PLATFORM = "x86_64-linux"
"""The platform the build runs on (and whose binaries the Python hosts here load)."""
WINDOWS_LDFLAGS = ("-shared", "-Wl,--no-insert-timestamp", "-Wl,--disable-auto-image-base", "-lm")
"""mingw-w64's link flags: no time stamp and a fixed image base (a rebuild is byte for byte the same); its
ld refuses ``-z defs`` (a PE DLL has no undefined symbols anyway)."""
PLATFORMS = (
    Platform(HOST_PLATFORM, "linux64", "gcc", "gcc", ".so", LDFLAGS),
    Platform(
        "aarch64-linux", "aarch64-linux", "aarch64-linux-gnu-gcc", "gcc-aarch64-linux-gnu", ".so", LDFLAGS
    ),
    Platform(
        "x86_64-windows", "win64", "x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64", ".dll", WINDOWS_LDFLAGS
    ),
)
"""Every platform ``fdsc build`` can compile for (FMI 2.0 folders ``linux64``, ``aarch64-linux``, ``win64``)."""
PLATFORM_NAMES = tuple(p.name for p in PLATFORMS)


def platform(name: str) -> Platform:
    """The :class:`Platform` named ``name`` (an FMI 3.0 tuple or an FMI 2.0 folder)."""
    for candidate in PLATFORMS:
        if name in (candidate.name, candidate.fmi2_folder):
            return candidate
    raise ValueError(f"unknown platform {name!r}; known: {', '.join(PLATFORM_NAMES)}")


def missing_reason(target: Platform) -> str | None:
    """Why ``target`` cannot be built here (its compiler is not on PATH), or None when it can."""
    compiler = target.compiler_command()
    if shutil.which(compiler) is None:
        return f"its C compiler {compiler} is not on PATH (Debian package {target.package})"
    return None


def available_platforms(names: Iterable[str] | None = None) -> tuple[tuple[str, ...], dict[str, str]]:
    """Of ``names`` (default: every platform), those whose compiler is found, and why each other is left out."""
    chosen = [platform(n).name for n in (PLATFORM_NAMES if names is None else names)]
    found, left_out = [], {}
    for name in dict.fromkeys(chosen):
        reason = missing_reason(platform(name))
        if reason is None:
            found.append(name)
        else:
            left_out[name] = reason
    return tuple(found), left_out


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
        f"/* {table.model_name}: generated by fmu_export/native_build.py from its FmuTable; do not edit. */",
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
    recipe: FmuRecipe, sources_dir: Path, fmi_version: str = "2.0"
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
    sources_dir: Path,
    c_files: Sequence[str],
    target: Path,
    extra_flags: Sequence[str] = (),
    platform_name: str = HOST_PLATFORM,
) -> Path:
    """Compile ``c_files`` of ``sources_dir`` into the shared library ``target`` for ``platform_name``
    (x86_64-linux: gcc, or $CC; the others: their cross compiler)."""
    target_platform = platform(platform_name)
    compiler = target_platform.compiler_command()
    if shutil.which(compiler) is None:
        if target_platform.name == HOST_PLATFORM:
            raise FileNotFoundError(f"C compiler {compiler!r} not found (set CC)")
        raise FileNotFoundError(f"{target_platform.name}: {missing_reason(target_platform)}")
    target.parent.mkdir(parents=True, exist_ok=True)
    command = [
        compiler,
        *CFLAGS,
        *extra_flags,
        f"-I{sources_dir}",
        "-o",
        str(target),
        *(str(sources_dir / c) for c in c_files),
        *target_platform.ldflags,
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
    recipe: FmuRecipe,
    dest: Path = NATIVE_FMU_DIR,
    extra_flags: Sequence[str] = (),
    binary: bool = True,
    fmi_version: str = "2.0",
    platforms: Sequence[str] = (HOST_PLATFORM,),
) -> Path:
    """Generate, compile and zip one native FMU (FMI 2.0 or 3.0) into ``dest/<name>.fmu``; return its path.

    ``extra_flags`` go to the compiler (e.g. sanitizers for tests); ``binary=False`` ships sources only;
    ``platforms``: a binary for each (:data:`PLATFORMS`; their compilers must be on PATH).
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / f"{recipe.name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"fdsc_native_{recipe.name}_") as stage_name:
        stage = Path(stage_name)
        table, guid, c_files = stage_sources(recipe, stage / "sources", fmi_version)
        description = model_description(table, guid, c_files, fmi_version)
        (stage / "modelDescription.xml").write_text(description)
        for name in platforms if binary else ():
            target_platform = platform(name)
            compile_binary(
                stage / "sources",
                c_files,
                stage
                / "binaries"
                / target_platform.folder(fmi_version)
                / f"{recipe.name}{target_platform.suffix}",
                extra_flags,
                target_platform.name,
            )
        _zip_folder(stage, target)
    log.info("built %s", target)
    return target


def build_jobs() -> int:
    """How many compilers run at once: ``$FDSC_BUILD_JOBS``, else one per core."""
    value = os.environ.get("FDSC_BUILD_JOBS", "")
    if value.strip():
        try:
            jobs = int(value)
        except ValueError:
            jobs = 0
        if jobs < 1:
            raise ValueError(f"FDSC_BUILD_JOBS must be a whole number >= 1, got {value!r}")
        return jobs
    return os.cpu_count() or 1


def submit_native_fmus(
    pool: Executor,
    dest: Path,
    extra_flags: Sequence[str] = (),
    fmi_version: str = "2.0",
    platforms: Sequence[str] = (HOST_PLATFORM,),
) -> list[Future[Path]]:
    """Start building every native FMU (FMI 2.0 or 3.0, a binary per platform of ``platforms``) into ``dest``
    on ``pool``: one future per recipe, in recipe order. The variable tables are imported here, before any
    thread runs."""
    for recipe in RECIPES:
        recipe.load_table()
    chosen = tuple(platforms)
    return [pool.submit(build_native_fmu, r, dest, extra_flags, True, fmi_version, chosen) for r in RECIPES]


def build_native_fmus(
    dest: Path = NATIVE_FMU_DIR,
    extra_flags: Sequence[str] = (),
    fmi_version: str = "2.0",
    platforms: Sequence[str] = (HOST_PLATFORM,),
) -> list[Path]:
    """Build every native FMU of the project (FMI 2.0 or 3.0, a binary per platform of ``platforms``) into
    ``dest``, :func:`build_jobs` compilers at a time; the paths in recipe order."""
    with ThreadPoolExecutor(max_workers=build_jobs()) as pool:
        futures = submit_native_fmus(pool, dest, extra_flags, fmi_version, platforms)
        return [future.result() for future in futures]


def source_files(unzipped: Path, fmi_version: str) -> tuple[str, list[str]]:
    """The model identifier and the .c files an extracted native FMU names for a rebuild: FMI 2.0's
    ``SourceFiles`` in the modelDescription, FMI 3.0's ``sources/buildDescription.xml``."""
    description = fmpy.read_model_description(str(unzipped))  # fmpy reads both into buildConfigurations
    configuration = description.buildConfigurations[0]
    return configuration.modelIdentifier, [
        f for files in configuration.sourceFileSets for f in files.sourceFiles if f.endswith(".c")
    ]


def rebuild_from_sources(fmu: Path, platform_name: str, target_dir: Path) -> Path:
    """Compile the binary of ``platform_name`` from the FMU's ``sources/`` alone (the file list its own
    XML gives, the project's flags of that platform) into ``target_dir``; return the library's path."""
    with tempfile.TemporaryDirectory(prefix="fdsc_rebuild_") as folder:
        unzipped = Path(folder)
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(unzipped, [n for n in archive.namelist() if not n.startswith("binaries/")])
        fmi_version = fmpy.read_model_description(str(fmu)).fmiVersion
        identifier, c_files = source_files(unzipped, fmi_version)
        target_platform = platform(platform_name)
        target = (
            Path(target_dir) / target_platform.folder(fmi_version) / f"{identifier}{target_platform.suffix}"
        )
        return compile_binary(unzipped / "sources", c_files, target, (), target_platform.name)
