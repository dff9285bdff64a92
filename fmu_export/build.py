"""Build the project's FMUs with pythonfmu, the SSP archive and, on request, the container FMU.

Every FMU bundles, under ``resources/<package>/``, only modules the slave scripts import (directly or through
each other, found with :func:`runtime_modules`; see :func:`bundled_modules`): no generator, reference-result
writer, data files, images, READMEs or C sources. pythonfmu puts ``resources/`` first on ``sys.path``.

Adding an FMU is one more :class:`~fmu_support.recipe.FmuRecipe` in its package's ``recipe.py``, registered
in pyproject.toml (:mod:`fmu_export.recipes`); adding a build step (a native flavour, a second SSP) is one
more line in :func:`build_all`.

Tables travel with the system: :func:`build_all` puts the SSP sources' tables (``ssp/*.csv``, named by
parameter sets) and the user's ``--table`` files into the MotionReference FMU's ``resources/`` of every
flavour (:func:`embed_tables`), where the FMU finds a bare ``table_file`` name through its resource
location, in any host.
"""

from __future__ import annotations

import ast
import functools
import logging
import os
import shutil
import stat
import sys
import tempfile
import zipfile
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from pythonfmu.builder import FmuBuilder

from controller_fmu.reference import TableError, load_table
from cosim import ssp
from cosim.errors import FdscError, MissingFileError
from cosim.native_loop import build_library
from cosim.paths import BUILD_DIR
from fmu_support.recipe import ROOT, FmuRecipe

from .binary_patch import repair_fmu
from .container import build_container
from .native_build import HOST_PLATFORM, available_platforms, build_jobs, submit_native_fmus
from .paths import (
    DRIVING_NATIVE_SSP_NAME,
    DRIVING_SSP_NAME,
    FMI3_SSP_NAME,
    FMU_DIR,
    NATIVE_FMI3_FMU_DIR,
    NATIVE_FMU_DIR,
    NATIVE_SSP_NAME,
    SSP_NAME,
    driving_source_dir,
    ssp_source_dir,
)
from .recipes import RECIPES

log = logging.getLogger(__name__)


def available_recipes() -> tuple[FmuRecipe, ...]:
    """The recipes whose slave script exists in this installation."""
    return tuple(r for r in RECIPES if r.script.exists())


# ------------------------------------------------------------------------------------------ staging
def _module_file(name: str, roots: dict[str, Path]) -> Path | None:
    """The file of module ``name`` (``a.b.c``) when it belongs to one of the packages in ``roots``."""
    top, *rest = name.split(".")
    if top not in roots:
        return None
    path = roots[top].joinpath(*rest)
    if (path / "__init__.py").is_file():
        return path / "__init__.py"
    if path.with_suffix(".py").is_file() and rest:
        return path.with_suffix(".py")
    return None


def module_imports(file: Path, module: str) -> list[tuple[str, bool]]:
    """(module name, inside a function) of every import of ``file`` (the module ``module``): ``import a.b``
    gives ``a.b``; ``from a import b`` gives ``a`` and ``a.b`` (b may be a submodule); relative imports are
    resolved. Parsed once per (file, modification time, size)."""
    stat = file.stat()
    return list(_module_imports(str(file), stat.st_mtime_ns, stat.st_size, module))


@functools.lru_cache(maxsize=512)
def _module_imports(path: str, mtime_ns: int, size: int, module: str) -> tuple[tuple[str, bool], ...]:
    file = Path(path)
    tree = ast.parse(file.read_text(), str(file))
    package = module if file.name == "__init__.py" else module.rpartition(".")[0]
    nested = {
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
        for inner in ast.walk(node)
        if inner is not node
    }
    out: list[tuple[str, bool]] = []
    for node in ast.walk(tree):
        inside = id(node) in nested
        if isinstance(node, ast.Import):
            out += [(alias.name, inside) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                anchor = ".".join(parts[: len(parts) - node.level + 1])
                base = f"{anchor}.{base}" if base else anchor
            out.append((base, inside))
            out += [(f"{base}.{alias.name}", inside) for alias in node.names]
    return tuple(out)


def runtime_modules(script: Path, packages: tuple[str, ...]) -> dict[str, list[Path]]:
    """Per package, the module files the slave ``script`` needs: what it imports from ``packages``, what
    those import in turn, and the ``__init__.py`` of every package on the way."""
    roots = {name: ROOT / name for name in packages}
    needed: dict[str, set[Path]] = {name: set() for name in packages}
    todo: list[tuple[Path, str]] = [(script, script.stem)]
    seen: set[Path] = set()
    while todo:
        file, module = todo.pop()
        for name, _ in module_imports(file, module):
            parts = name.split(".")
            for depth in range(1, len(parts) + 1):  # a.b.c imports a and a.b first
                prefix = ".".join(parts[:depth])
                found = _module_file(prefix, roots)
                if found is None or found in seen:
                    continue
                seen.add(found)
                needed[parts[0]].add(found)
                todo.append((found, prefix))
    return {name: sorted(files) for name, files in needed.items() if files}


def bundled_modules(recipe: FmuRecipe) -> dict[str, list[Path]]:
    """Per package of ``recipe``, the modules its FMU carries: what any of the project's FMUs needs from that
    package (:func:`runtime_modules` of every recipe that bundles it).

    In a Python host every pythonfmu FMU runs in the host's interpreter, so the FMUs share ``sys.modules``:
    the first FMU instantiated provides ``plant_fmu`` to all the others. Each copy of a package therefore holds
    every module any of our FMUs imports from it, never only what its own slave needs.
    """
    modules: dict[str, set[Path]] = {name: set() for name in recipe.packages}
    for other in available_recipes():
        for name, files in runtime_modules(other.script, other.packages).items():
            if name in modules:
                modules[name].update(files)
    return {name: sorted(files) for name, files in modules.items() if files}


def stage_packages(recipe: FmuRecipe, stage: Path) -> list[Path]:
    """Copy the bundled modules of the recipe's packages into ``stage/<package>/`` (the slave scripts are
    not among them: pythonfmu puts the FMU's own at the top of ``resources/``); return the staged folders."""
    out = []
    for name, files in bundled_modules(recipe).items():
        root = ROOT / name
        for file in files:
            target = stage / name / file.relative_to(root)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(file, target)
        out.append(stage / name)
    return out


# ------------------------------------------------------------------------------------------ building
def build_fmu(recipe: FmuRecipe, dest: Path | str = FMU_DIR) -> Path:
    """Build one FMU into ``dest`` and return its path."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / f"{recipe.name}.fmu"
    for package in recipe.packages:
        if not (ROOT / package / "__init__.py").exists():
            raise FdscError(f"package {ROOT / package} to bundle into {recipe.name} is missing")
    saved_path = list(sys.path)
    with tempfile.TemporaryDirectory(prefix=f"fdsc_stage_{recipe.name}_") as stage:
        try:
            path = FmuBuilder.build_FMU(
                recipe.script,
                dest=target,
                project_files=stage_packages(recipe, Path(stage)),
                canGetAndSetFMUstate=True,
                canSerializeFMUstate=True,
                needsExecutionTool=True,
            )
        finally:
            sys.path[:] = saved_path
            sys.modules.pop(recipe.script.stem, None)
    # pythonfmu 0.7.0's Linux binary writes into freed memory at exit (fmu_export/binary_patch.py)
    repair_fmu(path)
    log.info("built %s", path)
    return Path(path)


def build_fmus(dest: Path | str = FMU_DIR) -> list[Path]:
    """Build every FMU of the project into ``dest``."""
    return [build_fmu(r, dest) for r in available_recipes()]


# ------------------------------------------------------------------------------------------ tables
TABLE_FMU = next(r.name for r in RECIPES if r.carries_tables)
"""The FMU whose ``resources/`` carries the reference tables (its ``table_file`` parameter names them)."""


def reference_tables(extra: Iterable[Path | str] = ()) -> list[Path]:
    """The tables a build puts into the MotionReference FMUs: the SSP sources' ``*.csv`` and ``extra``.

    Each must be a ``.csv`` file that the reference reads (checked now with its reader, so that a bad table
    fails the build naming the file and the line); two different files may not share a name.
    """
    by_name: dict[str, Path] = {}
    for path in [*sorted(ssp_source_dir().glob("*.csv")), *(Path(p) for p in extra)]:
        if path.suffix.lower() != ".csv":
            raise FdscError(f"--table {path}: a reference table must be a .csv file")
        if not path.is_file():
            raise MissingFileError(f"--table {path}: no such file")
        try:
            load_table(str(path))
        except TableError as exc:
            raise FdscError(f"--table {path}: {exc}") from None
        known = by_name.get(path.name)
        if known is not None and known.read_bytes() != path.read_bytes():
            raise FdscError(f"--table {path}: another table of the same name is already carried ({known})")
        by_name.setdefault(path.name, path)
    return list(by_name.values())


def embed_tables(fmu: Path | str, tables: Sequence[Path]) -> Path:
    """Add each table as ``resources/<name>`` to the FMU archive ``fmu`` (rewritten in place); a member of
    that name with other content is an error. The GUID does not change: resources are not part of it."""
    fmu = Path(fmu)
    if not tables:
        return fmu
    partial = fmu.with_name(fmu.name + ".partial")
    try:
        with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as out:
            names = set(source.namelist())
            for info in source.infolist():
                out.writestr(info, source.read(info.filename))
            for table in tables:
                member = f"resources/{table.name}"
                data = table.read_bytes()
                if member in names:
                    if source.read(member) != data:
                        raise FdscError(f"{fmu}: {member} exists with other content; rename {table}")
                    continue
                info = zipfile.ZipInfo(member, date_time=(2020, 1, 1, 0, 0, 0))
                info.external_attr = (stat.S_IFREG | 0o644) << 16
                info.compress_type = zipfile.ZIP_DEFLATED
                out.writestr(info, data)
        os.replace(partial, fmu)
    finally:
        partial.unlink(missing_ok=True)
    return fmu


def embed_resources(fmu_dir: Path, recipes: Iterable[FmuRecipe], tables: Sequence[Path]) -> None:
    """Put each recipe's resources, and the reference ``tables`` into those that carry them, into its FMU
    in ``fmu_dir`` (:func:`embed_tables`)."""
    for recipe in recipes:
        carried = [*recipe.resource_paths(), *(tables if recipe.carries_tables else ())]
        embed_tables(fmu_dir / f"{recipe.name}.fmu", carried)


# ------------------------------------------------------------------------------------------ SSPs
def build_ssp(target: Path | str, fmu_dir: Path | str, source_dir: Path | str | None = None) -> Path:
    """:func:`cosim.ssp.build_ssp` from the project's SSP sources (``ssp/``, installed as package data;
    :func:`~fmu_export.paths.ssp_source_dir`) unless ``source_dir`` names others."""
    return ssp.build_ssp(target, fmu_dir, ssp_source_dir() if source_dir is None else source_dir)


def build_driving_ssp(target: Path | str, fmu_dir: Path | str) -> Path:
    """``build/DrivingSimulator.ssp`` from ``ssp/driving/`` and the FMUs of ``fmu_dir`` (validated first)."""
    return ssp.build_ssp(target, fmu_dir, driving_source_dir())


def build_all(
    dest: Path | str = BUILD_DIR,
    container: bool = False,
    tables: Iterable[Path | str] = (),
    platforms: Sequence[str] | None = None,
) -> list[Path]:
    """Build the FMUs into ``dest/fmus``, the SSP archives into ``dest``, the native flavour (``dest/fmus-native``,
    its SSPs), the native flavour as FMI 3.0 (``dest/fmus-fmi3``, its SSP) and, on request, the container FMU;
    ``tables`` (CSV files) go into the MotionReference FMUs' resources/ beside the SSP sources' tables.

    The native FMUs carry a binary for each of ``platforms`` (default: every platform of
    :data:`~fmu_export.native_build.PLATFORMS` whose compiler is found); a platform left out is logged as a
    warning with the reason (x86_64-linux, which the Python hosts load, is always built)."""
    dest = Path(dest)
    found, left_out = available_platforms(platforms)
    for name, reason in left_out.items():
        log.warning("left out the %s binaries of the native FMUs: %s", name, reason)
    chosen = tuple(dict.fromkeys((HOST_PLATFORM, *found)))
    carried = reference_tables(tables)
    native_dir, fmi3_dir = dest / NATIVE_FMU_DIR.name, dest / NATIVE_FMI3_FMU_DIR.name
    # the C compilers run in threads while the Python FMUs are zipped here (pythonfmu is not thread-safe:
    # it edits sys.path)
    with ThreadPoolExecutor(max_workers=build_jobs()) as pool:
        native = submit_native_fmus(pool, native_dir, platforms=chosen)
        fmi3 = submit_native_fmus(pool, fmi3_dir, fmi_version="3.0", platforms=chosen)
        # the compiled stepping loop for native systems: the per-user cache runs load it from, and a copy
        # in native-loop/ (never loaded by a run)
        loop = pool.submit(lambda: (build_library(), build_library(dest))[1])
        outputs = build_fmus(dest / "fmus")
        native_fmus, fmi3_fmus, library = (
            [f.result() for f in native],
            [f.result() for f in fmi3],
            loop.result(),
        )
    embed_resources(dest / "fmus", available_recipes(), carried)
    outputs.append(build_ssp(dest / SSP_NAME, dest / "fmus"))
    outputs.append(build_driving_ssp(dest / DRIVING_SSP_NAME, dest / "fmus"))  # the driving simulator
    # the native (C) flavour: fmus-native/, *Native.ssp (its tables embedded before its SSP is zipped)
    outputs.extend(native_fmus)
    embed_resources(native_dir, RECIPES, carried)
    outputs.append(build_ssp(dest / NATIVE_SSP_NAME, native_dir))
    outputs.append(build_driving_ssp(dest / DRIVING_NATIVE_SSP_NAME, native_dir))
    # the native flavour as FMI 3.0: fmus-fmi3/ (its tables embedded too)
    outputs.extend(fmi3_fmus)
    embed_resources(fmi3_dir, RECIPES, carried)
    outputs.append(build_ssp(dest / FMI3_SSP_NAME, fmi3_dir))
    outputs.append(library)
    if container:
        outputs.append(build_container(dest / "fmus" / "FuzzyDSCPlatformSystem.fmu", dest / "fmus"))
    return outputs
